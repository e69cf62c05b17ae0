/* tvlqg_status.c: names of the status codes of every tvlqg runtime (see tvlqg_status.h). */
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
    case TVLQG_ERR_MISMATCH:
        return "controller and estimator do not match";
    case TVLQG_ERR_MASK:
        return "mask names a sensor that does not exist";
    case TVLQG_ERR_LQG_CORRUPT:
        return "corrupted instance";
    case TVLQG_ERR_LQG_RANGE:
        return "initial value out of range";
    case TVLQG_ERR_LQG_TABLES_CRC:
        return "tables CRC mismatch";
    default:
        return "unknown status";
    }
}
