/* The twin's step over lanes; not public API.  Equations and the integrator in eha/plant/twin.h.
 *
 * Same lane convention as control/kernels.h: L twins side by side, element i of lane l of a
 * per-twin array at p[i * L + l].  eha_twin_step (plant/twin.c) calls eha_twin_step_k with
 * L = 1 on its struct's own fields (eha_twin_lanes_of), the batched runner (run/batch.c) with its
 * block of lanes in structure-of-arrays layout, where the lane loops vectorise.  Written without
 * branches on per-lane values: valve edges, volume floors and end stops are selects between
 * values both computed (the one not taken is discarded, so the result is the branch's to the
 * bit), and the two transcendental calls (exp of the Stribeck term, tanh of the smooth sign) are
 * made lane by lane in a pass of their own between vector passes, by the same libm calls the
 * serial twin makes (no vector approximation: glibc's vector variants are used only under
 * -ffast-math, which the runtime never sets).  Serial and batched twins are so bit for bit the
 * same (tests/test_batch.py). */
#ifndef EHA_PLANT_TWIN_KERNELS_H
#define EHA_PLANT_TWIN_KERNELS_H

#include <math.h>

#include "eha/plant/twin.h"
#include "common/internal.h"

/* The twin's per-lane arrays.  The serial twin points them into its struct (eha_twin_lanes_of),
 * the batched runner into its structure of arrays. */
typedef struct {
    /* parameters */
    const double *overlap, *p_s, *p_t, *dp_tr, *g_v, *a_a, *a_b, *stroke, *v0_a, *v0_b, *beta;
    const double *c_in, *c_ex, *f_c, *f_s, *v_s, *v_eps, *b_v, *f_load, *k_es, *c_es;
    /* precomputed by init */
    const double *k_v, *v_min_a, *v_min_b, *inv_open, *inv_mass, *h;
    const double *sp_e, *sp_g, *sp_gp, *sp_gn; /* 4, 2, 2, 2 elements */
    const int *n_sub, *j_delay;
    /* state: y = [x_s, v_s, x, v, p_A, p_B], the previous command */
    double *y, *u_prev;
} eha_twin_lanes_t;

/* State indices of y. */
enum { EHA_TW_XS = 0, EHA_TW_VS, EHA_TW_XP, EHA_TW_VP, EHA_TW_PA, EHA_TW_PB };

/* ROS2: gamma = 1 + 1/sqrt(2), L-stable. */
#define EHA_ROS2_GAMMA 1.7071067811865475

/* phi(dp) = dp / (dp^2 + dp_tr^2)^(1/4): signed square root with a laminar (linear) core of
 * slope 1/sqrt(dp_tr) around dp = 0; *dphi its derivative
 * (dp^2/2 + dp_tr^2) / (dp^2 + dp_tr^2)^(5/4). */
EHA_INLINE double eha_flow_root(double dp, double dp_tr2, double *dphi)
{
    const double r2 = dp * dp + dp_tr2;
    const double iq = 1.0 / sqrt(sqrt(r2)); /* (dp^2 + dp_tr^2)^(-1/4) */
    const double iq2 = iq * iq;
    *dphi = (0.5 * dp * dp + dp_tr2) * (iq2 * iq2 * iq);
    return dp * iq;
}

/* The friction's transcendental terms at velocity v of each lane: ev = exp(-(v/v_s)^2),
 * th = tanh(v/v_eps), vr = v/v_s.  Beyond the arguments where exp underflows and tanh rounds to
 * +-1 the library calls are skipped.  The quotients vectorise; the calls are made lane by
 * lane. */
EHA_INLINE void eha_twin_friction_k(int L, const eha_twin_lanes_t *T, const double *v, double *vr,
                                    double *ev, double *th)
{
    EHA_LANES(l, L)
    {
        vr[l] = v[l] / T->v_s[l];
        th[l] = v[l] / T->v_eps[l];
    }
    for (int l = 0; l < L; ++l) {
        const double r = vr[l], ve = th[l];
        ev[l] = r * r < 746.0 ? exp(-r * r) : 0.0;
        th[l] = fabs(ve) < 20.0 ? tanh(ve) : (ve > 0.0 ? 1.0 : -1.0);
    }
}

/* Non-zero entries of the Jacobian of the hydraulic and mechanical part q = [x, v, p_A, p_B]
 * of one lane (row x is [0, 1, 0, 0]); as, bs: d p_A', d p_B' / d x_s. */
typedef struct {
    double vx, vv, va, vb;
    double ax, av, aa, ab, as;
    double bx, bv, ba, bb, bs;
} eha_hyd_jac_t;

/* q' = f(q, x_s) of lane l: flows, chambers, friction, end stops (ev, th, vr from
 * eha_twin_friction_k at q's velocity).  The opening is taken at x_s; its derivative (and so
 * which valve edges the Jacobian sees) on the branch of the flow map that xb lies on: the
 * integrator passes a point inside the step, so that a step starting on a kink of the map
 * (x_s = +-e, +-1) sees the side it moves into.  jac NULL: no Jacobian. */
EHA_INLINE void eha_twin_hyd(const eha_twin_lanes_t *T, int l, const double *q, double xs,
                             double xb, double ev, double th, double vr, double *dq,
                             eha_hyd_jac_t *jac)
{
    const double x = q[0], v = q[1], pa = q[2], pb = q[3];
    const double ovl = T->overlap[l], p_s = T->p_s[l], p_t = T->p_t[l];
    const double dp_tr2 = T->dp_tr[l] * T->dp_tr[l];

    /* opening o = sign(x_s) max(0, min(|x_s|,1) - e)/(1 - e), do/dx_s on xb's branch */
    const double axs = fabs(xs), axb = fabs(xb);
    const double inv = T->inv_open[l];
    const double o_open = ((axs < 1.0 ? axs : 1.0) - ovl) * inv * (xs > 0.0 ? 1.0 : -1.0);
    const double o = axs > ovl ? o_open : 0.0;
    const double dodx = axb > ovl ? (axb < 1.0 ? inv : 0.0) : 0.0;
    const double op = o > 0.0 ? o : 0.0, om = o < 0.0 ? -o : 0.0;
    /* (the conditions are comparisons of doubles, never ints: a select over lanes then needs
     * no mask conversion, and gcc vectorises it) */
    const double sgn_pos = xb >= 0.0 ? 1.0 : 0.0, sgn_neg = 1.0 - sgn_pos;

    /* per-edge flows K_v o phi(dp), kept only on edges that are open or opening: op > 0 or
     * (xb >= 0 and do/dx_s > 0), as one sum of the non-negative terms */
    const double pos_open = op + (xb >= 0.0 ? dodx : 0.0);
    const double neg_open = om + (xb >= 0.0 ? 0.0 : dodx);
    double d1, d2, d3, d4;
    const double f1 = eha_flow_root(p_s - pa, dp_tr2, &d1);
    const double f4 = eha_flow_root(pb - p_t, dp_tr2, &d4);
    const double f2 = eha_flow_root(pa - p_t, dp_tr2, &d2);
    const double f3 = eha_flow_root(p_s - pb, dp_tr2, &d3);
    const double f_sa = pos_open > 0.0 ? f1 : 0.0, d_sa = pos_open > 0.0 ? d1 : 0.0;
    const double f_bt = pos_open > 0.0 ? f4 : 0.0, d_bt = pos_open > 0.0 ? d4 : 0.0;
    const double f_at = neg_open > 0.0 ? f2 : 0.0, d_at = neg_open > 0.0 ? d2 : 0.0;
    const double f_sb = neg_open > 0.0 ? f3 : 0.0, d_sb = neg_open > 0.0 ? d3 : 0.0;
    const double kv = T->k_v[l], gv = T->g_v[l];
    /* Q_A = K_v [o+ phi(p_S - p_A) - o- phi(p_A - p_T)] + G_v (p_S + p_T - 2 p_A) */
    const double qa = kv * (op * f_sa - om * f_at) + gv * (p_s + p_t - 2.0 * pa);
    /* Q_B = K_v [o- phi(p_S - p_B) - o+ phi(p_B - p_T)] + G_v (p_S + p_T - 2 p_B) */
    const double qb = kv * (om * f_sb - op * f_bt) + gv * (p_s + p_t - 2.0 * pb);

    /* volumes V_A = V_0A + A_A x, V_B = V_0B + A_B (L - x), floored */
    const double a_a = T->a_a[l], a_b = T->a_b[l], stroke = T->stroke[l];
    const double va0 = T->v0_a[l] + a_a * x, vb0 = T->v0_b[l] + a_b * (stroke - x);
    const double vmin_a = T->v_min_a[l], vmin_b = T->v_min_b[l];
    const double va = va0 < vmin_a ? vmin_a : va0, vb = vb0 < vmin_b ? vmin_b : vb0;
    const double dva = va0 < vmin_a ? 0.0 : a_a, dvb = vb0 < vmin_b ? 0.0 : -a_b;
    /* p_A' = beta/V_A (Q_A - C_in (p_A - p_B) - C_ex (p_A - p_T) - A_A v) */
    const double c_in = T->c_in[l], c_ex = T->c_ex[l];
    const double q_in = c_in * (pa - pb);
    const double ra = qa - q_in - c_ex * (pa - p_t) - a_a * v;
    /* p_B' = beta/V_B (Q_B + C_in (p_A - p_B) - C_ex (p_B - p_T) + A_B v) */
    const double rb = qb + q_in - c_ex * (pb - p_t) + a_b * v;
    const double iva = 1.0 / va, ivb = 1.0 / vb;
    const double ca = T->beta[l] * iva, cb = T->beta[l] * ivb;
    dq[2] = ca * ra;
    dq[3] = cb * rb;

    /* friction F_f = [F_c + (F_s - F_c) exp(-(v/v_s)^2)] tanh(v/v_eps) + b v */
    const double f_c = T->f_c[l], f_s = T->f_s[l], b_v = T->b_v[l];
    const double g = f_c + (f_s - f_c) * ev;
    const double ff = g * th + b_v * v;
    /* end stops: one-sided spring-dampers that only push */
    const double k_es = T->k_es[l], c_es = T->c_es[l];
    const double f_lo = -k_es * x - c_es * v;
    const double f_hi = -k_es * (x - stroke) - c_es * v;
    const double f_below = f_lo > 0.0 ? f_lo : 0.0, f_above = f_hi < 0.0 ? f_hi : 0.0;
    const double fes = x < 0.0 ? f_below : (x > stroke ? f_above : 0.0);
    /* a stop that pushes pushes with a non-zero force */
    const double dfes_x = fes != 0.0 ? -k_es : 0.0, dfes_v = fes != 0.0 ? -c_es : 0.0;
    /* m v' = p_A A_A - p_B A_B - F_f(v) - F_L + F_es */
    const double im = T->inv_mass[l];
    dq[0] = v;
    dq[1] = (pa * a_a - pb * a_b - ff - T->f_load[l] + fes) * im;

    if (!jac) {
        return;
    }
    const double dff =
        (f_s - f_c) * ev * (-2.0 * vr / T->v_s[l]) * th + g * (1.0 - th * th) / T->v_eps[l] + b_v;
    jac->vx = dfes_x * im;
    jac->vv = (-dff + dfes_v) * im;
    jac->va = a_a * im;
    jac->vb = -a_b * im;
    /* dQ/dx_s on xb's side */
    const double dqa_xs = kv * dodx * (sgn_pos * f_sa + sgn_neg * f_at);
    const double dqb_xs = -kv * dodx * (sgn_neg * f_sb + sgn_pos * f_bt);
    const double dqa_pa = -kv * (op * d_sa + om * d_at) - 2.0 * gv;
    const double dqb_pb = -kv * (om * d_sb + op * d_bt) - 2.0 * gv;
    jac->as = ca * dqa_xs;
    jac->ax = -ca * iva * dva * ra;
    jac->av = -ca * a_a;
    jac->aa = ca * (dqa_pa - c_in - c_ex);
    jac->ab = ca * c_in;
    jac->bs = cb * dqb_xs;
    jac->bx = -cb * ivb * dvb * rb;
    jac->bv = cb * a_b;
    jac->ba = cb * c_in;
    jac->bb = cb * (dqb_pb - c_in - c_ex);
}

/* W = I - g J of the hydraulic part, factorised by its structure: x' = v eliminates k_x, the
 * 2 x 2 pressure block (diagonally dominant: leakage and flow only drain a chamber) is
 * inverted, and the velocity row is left with one scalar pivot (the Schur complement). */
typedef struct {
    double g, gvx, gax, gbx; /* g and the x-column terms that fold into the right-hand side */
    double pi[4];            /* inverse of the pressure block */
    double z[2];             /* velocity row times that inverse */
    double qv[2];            /* that inverse times the pressure rows' velocity column */
    double inv_sigma;        /* 1 / Schur complement of the velocity row */
} eha_hyd_w_t;

EHA_INLINE void eha_hyd_w_factor(const eha_hyd_jac_t *j, double g, eha_hyd_w_t *w)
{
    w->g = g;
    w->gvx = g * j->vx;
    w->gax = g * j->ax;
    w->gbx = g * j->bx;
    const double p00 = 1.0 - g * j->aa, p01 = -g * j->ab;
    const double p10 = -g * j->ba, p11 = 1.0 - g * j->bb;
    const double idet = 1.0 / (p00 * p11 - p01 * p10);
    w->pi[0] = p11 * idet;
    w->pi[1] = -p01 * idet;
    w->pi[2] = -p10 * idet;
    w->pi[3] = p00 * idet;
    /* velocity row: (1 - g vv - g^2 vx) k_v - g va k_a - g vb k_b */
    const double wva = -g * j->va, wvb = -g * j->vb;
    w->z[0] = wva * w->pi[0] + wvb * w->pi[2];
    w->z[1] = wva * w->pi[1] + wvb * w->pi[3];
    /* pressure rows' k_v coefficients: -g av - g^2 ax, -g bv - g^2 bx */
    const double ca = -g * j->av - g * w->gax, cb = -g * j->bv - g * w->gbx;
    w->qv[0] = w->pi[0] * ca + w->pi[1] * cb;
    w->qv[1] = w->pi[2] * ca + w->pi[3] * cb;
    const double wvv = 1.0 - g * j->vv - g * w->gvx;
    w->inv_sigma = 1.0 / (wvv - (w->z[0] * ca + w->z[1] * cb));
}

/* Solve W k = r in place, r = [x, v, p_A, p_B]. */
EHA_INLINE void eha_hyd_w_solve(const eha_hyd_w_t *w, double *r)
{
    const double rv = r[1] + w->gvx * r[0];
    const double ra = r[2] + w->gax * r[0];
    const double rb = r[3] + w->gbx * r[0];
    const double kv = (rv - w->z[0] * ra - w->z[1] * rb) * w->inv_sigma;
    r[2] = w->pi[0] * ra + w->pi[1] * rb - w->qv[0] * kv;
    r[3] = w->pi[2] * ra + w->pi[3] * rb - w->qv[1] * kv;
    r[0] = r[0] + w->g * kv;
    r[1] = kv;
}

/* A factor kept per lane between the two stages as plain arrays (a[field][lane]), so that the
 * lane loops vectorise. */
#define EHA_HYD_W_FIELDS 13
EHA_INLINE void eha_hyd_w_put(const eha_hyd_w_t *w, double (*a)[EHA_MAX_LANES], int l)
{
    a[0][l] = w->g;
    a[1][l] = w->gvx;
    a[2][l] = w->gax;
    a[3][l] = w->gbx;
    a[4][l] = w->pi[0];
    a[5][l] = w->pi[1];
    a[6][l] = w->pi[2];
    a[7][l] = w->pi[3];
    a[8][l] = w->z[0];
    a[9][l] = w->z[1];
    a[10][l] = w->qv[0];
    a[11][l] = w->qv[1];
    a[12][l] = w->inv_sigma;
}
EHA_INLINE void eha_hyd_w_get(eha_hyd_w_t *w, double (*a)[EHA_MAX_LANES], int l)
{
    w->g = a[0][l];
    w->gvx = a[1][l];
    w->gax = a[2][l];
    w->gbx = a[3][l];
    w->pi[0] = a[4][l];
    w->pi[1] = a[5][l];
    w->pi[2] = a[6][l];
    w->pi[3] = a[7][l];
    w->z[0] = a[8][l];
    w->z[1] = a[9][l];
    w->qv[0] = a[10][l];
    w->qv[1] = a[11][l];
    w->inv_sigma = a[12][l];
}

/* One sample of L twins: hold command u of each lane (V) and advance.  Per sub-step the spool
 * (linear, stepped exactly, the command changing inside its j_delay-th sub-step map) and one
 * ROS2 step of the hydraulic part with the spool position a known function of time:
 *   W k1 = f(t0, q) + g f_t,   W k2 = f(t0 + hs, q + hs k1) - 2 k1 - g f_t,
 *   q+ = q + hs (3/2 k1 + 1/2 k2),   W = I - g J,  g = gamma hs,  f_t = df/dx_s * v_s(t0).
 * A lane with fewer sub-steps than another keeps its state through the others' last ones. */
EHA_INLINE void eha_twin_step_k(int L, const eha_twin_lanes_t *T, const double *u)
{
    double *y = T->y;
    double uc[EHA_MAX_LANES], up[EHA_MAX_LANES];
    int n_max = 0;
    for (int l = 0; l < L; ++l) {
        n_max = T->n_sub[l] > n_max ? T->n_sub[l] : n_max;
    }
    EHA_LANES(l, L)
    {
        const double ul = u[l];
        uc[l] = isfinite(ul) ? eha_clamp_k(ul, -10.0, 10.0) : 0.0;
        up[l] = T->u_prev[l];
    }
    for (int j = 0; j < n_max; ++j) {
        double zn0[EHA_MAX_LANES], zn1[EHA_MAX_LANES], xb[EHA_MAX_LANES];
        double k1[4][EHA_MAX_LANES], q1[4][EHA_MAX_LANES], fta[EHA_MAX_LANES], ftb[EHA_MAX_LANES];
        double vr[EHA_MAX_LANES], ev[EHA_MAX_LANES], th[EHA_MAX_LANES];
        double wk[EHA_HYD_W_FIELDS][EHA_MAX_LANES];
        /* the spool: the previous command acts until tau_d after the sample instant, this one
         * from then on, the change inside its sub-step's map */
        EHA_LANES(l, L)
        {
            const double *e = T->sp_e, *g = T->sp_g;
            const double z0 = y[EHA_TW_XS * L + l], z1 = y[EHA_TW_VS * L + l];
            const double b0 = e[0 * L + l] * z0 + e[1 * L + l] * z1;
            const double b1 = e[2 * L + l] * z0 + e[3 * L + l] * z1;
            const int jd = T->j_delay[l];
            const double at0 = b0 + (T->sp_gp[0 * L + l] * up[l] + T->sp_gn[0 * L + l] * uc[l]);
            const double at1 = b1 + (T->sp_gp[1 * L + l] * up[l] + T->sp_gn[1 * L + l] * uc[l]);
            const double gu0 = g[0 * L + l] * (j < jd ? up[l] : uc[l]);
            const double gu1 = g[1 * L + l] * (j < jd ? up[l] : uc[l]);
            zn0[l] = j == jd ? at0 : b0 + gu0;
            zn1[l] = j == jd ? at1 : b1 + gu1;
            /* the Jacobian sees the branch of the flow map at the middle of the sub-step */
            xb[l] = 0.5 * (z0 + zn0[l]);
        }
        /* stage 1 at q, with the Jacobian */
        eha_twin_friction_k(L, T, &y[EHA_TW_VP * L], vr, ev, th);
        EHA_LANES(l, L)
        {
            const double q[4] = { y[EHA_TW_XP * L + l], y[EHA_TW_VP * L + l], y[EHA_TW_PA * L + l],
                                  y[EHA_TW_PB * L + l] };
            const double hs = T->h[l];
            double k[4];
            eha_hyd_jac_t jc;
            eha_twin_hyd(T, l, q, y[EHA_TW_XS * L + l], xb[l], ev[l], th[l], vr[l], k, &jc);
            const double g = EHA_ROS2_GAMMA * hs;
            eha_hyd_w_t w;
            eha_hyd_w_factor(&jc, g, &w);
            eha_hyd_w_put(&w, wk, l);
            fta[l] = jc.as * y[EHA_TW_VS * L + l];
            ftb[l] = jc.bs * y[EHA_TW_VS * L + l];
            k[2] += g * fta[l];
            k[3] += g * ftb[l];
            eha_hyd_w_solve(&w, k);
            EHA_UNROLL
            for (int i = 0; i < 4; ++i) {
                k1[i][l] = k[i];
                q1[i][l] = q[i] + hs * k[i];
            }
        }
        /* stage 2 at q + hs k1, the spool at the sub-step's end */
        eha_twin_friction_k(L, T, q1[1], vr, ev, th);
        EHA_LANES(l, L)
        {
            const double q[4] = { q1[0][l], q1[1][l], q1[2][l], q1[3][l] };
            const double hs = T->h[l];
            const double g = EHA_ROS2_GAMMA * hs;
            double k[4];
            eha_twin_hyd(T, l, q, zn0[l], xb[l], ev[l], th[l], vr[l], k, NULL);
            EHA_UNROLL
            for (int i = 0; i < 4; ++i) {
                k[i] -= 2.0 * k1[i][l];
            }
            k[2] -= g * fta[l];
            k[3] -= g * ftb[l];
            eha_hyd_w_t w;
            eha_hyd_w_get(&w, wk, l);
            eha_hyd_w_solve(&w, k);
            const int active = j < T->n_sub[l];
            EHA_UNROLL
            for (int i = 0; i < 4; ++i) {
                const double qi = y[(EHA_TW_XP + i) * L + l];
                const double qn = qi + hs * (1.5 * k1[i][l] + 0.5 * k[i]);
                y[(EHA_TW_XP + i) * L + l] = active ? qn : qi;
            }
            y[EHA_TW_XS * L + l] = active ? zn0[l] : y[EHA_TW_XS * L + l];
            y[EHA_TW_VS * L + l] = active ? zn1[l] : y[EHA_TW_VS * L + l];
        }
    }
    EHA_LANES(l, L)
    {
        T->u_prev[l] = uc[l];
    }
}

/* The sensor reading at true position y (mm): noise of std noise_std from rng, then quantised
 * to quant (each only where > 0). */
EHA_INLINE double eha_twin_sense(double y, double noise_std, double quant, eha_rng_t *rng)
{
    if (noise_std > 0.0) {
        y += noise_std * eha_rng_normal(rng);
    }
    if (quant > 0.0) {
        y = quant * floor(y / quant + 0.5);
    }
    return y;
}

/* The per-lane arrays of one serial twin (L = 1). */
EHA_INLINE eha_twin_lanes_t eha_twin_lanes_of(eha_twin_t *t)
{
    eha_twin_lanes_t v;
    eha_twin_params_t *p = &t->p;
    v.overlap = &p->overlap;
    v.p_s = &p->p_s;
    v.p_t = &p->p_t;
    v.dp_tr = &p->dp_tr;
    v.g_v = &p->g_v;
    v.a_a = &p->a_a;
    v.a_b = &p->a_b;
    v.stroke = &p->stroke;
    v.v0_a = &p->v0_a;
    v.v0_b = &p->v0_b;
    v.beta = &p->beta;
    v.c_in = &p->c_in;
    v.c_ex = &p->c_ex;
    v.f_c = &p->f_c;
    v.f_s = &p->f_s;
    v.v_s = &p->v_s;
    v.v_eps = &p->v_eps;
    v.b_v = &p->b_v;
    v.f_load = &p->f_load;
    v.k_es = &p->k_es;
    v.c_es = &p->c_es;
    v.k_v = &t->k_v;
    v.v_min_a = &t->v_min_a;
    v.v_min_b = &t->v_min_b;
    v.inv_open = &t->inv_open;
    v.inv_mass = &t->inv_mass;
    v.h = &t->h;
    v.sp_e = t->sp_e;
    v.sp_g = t->sp_g;
    v.sp_gp = t->sp_gp;
    v.sp_gn = t->sp_gn;
    v.n_sub = &p->n_sub;
    v.j_delay = &t->j_delay;
    v.y = t->y;
    v.u_prev = &t->u_prev;
    return v;
}

#endif
