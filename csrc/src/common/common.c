#include "eha/common.h"

#include "common/internal.h"

const char *eha_version(void)
{
    return EHA_VERSION;
}

/* The kernels of common/internal.h, as selects: a command chattering around zero must not cost
 * branch mispredictions. */
double eha_clamp(double u, double lo, double hi)
{
    return eha_clamp_k(u, lo, hi);
}

double eha_deadzone(double u, double db)
{
    return eha_deadzone_k(u, db);
}

int eha_real_bytes(void)
{
    return (int)sizeof(eha_real_t);
}

int eha_max_order(void)
{
    return EHA_MAX_ORDER;
}
int eha_max_ff_coefs(void)
{
    return EHA_MAX_FF_COEFS;
}
int eha_max_preview(void)
{
    return EHA_MAX_PREVIEW;
}
