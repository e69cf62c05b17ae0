/* tvlqg_status.c: names of the runtime status codes (shared by both scalar builds). */
#include "tvlqg_ctrl.h"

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
        return "inconsistent gain tables";
    case TVLQG_ERR_NONFINITE_X:
        return "non-finite state";
    case TVLQG_ERR_NONFINITE_U:
        return "non-finite input";
    case TVLQG_ERR_PAST_HORIZON:
        return "past the horizon";
    default:
        return "unknown status";
    }
}
