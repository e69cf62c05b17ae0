/* tvlqg_status.c: names of the status codes of every tvlqg runtime and the CRC-32 of their ROM
 * self-tests (see tvlqg_status.h). */
#include "tvlqg_status.h"

const char *tvlqg_status_name(tvlqg_status status)
{
    switch (status) {
    case TVLQG_OK:
        return "ok";
    case TVLQG_ERR_NULL:
        return "null pointer";
    case TVLQG_ERR_NOT_INITIALIZED:
        return "not initialized";
    case TVLQG_ERR_CONFIG:
        return "inconsistent tables";
    case TVLQG_ERR_NONFINITE_ARG:
        return "non-finite argument";
    case TVLQG_ERR_NONFINITE_RESULT:
        return "non-finite result";
    case TVLQG_ERR_PAST_HORIZON:
        return "past the horizon";
    case TVLQG_ERR_SINGULAR:
        return "singular innovation covariance";
    case TVLQG_ERR_MASK:
        return "mask names a sensor that does not exist";
    case TVLQG_ERR_CORRUPT:
        return "memory corruption detected";
    case TVLQG_ERR_LIMITS:
        return "input outside the actuator limits";
    case TVLQG_ERR_RANGE:
        return "initial value out of range";
    default:
        return "unknown status";
    }
}

uint32_t tvlqg_crc32(uint32_t crc, const void *data, size_t size)
{
    const unsigned char *p = (const unsigned char *)data;
    size_t i;
    unsigned bit;

    crc = ~crc;
    for (i = 0U; i < size; ++i) {
        crc ^= (uint32_t)p[i];
        for (bit = 0U; bit < 8U; ++bit) {
            /* shift right; xor the polynomial when the bit shifted out was 1 (no branch) */
            crc = (crc >> 1) ^ ((uint32_t)0xEDB88320UL & ((uint32_t)0U - (crc & (uint32_t)1U)));
        }
    }
    return ~crc;
}
