#include "eha/control/feedforward.h"

#include <math.h>
#include <string.h>

#include "common/internal.h"
#include "control/kernels.h"

eha_status_t eha_ff_init(eha_ff_t *ff, int nb, const double *b, int na, const double *a,
                         int preview)
{
    if (!ff || !b || !a || nb < 1 || na < 1 || nb > EHA_MAX_FF_COEFS || na > EHA_MAX_FF_COEFS ||
        preview < 0 || preview > EHA_MAX_PREVIEW) {
        return EHA_ERR_ARG;
    }
    if (!eha_all_finite(b, nb) || !eha_all_finite(a, na) || a[0] == 0.0) {
        return EHA_ERR_VALUE;
    }
    double bsum = 0.0, asum = 0.0;
    for (int i = 0; i < nb; ++i) {
        bsum += b[i];
    }
    for (int i = 0; i < na; ++i) {
        asum += a[i];
    }
    /* A pole at z = 1 has no steady state to reset to. */
    if (fabs(asum) < 1e-12 * fabs(a[0])) {
        return EHA_ERR_VALUE;
    }
    memset(ff, 0, sizeof(*ff));
    ff->nb = nb;
    ff->na = na;
    ff->preview = preview;
    if (!eha_to_real(ff->b, b, nb) || !eha_to_real(ff->a, a, na)) {
        return EHA_ERR_VALUE;
    }
    ff->dc_gain = bsum / asum;
    ff->inv_a0 = (eha_real_t)(1.0 / a[0]);
    ff->rlen = (nb > preview + 1) ? nb : preview + 1;
    ff->vlen = (na > 1) ? na - 1 : 1;
    return EHA_OK;
}

void eha_ff_reset(eha_ff_t *ff, double r0)
{
    for (int i = 0; i < 2 * EHA_FF_HIST; ++i) {
        ff->rbuf[i] = (eha_real_t)r0;
    }
    for (int j = 0; j < 2 * EHA_MAX_FF_COEFS; ++j) {
        ff->vbuf[j] = (eha_real_t)(ff->dc_gain * r0);
    }
    ff->rpos = 0;
    ff->vpos = 0;
}

eha_real_t eha_ff_step(eha_ff_t *ff, eha_real_t r_ahead, eha_real_t *r_now)
{
    const int vh = ff->vpos;
    const int rp = eha_ring_back(ff->rpos, ff->rlen), vp = eha_ring_back(vh, ff->vlen);
    eha_real_t v, r;
    eha_ff_k(1, ff->nb, ff->na, ff->preview, ff->rlen, ff->vlen, rp, vh, vp, ff->b, ff->a,
             &ff->inv_a0, ff->rbuf, ff->vbuf, &r_ahead, &v, &r);
    ff->rpos = rp;
    ff->vpos = vp;
    if (r_now) {
        *r_now = r;
    }
    return v;
}
