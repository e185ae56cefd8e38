#include "eha/control/sfb.h"

#include <math.h>
#include <string.h>

#include "common/internal.h"
#include "control/kernels.h"

eha_status_t eha_sfb_init(eha_sfb_t *law, int n, const double *k, const double *c, double k_sw,
                          eha_switch_t mode, double phi_bl, const double *phi_cl,
                          const double *gamma)
{
    if (!law || !k || !c || !phi_cl || !gamma || n < 1 || n > EHA_MAX_ORDER) {
        return EHA_ERR_ARG;
    }
    if (mode != EHA_SWITCH_NONE && mode != EHA_SWITCH_SIGN && mode != EHA_SWITCH_BOUNDARY &&
        mode != EHA_SWITCH_POWER) {
        return EHA_ERR_ARG;
    }
    if (!eha_all_finite(k, n) || !eha_all_finite(c, n) || !eha_all_finite(phi_cl, n * n) ||
        !eha_all_finite(gamma, n) || !isfinite(k_sw) || k_sw < 0.0) {
        return EHA_ERR_VALUE;
    }
    if (mode == EHA_SWITCH_BOUNDARY && !(phi_bl > 0.0 && isfinite(phi_bl))) {
        return EHA_ERR_VALUE;
    }
    if (mode == EHA_SWITCH_POWER && !(phi_bl > 0.0 && phi_bl < 1.0)) {
        return EHA_ERR_VALUE;
    }
    memset(law, 0, sizeof(*law));
    law->n = n;
    memcpy(law->k, k, sizeof(double) * (size_t)n);
    memcpy(law->c, c, sizeof(double) * (size_t)n);
    memcpy(law->phi_cl, phi_cl, sizeof(double) * (size_t)(n * n));
    memcpy(law->gamma, gamma, sizeof(double) * (size_t)n);
    law->k_sw = (mode == EHA_SWITCH_NONE) ? 0.0 : k_sw;
    law->mode = mode;
    law->phi_bl = phi_bl;
    return EHA_OK;
}

void eha_sfb_reset(eha_sfb_t *law, const double *xd0)
{
    for (int i = 0; i < law->n; ++i) {
        law->xd[i] = xd0 ? xd0[i] : 0.0;
    }
    law->s = 0.0;
}

double eha_sfb_step(eha_sfb_t *law, const double *xhat, double v)
{
    return eha_sfb_step_k(law, xhat, v, law->n);
}
