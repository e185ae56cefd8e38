#include "eha/control/schedule.h"

#include <string.h>

#include "common/internal.h"

eha_status_t eha_sched_init(eha_sched_t *s, int n, const double *k_move, const double *k_hold,
                            const double *m_move, const double *m_hold, const double *phi_cl,
                            const double *gamma, int settle, int ramp, double eps)
{
    if (!s || !k_move || !k_hold || !m_move || !m_hold || !phi_cl || !gamma || n < 1 ||
        n > EHA_MAX_ORDER) {
        return EHA_ERR_ARG;
    }
    if (!eha_all_finite(k_move, n) || !eha_all_finite(k_hold, n) || !eha_all_finite(m_move, n) ||
        !eha_all_finite(m_hold, n) || !eha_all_finite(phi_cl, n * n) || !eha_all_finite(gamma, n) ||
        settle < 0 || ramp < 1 || !(eps > 0.0 && isfinite(eps))) {
        return EHA_ERR_VALUE;
    }
    memset(s, 0, sizeof(*s));
    s->n = n;
    if (!eha_to_real(s->k_move, k_move, n) || !eha_to_real(s->k_hold, k_hold, n) ||
        !eha_to_real(s->m_move, m_move, n) || !eha_to_real(s->m_hold, m_hold, n) ||
        !eha_to_real(s->phi_cl, phi_cl, n * n) || !eha_to_real(s->gamma, gamma, n) ||
        !eha_to_real(&s->eps, &eps, 1)) {
        return EHA_ERR_VALUE;
    }
    if (!(s->eps > 0)) {
        return EHA_ERR_VALUE; /* an eps below float's range rounds to 0 */
    }
    s->settle = settle;
    s->ramp = ramp;
    s->inv_ramp = (eha_real_t)(1.0 / (double)ramp);
    eha_sched_reset(s, NULL, 0.0);
    return EHA_OK;
}

void eha_sched_reset(eha_sched_t *s, const double *xd0, double r0)
{
    for (int i = 0; i < s->n; ++i) {
        s->xd[i] = xd0 ? (eha_real_t)xd0[i] : 0;
    }
    s->r_prev = (eha_real_t)r0;
    s->still = s->settle + s->ramp; /* at rest: the hold */
    s->dir = 0;
    s->sigma = 0;
    s->u_ff = s->fb = 0;
}

eha_real_t eha_sched_phase(eha_sched_t *s, eha_real_t r_ahead, int hold_ok)
{
    const eha_real_t dr = r_ahead - s->r_prev;
    s->r_prev = r_ahead;
    if (dr > s->eps || dr < -s->eps) {
        s->still = 0;
        s->dir = dr > 0 ? 1 : -1;
    } else {
        s->dir = 0;
        if (s->still < s->settle + s->ramp) {
            ++s->still; /* capped: a long hold never wraps the counter */
        }
    }
    eha_real_t sigma = 1;
    if (hold_ok && s->still > s->settle) {
        sigma = EHA_REAL(1.0) - (eha_real_t)(s->still - s->settle) * s->inv_ramp;
        sigma = sigma > 0 ? sigma : 0;
    }
    s->sigma = sigma;
    return sigma;
}

void eha_sched_gain(const eha_sched_t *s, eha_real_t *m)
{
    for (int i = 0; i < s->n; ++i) {
        m[i] = s->m_hold[i] + s->sigma * (s->m_move[i] - s->m_hold[i]);
    }
}

eha_real_t eha_sched_law(eha_sched_t *s, const eha_real_t *xhat, eha_real_t v)
{
    const int n = s->n;
    eha_real_t u_ff = v, fb = 0;
    for (int i = 0; i < n; ++i) {
        const eha_real_t k = s->k_hold[i] + s->sigma * (s->k_move[i] - s->k_hold[i]);
        u_ff -= s->k_move[i] * s->xd[i];
        fb -= k * (xhat[i] - s->xd[i]);
    }
    eha_real_t xn[EHA_MAX_ORDER] = { 0 };
    eha_matvec_r(n, s->phi_cl, s->xd, xn);
    for (int i = 0; i < n; ++i) {
        s->xd[i] = xn[i] + s->gamma[i] * v;
    }
    s->u_ff = u_ff;
    s->fb = fb;
    return u_ff + fb;
}
