/**
 * @file tvlqg_status.h
 * @brief The status codes shared by both tvlqg runtimes (state feedback tvlqg_ctrl.h, sensors
 *        tvlqg_lqg.h), like CMSIS-DSP's arm_status.
 *
 * 0 is success; every other value is an error. After an error on a usable instance both
 * runtimes still advance their step and output (and record) their documented fallback input
 * (their headers and the docs); a NULL, never initialised or corrupted instance is
 * refused unchanged. A failure of one class has the same code in both runtimes. Conditions that
 * are not errors (a scheduled reading that did not arrive or was NaN, an outlier, an input
 * clamped to the actuator limits) are reported apart (the sensors runtime's info word), never
 * as a status.
 *
 * Also shared by the family: tvlqg_crc32, the CRC of the ROM self-tests (<prefix>_tables_check).
 */
#ifndef TVLQG_STATUS_H
#define TVLQG_STATUS_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Status of every init and step of the tvlqg runtimes. */
typedef enum {
    TVLQG_OK = 0,                  /**< success: the outputs hold the step's results */
    TVLQG_ERR_NULL = 1,            /**< a required pointer argument was NULL */
    TVLQG_ERR_NOT_INITIALIZED = 2, /**< the instance (or the controller it is bound to) was never
                                        initialised, or its init failed */
    TVLQG_ERR_CONFIG = 3,          /**< init: inconsistent tables or sizes, unknown mode or policy */
    TVLQG_ERR_NONFINITE_ARG = 4,   /**< an argument has a NaN or infinite entry (the state x of the
                                        controller, an applied or tracked input u, an initial
                                        value) */
    TVLQG_ERR_NONFINITE_RESULT = 5,/**< step: the computed input u overflowed to NaN or infinity */
    TVLQG_ERR_PAST_HORIZON = 6,    /**< step: past the stored steps, where the policy is an error */
    TVLQG_ERR_SINGULAR = 7,        /**< sensors step: an innovation covariance is not positive
                                        definite (an LDL' pivot <= rtol times its diagonal entry) */
    /* 8 was the output-feedback estimator's "controller and estimator do not match" (gone with
       tvlqg_est); it is not reused */
    TVLQG_ERR_MASK = 9,            /**< sensors step: the valid mask has bits of sensors that do
                                        not exist */
    TVLQG_ERR_CORRUPT = 10,        /**< memory corruption detected: the instance failed its entry
                                        checks (magic or check word, ring head, a mode out of range),
                                        or the tables' CRC-32 or descriptor differs from the
                                        generated one (<prefix>_tables_check) */
    TVLQG_ERR_LIMITS = 11,         /**< init: an initial input lies outside the actuator limits */
    TVLQG_ERR_RANGE = 12           /**< init: an initial estimate or input beyond the tables' bound;
                                        a family's select: a member index beyond the family */
} tvlqg_status;

/* The sensors runtime's API-3 names of these codes, kept for source compatibility: the family's
   codes replaced them (the old values 16, 17 and 18 are not returned any more). */
#define TVLQG_ERR_LQG_CORRUPT TVLQG_ERR_CORRUPT
#define TVLQG_ERR_LQG_RANGE TVLQG_ERR_RANGE
#define TVLQG_ERR_LQG_TABLES_CRC TVLQG_ERR_CORRUPT

/** @brief A short constant English name of a status ("ok", "null pointer", ...). */
const char *tvlqg_status_name(tvlqg_status status);

/**
 * @brief CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320) of `size` bytes, continuing `crc`.
 *
 * Start with crc = 0; tvlqg_crc32(tvlqg_crc32(0, a, na), b, nb) is the CRC of a followed by b,
 * the value of Python's zlib.crc32. Bitwise (no lookup table, no data, no libm): a few cycles
 * per bit, for start-up or background self-tests, not for the control step.
 */
uint32_t tvlqg_crc32(uint32_t crc, const void *data, size_t size);

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_STATUS_H */
