/* tvlqg_est_status.c: names of the estimator status codes (shared by both scalar builds). */
#include "tvlqg_est.h"

const char *tvlqg_est_status_name(tvlqg_est_status status)
{
    switch (status) {
    case TVLQG_EST_OK:
        return "ok";
    case TVLQG_EST_ERR_NULL:
        return "null pointer";
    case TVLQG_EST_ERR_NOT_INITIALIZED:
        return "not initialized";
    case TVLQG_EST_ERR_CTRL_CONFIG:
        return "inconsistent gain tables";
    case TVLQG_EST_ERR_NONFINITE_XHAT:
        return "non-finite estimate";
    case TVLQG_EST_ERR_NONFINITE_U:
        return "non-finite input";
    case TVLQG_EST_ERR_PAST_HORIZON:
        return "past the horizon";
    case TVLQG_EST_ERR_CONFIG:
        return "inconsistent estimator tables";
    case TVLQG_EST_ERR_NONFINITE_Z:
        return "non-finite measurement";
    case TVLQG_EST_ERR_SINGULAR:
        return "singular innovation covariance";
    case TVLQG_EST_ERR_NONFINITE_EST:
        return "non-finite estimate update";
    case TVLQG_EST_ERR_MISMATCH:
        return "controller and estimator do not match";
    default:
        return "unknown status";
    }
}
