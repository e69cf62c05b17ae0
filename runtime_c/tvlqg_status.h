/**
 * @file tvlqg_status.h
 * @brief The status codes shared by every tvlqg runtime (controller tvlqg_ctrl.h, estimator
 *        tvlqg_est.h, sensor schedule tvlqg_sched.h), like CMSIS-DSP's arm_status.
 *
 * 0 is success; every other value is an error. What the instance and the outputs are after an
 * error is each runtime's contract (its header and docs/c_runtime*.md): the controller
 * (tvlqg_ctrl.h) still advances its step and outputs its documented fallback input; the
 * estimator and the schedule leave their instance unchanged and output zeros. A failure of one
 * class has the same code in every runtime: a NaN measurement of the estimator and a NaN
 * reading of the schedule are both TVLQG_ERR_NONFINITE_ARG, as a NaN state of the controller
 * is. Conditions that are not errors (a scheduled reading that did not arrive, an input clamped
 * to the actuator limits) are reported apart, never as a status.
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
    TVLQG_ERR_NONFINITE_ARG = 4,   /**< step: an argument has a NaN or infinite entry (the state x
                                        of the controller, the measurement z of the estimator, a
                                        used reading y of the schedule) */
    TVLQG_ERR_NONFINITE_RESULT = 5,/**< step: a computed result overflowed to NaN or infinity (the
                                        input u, the estimate or its covariance) */
    TVLQG_ERR_PAST_HORIZON = 6,    /**< step: past the stored steps, where the policy is an error */
    TVLQG_ERR_SINGULAR = 7,        /**< step: an innovation covariance is not positive definite
                                        (an LDL' pivot <= rtol times its diagonal entry) */
    TVLQG_ERR_MISMATCH = 8,        /**< estimator: the bound controller's sizes or step counter
                                        differ from the estimator's */
    TVLQG_ERR_MASK = 9,            /**< schedule step: the mask has bits of sensors that do not exist */
    TVLQG_ERR_CORRUPT = 10,        /**< memory corruption detected: an index stored in the instance
                                        is out of range (step), or the tables' CRC differs from the
                                        generated one (<prefix>_tables_check) */
    TVLQG_ERR_LIMITS = 11,         /**< init: an initial input lies outside the actuator limits */
    /* scheduled LQG (tvlqg_lqg.h); from 16 so that codes other runtimes append do not collide */
    TVLQG_ERR_LQG_CORRUPT = 16,    /**< lqg step: the instance failed its entry checks (check word of
                                        its pointers, ring head or a table mode out of range) */
    TVLQG_ERR_LQG_RANGE = 17,      /**< lqg init: an initial estimate or input beyond the tables' bound */
    TVLQG_ERR_LQG_TABLES_CRC = 18  /**< lqg tables self-test: CRC-32 or descriptor mismatch */
} tvlqg_status;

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
