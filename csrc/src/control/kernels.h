/* Step kernels of the control blocks, with the order n as a parameter; not public API.
 *
 * Each block's public step (eha_ff_step, eha_observer_step, eha_sfb_step) is its kernel called
 * with the instance's n.  The controller calls the same kernels with n a compile-time constant
 * (orders 2-4), so the compiler unrolls every loop and fuses the chain into one body.  There is
 * one body per block: the arithmetic and its order are the same on both paths, so the results
 * are bit for bit the same (tests/test_bitexact_controller.py holds them to a recording). */
#ifndef EHA_CONTROL_KERNELS_H
#define EHA_CONTROL_KERNELS_H

#include "eha/control/feedforward.h"
#include "eha/control/observer.h"
#include "eha/control/sfb.h"
#include "common/internal.h"

/* v(k) = (sum_i b_i r(k+P-i) - sum_{j>=1} a_j v(k-j)) / a_0; *r_now = r(k). */
EHA_INLINE eha_real_t eha_ff_step_k(eha_ff_t *ff, eha_real_t r_ahead, eha_real_t *r_now)
{
    const int rp = ff->rpos ? ff->rpos - 1 : ff->rlen - 1;
    ff->rbuf[rp] = ff->rbuf[rp + ff->rlen] = r_ahead;
    ff->rpos = rp;
    const eha_real_t *rh = ff->rbuf + rp;       /* rh[i] = r(k+P-i) */
    const eha_real_t *vh = ff->vbuf + ff->vpos; /* vh[j] = v(k-1-j) */

    eha_real_t acc = 0;
    for (int i = 0; i < ff->nb; ++i) {
        acc += ff->b[i] * rh[i];
    }
    for (int j = 1; j < ff->na; ++j) {
        acc -= ff->a[j] * vh[j - 1];
    }
    const eha_real_t v = acc * ff->inv_a0;
    const int vp = ff->vpos ? ff->vpos - 1 : ff->vlen - 1;
    ff->vbuf[vp] = ff->vbuf[vp + ff->vlen] = v;
    ff->vpos = vp;
    if (r_now) {
        *r_now = rh[ff->preview];
    }
    return v;
}

/* xbar = Phi xhat(k-1) + Gamma u(k-1);  xhat(k) = xbar + M (y - Psi xbar). */
EHA_INLINE const eha_real_t *eha_observer_step_k(eha_observer_t *obs, eha_real_t y, int n)
{
    eha_real_t xbar[EHA_MAX_ORDER] = { 0 };
    eha_matvec_r(n, obs->phi, obs->xhat, xbar);
    EHA_UNROLL
    for (int i = 0; i < n; ++i) {
        xbar[i] += obs->gamma[i] * obs->u_prev;
    }
    obs->innovation = y - eha_dot_r(n, obs->psi, xbar);
    EHA_UNROLL
    for (int i = 0; i < n; ++i) {
        obs->xhat[i] = xbar[i] + obs->m[i] * obs->innovation;
    }
    return obs->xhat;
}

/* s = C (xhat - x_d);  u = v - K xhat - K_sw sw(s);  x_d <- Phi_cl x_d + Gamma v. */
EHA_INLINE eha_real_t eha_sfb_step_k(eha_sfb_t *law, const eha_real_t *xhat, eha_real_t v, int n)
{
    eha_real_t err[EHA_MAX_ORDER] = { 0 };
    EHA_UNROLL
    for (int i = 0; i < n; ++i) {
        err[i] = xhat[i] - law->xd[i];
    }
    const eha_real_t zero = 0, one = 1;
    const eha_real_t s = eha_dot_r(n, law->c, err);
    law->s = s;
    const eha_real_t w = v - eha_dot_r(n, law->k, xhat);
    const eha_real_t k_sw = law->k_sw;
    eha_real_t u;
    switch (law->mode) {
    case EHA_SWITCH_SIGN:
        /* w - K_sw sign(s) as a select: K_sw * (+1, -1, 0) is exactly (K_sw, -K_sw, +0), and
         * w - (-K_sw) is w + K_sw, w - (+0) is w, so this is the product form to the bit
         * without the int-to-double conversion and the multiply on the loop's critical path. */
        u = s > zero ? w - k_sw : (s < zero ? w + k_sw : w);
        break;
    case EHA_SWITCH_BOUNDARY: {
        const eha_real_t q = s / law->phi_bl;
        u = w - k_sw * (q > one ? one : (q < -one ? -one : q));
        break;
    }
    case EHA_SWITCH_POWER: {
        const eha_real_t sg = (eha_real_t)((s > zero) - (s < zero));
        u = w - k_sw * (sg * eha_pow_r(eha_fabs_r(s), law->phi_bl));
        break;
    }
    case EHA_SWITCH_NONE:
    default:
        u = w; /* k_sw is 0 here: w - 0 * 0 is w */
        break;
    }

    eha_real_t xn[EHA_MAX_ORDER] = { 0 };
    eha_matvec_r(n, law->phi_cl, law->xd, xn);
    EHA_UNROLL
    for (int i = 0; i < n; ++i) {
        law->xd[i] = xn[i] + law->gamma[i] * v;
    }
    return u;
}

#endif
