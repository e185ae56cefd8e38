/* Step kernels of the control blocks; not public API.
 *
 * Each kernel is the one implementation of its block's step.  It steps L independent runs
 * ("lanes") side by side, element i of lane l of a per-run array at p[i * L + l]
 * (common/internal.h, EHA_LANES):
 *   - the serial blocks (eha_ff_step, eha_observer_step, ..., eha_controller_step) and the
 *     serial runners call them with L = 1 on the instance structs' own arrays;
 *   - the batched runner (run/batch.c) calls them with a block of lanes stored as structure of
 *     arrays, where the loops over l vectorise.
 * Shape (the order n, the switching mode, the filter's lengths) is shared by the lanes and passed
 * as plain ints: where the caller passes a constant, the compiler unrolls the loops over states
 * and drops the switch.  The arithmetic and its order are the same for every caller, so results
 * are bit for bit the same (tests/test_bitexact_controller.py holds them to a recording,
 * tests/test_batch.py the batched runner to the serial one).
 *
 * A new block: its kernel here (a loop over lanes around the block's scalar arithmetic, written
 * without branches on per-lane values where it should vectorise), its pointers in
 * eha_ctl_lanes_t, a call in eha_controller_k, and its arrays in run/batch.c's field list. */
#ifndef EHA_CONTROL_KERNELS_H
#define EHA_CONTROL_KERNELS_H

#include <math.h>

#include "eha/control/controller.h"
#include "common/internal.h"

/* The controller's per-lane arrays.  The serial controller points them into its struct
 * (eha_ctl_lanes_of); the batched runner into its structure of arrays. */
typedef struct {
    /* feedforward */
    const eha_real_t *ff_b, *ff_a, *ff_inv_a0;
    eha_real_t *ff_rbuf, *ff_vbuf;
    /* observer */
    const eha_real_t *phi, *gamma, *psi, *m;
    eha_real_t *xhat, *u_prev, *innov;
    /* state feedback */
    const eha_real_t *k, *c, *k_sw, *phi_bl, *phi_cl, *sfb_gamma;
    eha_real_t *xd, *sfb_s;
    /* PID */
    const eha_real_t *kp, *ki, *kd, *alpha, *pid_u_min, *pid_u_max;
    eha_real_t *integ, *e_prev, *d;
    /* safety */
    const eha_real_t *u_min, *u_max, *du_max, *y_min, *y_max, *u_fault;
    eha_real_t *safe_u_prev;
    int *fault;
    /* signals of the last step */
    eha_real_t *r, *v, *s, *u_raw, *u;
} eha_ctl_lanes_t;

/* What the lanes share: kind, order, switching, the filter's lengths and ring positions. */
typedef struct {
    int kind, n, mode;
    int nb, na, preview, rlen, vlen;
    int *rpos, *vpos;
} eha_ctl_shape_t;

/* Ring positions step backwards: r(k+P-i) is rbuf[rpos + i], v(k-1-j) is vbuf[vpos + j]. */
EHA_INLINE int eha_ring_back(int pos, int len)
{
    return pos ? pos - 1 : len - 1;
}

/* v(k) = (sum_i b_i r(k+P-i) - sum_{j>=1} a_j v(k-j)) / a_0, and r(k).  rp is the new reference
 * slot, vh the output history's start (v(k-1)), vp the new output slot.  Lanes innermost: the
 * lengths are run-time numbers. */
EHA_INLINE void eha_ff_k(int L, int nb, int na, int preview, int rlen, int vlen, int rp, int vh,
                         int vp, const eha_real_t *b, const eha_real_t *a, const eha_real_t *inv_a0,
                         eha_real_t *rbuf, eha_real_t *vbuf, const eha_real_t *r_ahead,
                         eha_real_t *v, eha_real_t *r_now)
{
    eha_real_t acc[EHA_MAX_LANES];
    EHA_LANES(l, L)
    {
        rbuf[rp * L + l] = r_ahead[l];
        rbuf[(rp + rlen) * L + l] = r_ahead[l];
        acc[l] = 0;
    }
    EHA_UNROLL
    for (int i = 0; i < nb; ++i) {
        EHA_LANES(l, L)
        {
            acc[l] += b[i * L + l] * rbuf[(rp + i) * L + l];
        }
    }
    EHA_UNROLL
    for (int j = 1; j < na; ++j) {
        EHA_LANES(l, L)
        {
            acc[l] -= a[j * L + l] * vbuf[(vh + j - 1) * L + l];
        }
    }
    EHA_LANES(l, L)
    {
        const eha_real_t vk = acc[l] * inv_a0[l];
        vbuf[vp * L + l] = vk;
        vbuf[(vp + vlen) * L + l] = vk;
        v[l] = vk;
        r_now[l] = rbuf[(rp + preview) * L + l];
    }
}

/* xbar = Phi xhat(k-1) + Gamma u(k-1);  innov = y - Psi xbar;  xhat(k) = xbar + M innov. */
EHA_INLINE void eha_observer_k(int L, int n, const eha_real_t *phi, const eha_real_t *gamma,
                               const eha_real_t *psi, const eha_real_t *m, eha_real_t *xhat,
                               const eha_real_t *u_prev, const eha_real_t *y, eha_real_t *innov)
{
    EHA_LANES(l, L)
    {
        eha_real_t xbar[EHA_MAX_ORDER] = { 0 };
        EHA_UNROLL
        for (int i = 0; i < n; ++i) {
            eha_real_t acc = 0;
            EHA_UNROLL
            for (int j = 0; j < n; ++j) {
                acc += phi[(i * n + j) * L + l] * xhat[j * L + l];
            }
            xbar[i] = acc + gamma[i * L + l] * u_prev[l];
        }
        eha_real_t py = 0;
        EHA_UNROLL
        for (int i = 0; i < n; ++i) {
            py += psi[i * L + l] * xbar[i];
        }
        const eha_real_t e = y[l] - py;
        innov[l] = e;
        EHA_UNROLL
        for (int i = 0; i < n; ++i) {
            xhat[i * L + l] = xbar[i] + m[i * L + l] * e;
        }
    }
}

/* s = C (xhat - x_d);  u = v - K xhat - K_sw sw(s);  x_d <- Phi_cl x_d + Gamma v. */
EHA_INLINE void eha_sfb_k(int L, int n, int mode, const eha_real_t *k, const eha_real_t *c,
                          const eha_real_t *k_sw, const eha_real_t *phi_bl,
                          const eha_real_t *phi_cl, const eha_real_t *gamma, eha_real_t *xd,
                          const eha_real_t *xhat, const eha_real_t *v, eha_real_t *s_out,
                          eha_real_t *u_out)
{
    EHA_LANES(l, L)
    {
        const eha_real_t zero = 0, one = 1;
        eha_real_t s = 0, kx = 0;
        EHA_UNROLL
        for (int i = 0; i < n; ++i) {
            s += c[i * L + l] * (xhat[i * L + l] - xd[i * L + l]);
        }
        EHA_UNROLL
        for (int i = 0; i < n; ++i) {
            kx += k[i * L + l] * xhat[i * L + l];
        }
        s_out[l] = s;
        const eha_real_t w = v[l] - kx;
        const eha_real_t ksw = k_sw[l];
        eha_real_t u;
        switch (mode) {
        case EHA_SWITCH_SIGN:
            /* w - K_sw sign(s) as a select: K_sw * (+1, -1, 0) is exactly (K_sw, -K_sw, +0),
             * and w - (-K_sw) is w + K_sw, w - (+0) is w, so this is the product form to the
             * bit without the int-to-double conversion and the multiply on the critical path. */
            {
                /* both arms computed, then selected: no branch on s (it chatters), and a select
             * over lanes vectorises */
                const eha_real_t w_pos = w - ksw, w_neg = w + ksw;
                const eha_real_t w_lo = s < zero ? w_neg : w;
                u = s > zero ? w_pos : w_lo;
                break;
            }
        case EHA_SWITCH_BOUNDARY: {
            const eha_real_t q = s / phi_bl[l];
            u = w - ksw * (q > one ? one : (q < -one ? -one : q));
            break;
        }
        case EHA_SWITCH_POWER: {
            const eha_real_t sg = (eha_real_t)((s > zero) - (s < zero));
            u = w - ksw * (sg * eha_pow_r(eha_fabs_r(s), phi_bl[l]));
            break;
        }
        case EHA_SWITCH_NONE:
        default:
            u = w; /* k_sw is 0 here: w - 0 * 0 is w */
            break;
        }
        u_out[l] = u;
        eha_real_t xn[EHA_MAX_ORDER] = { 0 };
        EHA_UNROLL
        for (int i = 0; i < n; ++i) {
            eha_real_t acc = 0;
            EHA_UNROLL
            for (int j = 0; j < n; ++j) {
                acc += phi_cl[(i * n + j) * L + l] * xd[j * L + l];
            }
            xn[i] = acc + gamma[i * L + l] * v[l];
        }
        EHA_UNROLL
        for (int i = 0; i < n; ++i) {
            xd[i * L + l] = xn[i];
        }
    }
}

/* PID on e: d = alpha d + (1 - alpha)(e - e_prev); u = Kp e + Ki integ + Kd d, the integral
 * frozen while the output is saturated in the direction the error pushes it. */
EHA_INLINE void eha_pid_k(int L, const eha_real_t *kp, const eha_real_t *ki, const eha_real_t *kd,
                          const eha_real_t *alpha, const eha_real_t *u_min, const eha_real_t *u_max,
                          eha_real_t *integ, eha_real_t *e_prev, eha_real_t *d,
                          const eha_real_t *e_in, eha_real_t *u_out)
{
    EHA_LANES(l, L)
    {
        const eha_real_t zero = 0, one = 1;
        const eha_real_t e = e_in[l];
        const eha_real_t dn = alpha[l] * d[l] + (one - alpha[l]) * (e - e_prev[l]);
        d[l] = dn;
        e_prev[l] = e;
        const eha_real_t u_pd = kp[l] * e + kd[l] * dn;
        const eha_real_t integ_new = integ[l] + e;
        const eha_real_t u_try = u_pd + ki[l] * integ_new;
        const eha_real_t kie = ki[l] * e;
        const int windup =
            ((u_try > u_max[l]) & (kie > zero)) | ((u_try < u_min[l]) & (kie < zero));
        const eha_real_t ig = windup ? integ[l] : integ_new;
        integ[l] = ig;
        u_out[l] = u_pd + ki[l] * ig;
    }
}

/* Stroke guard (latched fault -> u_fault), rate limit (du_max > 0), saturation. */
EHA_INLINE void eha_safety_k(int L, const eha_real_t *u_min, const eha_real_t *u_max,
                             const eha_real_t *du_max, const eha_real_t *y_min,
                             const eha_real_t *y_max, const eha_real_t *u_fault, eha_real_t *u_prev,
                             int *fault, const eha_real_t *u_raw, const eha_real_t *y,
                             eha_real_t *u_out)
{
    EHA_LANES(l, L)
    {
        const eha_real_t yl = y[l], ur = u_raw[l];
        const int bad = !(yl >= y_min[l]) | !(yl <= y_max[l]) | !isfinite(ur);
        const int f = fault[l] | bad;
        fault[l] = f;
        eha_real_t u = f ? u_fault[l] : ur;
        const eha_real_t du = du_max[l], up = u_prev[l];
        const eha_real_t limited = eha_clamp_r(u, up - du, up + du);
        u = du > 0 ? limited : u;
        u = eha_clamp_r(u, u_min[l], u_max[l]);
        u_prev[l] = u;
        u_out[l] = u;
    }
}

/* The controller's per-lane arrays of one serial instance (L = 1). */
EHA_INLINE eha_ctl_lanes_t eha_ctl_lanes_of(eha_controller_t *ctl)
{
    eha_ctl_lanes_t c;
    c.ff_b = ctl->ff.b;
    c.ff_a = ctl->ff.a;
    c.ff_inv_a0 = &ctl->ff.inv_a0;
    c.ff_rbuf = ctl->ff.rbuf;
    c.ff_vbuf = ctl->ff.vbuf;
    c.phi = ctl->obs.phi;
    c.gamma = ctl->obs.gamma;
    c.psi = ctl->obs.psi;
    c.m = ctl->obs.m;
    c.xhat = ctl->obs.xhat;
    c.u_prev = &ctl->obs.u_prev;
    c.innov = &ctl->obs.innovation;
    c.k = ctl->sfb.k;
    c.c = ctl->sfb.c;
    c.k_sw = &ctl->sfb.k_sw;
    c.phi_bl = &ctl->sfb.phi_bl;
    c.phi_cl = ctl->sfb.phi_cl;
    c.sfb_gamma = ctl->sfb.gamma;
    c.xd = ctl->sfb.xd;
    c.sfb_s = &ctl->sfb.s;
    c.kp = &ctl->pid.kp;
    c.ki = &ctl->pid.ki;
    c.kd = &ctl->pid.kd;
    c.alpha = &ctl->pid.alpha;
    c.pid_u_min = &ctl->pid.u_min;
    c.pid_u_max = &ctl->pid.u_max;
    c.integ = &ctl->pid.integ;
    c.e_prev = &ctl->pid.e_prev;
    c.d = &ctl->pid.d;
    c.u_min = &ctl->safety.u_min;
    c.u_max = &ctl->safety.u_max;
    c.du_max = &ctl->safety.du_max;
    c.y_min = &ctl->safety.y_min;
    c.y_max = &ctl->safety.y_max;
    c.u_fault = &ctl->safety.u_fault;
    c.safe_u_prev = &ctl->safety.u_prev;
    c.fault = &ctl->safety.fault;
    c.r = &ctl->r;
    c.v = &ctl->v;
    c.s = &ctl->s;
    c.u_raw = &ctl->u_raw;
    c.u = &ctl->u;
    return c;
}

/* The shape of one serial instance. */
EHA_INLINE eha_ctl_shape_t eha_ctl_shape_of(eha_controller_t *ctl)
{
    eha_ctl_shape_t sh;
    sh.kind = ctl->kind;
    sh.n = ctl->obs.n;
    sh.mode = (int)ctl->sfb.mode;
    sh.nb = ctl->ff.nb;
    sh.na = ctl->ff.na;
    sh.preview = ctl->ff.preview;
    sh.rlen = ctl->ff.rlen;
    sh.vlen = ctl->ff.vlen;
    sh.rpos = &ctl->ff.rpos;
    sh.vpos = &ctl->ff.vpos;
    return sh;
}

/* Feedforward shapes a runner can make compile-time constants, so that the taps' loops unroll
 * and the ring arithmetic folds: EHA_FF_SHAPE_ZPETC is the paper's ZPETC of eq. (10) (five
 * numerator taps, one pole, two samples of preview), EHA_FF_SHAPE_NONE a unit feedforward (a PID
 * design's); EHA_FF_SHAPE_RUNTIME leaves the shape as the instance has it. */
enum { EHA_FF_SHAPE_RUNTIME = 0, EHA_FF_SHAPE_ZPETC, EHA_FF_SHAPE_NONE };

/* The constant shape sh has, or EHA_FF_SHAPE_RUNTIME. */
EHA_INLINE int eha_ff_shape_of(const eha_ctl_shape_t *sh)
{
    if (sh->nb == 5 && sh->na == 2 && sh->preview == 2 && sh->rlen == 5 && sh->vlen == 1) {
        return EHA_FF_SHAPE_ZPETC;
    }
    if (sh->nb == 1 && sh->na == 1 && sh->preview == 0 && sh->rlen == 1 && sh->vlen == 1) {
        return EHA_FF_SHAPE_NONE;
    }
    return EHA_FF_SHAPE_RUNTIME;
}

/* sh with the lengths of shape written as constants (the values eha_ff_shape_of found). */
EHA_INLINE void eha_ff_shape_fix(eha_ctl_shape_t *sh, int shape)
{
    if (shape == EHA_FF_SHAPE_ZPETC) {
        sh->nb = 5;
        sh->na = 2;
        sh->preview = 2;
        sh->rlen = 5;
        sh->vlen = 1;
    } else if (shape == EHA_FF_SHAPE_NONE) {
        sh->nb = 1;
        sh->na = 1;
        sh->preview = 0;
        sh->rlen = 1;
        sh->vlen = 1;
    }
}

/* The learned correction and the overlap/friction compensation of a serial instance: out of
 * line (control/controller.c), as they are taken by few controllers and their state lives
 * outside the lanes, so that the chain inlined into every caller stays small (a firmware's
 * chain has an 8 KiB budget). */
void eha_ctl_learned(eha_controller_t *one, eha_real_t y);
void eha_ctl_compensate(eha_controller_t *one, eha_real_t r_ahead);

/* One sample of the whole chain for L lanes: measured y(k), reference r(k+P) in; u(k) in c.u.
 * kind, n and mode are the shape's, passed separately so that a caller can make them
 * constants.  The order of the blocks is the real-time order: feedforward (plus the learned
 * correction), observer, law (plus the overlap/friction compensation), safety, then the
 * applied command goes back to the observer.  Each block's kernel is inlined once, whatever
 * the kind.  one is the serial instance (L = 1) or NULL: the learning and the compensation
 * keep state outside the lanes' arrays, and the batched runner takes no controller that uses
 * them. */
EHA_INLINE void eha_controller_k(const eha_ctl_shape_t *sh, const eha_ctl_lanes_t *c, int L,
                                 int kind, int n, int mode, eha_controller_t *one,
                                 const eha_real_t *y, const eha_real_t *r_ahead)
{
    const int vh = *sh->vpos;
    const int rp = eha_ring_back(*sh->rpos, sh->rlen), vp = eha_ring_back(vh, sh->vlen);
    eha_ff_k(L, sh->nb, sh->na, sh->preview, sh->rlen, sh->vlen, rp, vh, vp, c->ff_b, c->ff_a,
             c->ff_inv_a0, c->ff_rbuf, c->ff_vbuf, r_ahead, c->v, c->r);
    *sh->rpos = rp;
    *sh->vpos = vp;
    const int comp = EHA_WITH_COMPENSATION && kind != EHA_CTRL_PID && one && one->comp_on;
    if (kind == EHA_CTRL_PID) {
        eha_real_t e[EHA_MAX_LANES];
        EHA_LANES(l, L)
        {
            e[l] = c->r[l] - y[l];
            c->sfb_s[l] = 0;
        }
        eha_pid_k(L, c->kp, c->ki, c->kd, c->alpha, c->pid_u_min, c->pid_u_max, c->integ, c->e_prev,
                  c->d, e, c->u_raw);
    } else {
        if (EHA_WITH_ILC && one && one->ilc_on) {
            eha_ctl_learned(one, y[0]);
        }
        eha_observer_k(L, n, c->phi, c->gamma, c->psi, c->m, c->xhat, c->u_prev, y, c->innov);
        if (comp) {
            eha_ctl_compensate(one, r_ahead[0]);
        }
        eha_sfb_k(L, n, mode, c->k, c->c, c->k_sw, c->phi_bl, c->phi_cl, c->sfb_gamma, c->xd,
                  c->xhat, c->v, c->sfb_s, c->u_raw);
        if (comp) {
            one->u_raw = one->u_raw + one->c;
        }
    }
    eha_safety_k(L, c->u_min, c->u_max, c->du_max, c->y_min, c->y_max, c->u_fault, c->safe_u_prev,
                 c->fault, c->u_raw, y, c->u);
    EHA_LANES(l, L)
    {
        c->s[l] = c->sfb_s[l];
    }
    if (kind != EHA_CTRL_PID) {
        EHA_LANES(l, L)
        {
            c->u_prev[l] = c->u[l];
        }
        if (comp) {
            one->obs.u_prev = one->u - one->c;
        }
    }
}

#endif
