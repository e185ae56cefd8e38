#include "eha/control/ilc.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "common/internal.h"

eha_status_t eha_ilc_init(eha_ilc_t *ilc, double *corr, double *err, size_t len, double gain,
                          double q, int nb, const double *b, int na, const double *a, int lead)
{
    if (!ilc || !corr || !err || !b || !a || len < 1 || nb < 1 || na < 1 || nb > EHA_MAX_FF_COEFS ||
        na > EHA_MAX_FF_COEFS || lead < 0 || lead > EHA_MAX_PREVIEW) {
        return EHA_ERR_ARG;
    }
    /* the two records must not overlap: the update reads one while it writes the other */
    if (len > SIZE_MAX / sizeof(double) / 2) {
        return EHA_ERR_ARG;
    }
    const uintptr_t c0 = (uintptr_t)corr, e0 = (uintptr_t)err, bytes = len * sizeof(double);
    if (c0 < e0 + bytes && e0 < c0 + bytes) {
        return EHA_ERR_ARG;
    }
    if (!(gain > 0.0 && gain < 2.0) || !(q >= 0.0 && q < 1.0) || !eha_all_finite(b, nb) ||
        !eha_all_finite(a, na) || a[0] == 0.0) {
        return EHA_ERR_VALUE;
    }
    memset(ilc, 0, sizeof(*ilc));
    ilc->corr = corr;
    ilc->err = err;
    ilc->len = len;
    ilc->gain = gain;
    ilc->q = q;
    ilc->nb = nb;
    ilc->na = na;
    ilc->lead = lead;
    memcpy(ilc->b, b, sizeof(double) * (size_t)nb);
    memcpy(ilc->a, a, sizeof(double) * (size_t)na);
    eha_ilc_forget(ilc);
    return EHA_OK;
}

void eha_ilc_start(eha_ilc_t *ilc)
{
    ilc->k = 0;
    ilc->recorded = 0;
}

void eha_ilc_forget(eha_ilc_t *ilc)
{
    for (size_t i = 0; i < ilc->len; ++i) {
        ilc->corr[i] = 0.0;
        ilc->err[i] = 0.0;
    }
    ilc->trials = 0;
    eha_ilc_start(ilc);
}

double eha_ilc_step(eha_ilc_t *ilc, double e)
{
    if (ilc->k >= ilc->len) {
        return 0.0;
    }
    const size_t k = ilc->k++;
    ilc->err[k] = e;
    ilc->recorded = ilc->k;
    return ilc->corr[k];
}

eha_status_t eha_ilc_update(eha_ilc_t *ilc)
{
    const size_t n = ilc->recorded;
    if (n == 0) {
        return EHA_ERR_ARG;
    }
    double *e = ilc->err;
    /* 1. f = [b/a] e(k + lead), in place over err: input and output histories in small rings
     *    (newest first), the filter at rest before the first sample; beyond the record the
     *    error is held at its last value. */
    double xin[EHA_MAX_FF_COEFS] = { 0.0 }, yout[EHA_MAX_FF_COEFS] = { 0.0 };
    const size_t lead = (size_t)ilc->lead;
    for (size_t k = 0; k < n; ++k) {
        const size_t src = k + lead < n ? k + lead : n - 1;
        for (int i = ilc->nb - 1; i > 0; --i) {
            xin[i] = xin[i - 1];
        }
        xin[0] = e[src];
        double acc = 0.0;
        for (int i = 0; i < ilc->nb; ++i) {
            acc += ilc->b[i] * xin[i];
        }
        for (int j = 1; j < ilc->na; ++j) {
            acc -= ilc->a[j] * yout[j - 1];
        }
        const double f = acc / ilc->a[0];
        for (int j = ilc->na - 1; j > 0; --j) {
            yout[j] = yout[j - 1];
        }
        yout[0] = f;
        e[k] = f; /* later samples read e(src) with src >= k + 1, or e(n - 1) at k = n - 1 */
    }
    /* 2. x = corr + gamma f;  3. Q forward then backward, started at the end values. */
    const double g = ilc->gain, q = ilc->q, p = 1.0 - ilc->q;
    for (size_t k = 0; k < n; ++k) {
        e[k] = ilc->corr[k] + g * e[k];
    }
    double yf = e[0];
    for (size_t k = 0; k < n; ++k) {
        yf = q * yf + p * e[k];
        e[k] = yf;
    }
    double yb = e[n - 1];
    for (size_t k = n; k-- > 0;) {
        yb = q * yb + p * e[k];
        e[k] = yb;
    }
    for (size_t k = 0; k < n; ++k) {
        if (!isfinite(e[k])) {
            eha_ilc_start(ilc);
            return EHA_ERR_UNSTABLE;
        }
    }
    memcpy(ilc->corr, e, sizeof(double) * n);
    ilc->trials += 1;
    eha_ilc_start(ilc);
    return EHA_OK;
}
