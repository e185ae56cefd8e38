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
    const double k_sw_used = (mode == EHA_SWITCH_NONE) ? 0.0 : k_sw;
    if (!eha_to_real(law->k, k, n) || !eha_to_real(law->c, c, n) ||
        !eha_to_real(law->phi_cl, phi_cl, n * n) || !eha_to_real(law->gamma, gamma, n) ||
        !eha_to_real(&law->k_sw, &k_sw_used, 1)) {
        return EHA_ERR_VALUE;
    }
    law->phi_bl = (eha_real_t)phi_bl;
    /* The width or exponent must survive the rounding to eha_real_t (a float build). */
    if ((mode == EHA_SWITCH_BOUNDARY || mode == EHA_SWITCH_POWER) &&
        !(law->phi_bl > 0 && isfinite(law->phi_bl))) {
        return EHA_ERR_VALUE;
    }
    law->mode = mode;
    return EHA_OK;
}

void eha_sfb_reset(eha_sfb_t *law, const double *xd0)
{
    for (int i = 0; i < law->n; ++i) {
        law->xd[i] = xd0 ? (eha_real_t)xd0[i] : 0;
    }
    law->s = 0;
}

eha_real_t eha_sfb_step(eha_sfb_t *law, const eha_real_t *xhat, eha_real_t v)
{
    eha_real_t u;
    eha_sfb_k(1, law->n, (int)law->mode, law->k, law->c, &law->k_sw, &law->phi_bl, law->phi_cl,
              law->gamma, law->xd, xhat, &v, &law->s, &u);
    return u;
}
