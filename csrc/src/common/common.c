#include "eha/common.h"

const char *eha_version(void)
{
    return EHA_VERSION;
}

/* Both written as selects so that gcc/clang emit min/max instructions: a
 * command chattering around zero must not cost branch mispredictions. */
double eha_clamp(double u, double lo, double hi)
{
    const double a = u < hi ? u : hi;
    return a > lo ? a : lo;
}

double eha_deadzone(double u, double db)
{
    const double above = u - db, below = u + db;
    const double a = above > 0.0 ? above : 0.0;
    const double b = below < 0.0 ? below : 0.0;
    return a + b; /* at most one is non-zero for db >= 0 */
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
