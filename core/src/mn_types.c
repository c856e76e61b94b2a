/* mn_types.c - status code names. */
#include "mecanav/mn_types.h"

const char *mn_status_str(mn_status_t status)
{
    switch (status) {
    case MN_OK: return "ok";
    case MN_ERR_NULL: return "null pointer";
    case MN_ERR_NONFINITE: return "non-finite input";
    case MN_ERR_RANGE: return "input out of range";
    case MN_ERR_SINGULAR: return "singular layout or matrix";
    case MN_ERR_STATE: return "wrong state";
    case MN_ERR_FRAME: return "malformed frame";
    case MN_ERR_CRC: return "CRC mismatch";
    case MN_ERR_OVERFLOW: return "buffer too small";
    }
    return "unknown status";
}
