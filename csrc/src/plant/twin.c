/* Nonlinear digital twin of the bench.  Equations in eha/twin.h; each
 * term is repeated beside the line that computes it. */
#include <math.h>
#include <string.h>

#include "eha/plant/twin.h"
#include "common/internal.h"

#define N EHA_TWIN_NSTATE
/* state indices */
enum { XS = 0, VS = 1, XP = 2, VP = 3, PA = 4, PB = 5 };

/* ROS2: gamma = 1 + 1/sqrt(2), L-stable. */
static const double ROS2_GAMMA = 1.7071067811865475;

/* phi(dp) = dp / (dp^2 + dp_tr^2)^(1/4): signed square root with a laminar
 * (linear) core of slope 1/sqrt(dp_tr) around dp = 0; *dphi its derivative
 * (dp^2/2 + dp_tr^2) / (dp^2 + dp_tr^2)^(5/4). */
static double flow_root(double dp, double dp_tr2, double *dphi)
{
    const double r2 = dp * dp + dp_tr2;
    const double iq = 1.0 / sqrt(sqrt(r2)); /* (dp^2 + dp_tr^2)^(-1/4) */
    const double iq2 = iq * iq;
    *dphi = (0.5 * dp * dp + dp_tr2) * (iq2 * iq2 * iq);
    return dp * iq;
}

static int positive_finite(double v)
{
    return isfinite(v) && v > 0.0;
}
static int nonneg_finite(double v)
{
    return isfinite(v) && v >= 0.0;
}

/* exp(A) of a 2 x 2 matrix (row-major): with s = tr(A)/2 and M = A - s I, M^2 = d I,
 * d = s^2 - det(A), so exp(A) = e^s (ch I + sh M) with ch, sh = cosh, sinh(sqrt d)/sqrt d
 * (cos, sin(sqrt -d)/sqrt -d for d < 0). */
static void expm2(const double *a, double *e)
{
    const double s = 0.5 * (a[0] + a[3]);
    const double d = s * s - (a[0] * a[3] - a[1] * a[2]);
    const double r = sqrt(fabs(d));
    double ch, sh; /* e^s cosh(r), e^s sinh(r)/r, or their cos, sin forms */
    if (r < 1e-5) {
        const double es = exp(s);
        ch = es * (1.0 + 0.5 * d);
        sh = es * (1.0 + d / 6.0);
    } else if (d > 0.0) {
        /* from the two real exponents, so that e^s cosh(r) cannot overflow as inf * 0 */
        const double ep = exp(s + r), em = exp(s - r);
        ch = 0.5 * (ep + em);
        sh = 0.5 * (ep - em) / r;
    } else {
        const double es = exp(s);
        ch = es * cos(r);
        sh = es * sin(r) / r;
    }
    e[0] = ch + sh * (a[0] - s);
    e[1] = sh * a[1];
    e[2] = sh * a[2];
    e[3] = ch + sh * (a[3] - s);
}

/* The spool over a time dt with the command held: z(dt) = E z(0) + G u, exact (it is linear).
 * S = [[0, 1], [-w^2, -2 zeta w]], B = [0, w^2/10]; G = S^-1 (E - I) B. */
static void spool_map(const eha_twin_params_t *p, double dt, double *e, double *g)
{
    const double w = p->w_v, z = p->zeta_v;
    const double a[4] = { 0.0, dt, -w * w * dt, -2.0 * z * w * dt };
    expm2(a, e);
    g[0] = (1.0 - e[3] - 2.0 * z * w * e[1]) / 10.0;
    g[1] = e[1] * w * w / 10.0;
}

eha_status_t eha_twin_init(eha_twin_t *t, const eha_twin_params_t *p)
{
    if (!t || !p) {
        return EHA_ERR_ARG;
    }
    if (p->n_sub < 1 || p->n_sub > EHA_TWIN_MAX_SUB) {
        return EHA_ERR_ARG;
    }
    const int ok = positive_finite(p->ts) && nonneg_finite(p->tau_d) && p->tau_d <= p->ts &&
                   positive_finite(p->w_v) && positive_finite(p->zeta_v) &&
                   nonneg_finite(p->overlap) && p->overlap < 1.0 && positive_finite(p->q_n) &&
                   positive_finite(p->dp_n) && positive_finite(p->dp_tr) && nonneg_finite(p->g_v) &&
                   nonneg_finite(p->p_t) && positive_finite(p->p_s) && p->p_s > p->p_t &&
                   positive_finite(p->a_a) && positive_finite(p->a_b) && p->a_b < p->a_a &&
                   positive_finite(p->stroke) && positive_finite(p->v0_a) &&
                   positive_finite(p->v0_b) && positive_finite(p->beta) && nonneg_finite(p->c_in) &&
                   nonneg_finite(p->c_ex) && positive_finite(p->mass) && nonneg_finite(p->f_c) &&
                   nonneg_finite(p->f_s) && p->f_s >= p->f_c && positive_finite(p->v_s) &&
                   positive_finite(p->v_eps) && nonneg_finite(p->b_v) && isfinite(p->f_load) &&
                   positive_finite(p->k_es) && nonneg_finite(p->c_es) &&
                   nonneg_finite(p->noise_std) && nonneg_finite(p->quant);
    if (!ok) {
        return EHA_ERR_VALUE;
    }
    memset(t, 0, sizeof(*t));
    t->p = *p;
    double dphi;
    t->k_v = p->q_n / flow_root(p->dp_n, p->dp_tr * p->dp_tr, &dphi);
    t->v_min_a = 0.1 * p->v0_a;
    t->v_min_b = 0.1 * p->v0_b;
    t->inv_open = 1.0 / (1.0 - p->overlap);
    t->inv_mass = 1.0 / p->mass;
    /* spool maps: a whole sub-step, and the one the held command changes in (at tau_d) */
    const double h = p->ts / p->n_sub;
    t->h = h;
    spool_map(p, h, t->sp_e, t->sp_g);
    int jd = (int)floor(p->tau_d / h);
    if (jd > p->n_sub) {
        jd = p->n_sub;
    }
    t->j_delay = jd;
    double ea[4], ga[2], eb[4], gb[2];
    /* previous command over [0, a), new one after */
    const double a = eha_clamp(p->tau_d - jd * h, 0.0, h);
    spool_map(p, a, ea, ga);
    spool_map(p, h - a, eb, gb);
    t->sp_gp[0] = eb[0] * ga[0] + eb[1] * ga[1];
    t->sp_gp[1] = eb[2] * ga[0] + eb[3] * ga[1];
    t->sp_gn[0] = gb[0];
    t->sp_gn[1] = gb[1];
    eha_twin_reset(t, 500.0 * p->stroke);
    /* Values that pass the checks above can still be so extreme that what is derived
     * from them overflows (found by csrc/tests/fuzz_init.c): refuse them too. */
    if (!isfinite(t->k_v) || !(t->k_v > 0.0) || !isfinite(500.0 * p->stroke) ||
        !eha_all_finite(t->y, N)) {
        return EHA_ERR_VALUE;
    }
    return EHA_OK;
}

void eha_twin_reset(eha_twin_t *t, double y0_mm)
{
    const eha_twin_params_t *p = &t->p;
    memset(t->y, 0, sizeof(t->y));
    t->y[XP] = y0_mm / 1000.0;
    /* Force equilibrium p_A A_A - p_B A_B = F_L with p_A + p_B = p_S + p_T
     * (the level the null leakage of a symmetric valve settles to). */
    const double sum = p->p_s + p->p_t;
    t->y[PA] = (p->f_load + sum * p->a_b) / (p->a_a + p->a_b);
    t->y[PB] = sum - t->y[PA];
    t->u_prev = 0.0;
    eha_rng_seed(&t->rng, p->seed);
}

/* Non-zero entries of the Jacobian of the hydraulic and mechanical part q = [x, v, p_A, p_B]
 * (row x is [0, 1, 0, 0]); as, bs: d p_A', d p_B' / d x_s. */
typedef struct {
    double vx, vv, va, vb;
    double ax, av, aa, ab, as;
    double bx, bv, ba, bb, bs;
} hyd_jac_t;

/* q' = f(q, x_s): flows, chambers, friction, end stops.  The opening is taken at x_s; its
 * derivative (and so which valve edges the Jacobian sees) on the branch of the flow map that
 * xb lies on: the integrator passes a point inside the step, so that a step starting on a
 * kink of the map (x_s = +-e, +-1) sees the side it moves into. */
static void hydraulics(const eha_twin_t *restrict t, const double *restrict q, double xs, double xb,
                       double *restrict dq, hyd_jac_t *restrict jac)
{
    const eha_twin_params_t *p = &t->p;
    const double x = q[0], v = q[1], pa = q[2], pb = q[3];
    const double dp_tr2 = p->dp_tr * p->dp_tr;

    /* opening o = sign(x_s) max(0, min(|x_s|,1) - e)/(1 - e), do/dx_s on xb's branch */
    const double axs = fabs(xs), axb = fabs(xb);
    const double inv = t->inv_open;
    double o = 0.0;
    if (axs > p->overlap) {
        o = ((axs < 1.0 ? axs : 1.0) - p->overlap) * inv * (xs > 0.0 ? 1.0 : -1.0);
    }
    const double dodx = (axb > p->overlap && axb < 1.0) ? inv : 0.0;
    const double op = o > 0.0 ? o : 0.0, om = o < 0.0 ? -o : 0.0;
    const int side_pos = xb >= 0.0;

    /* per-edge flows K_v o phi(dp), only on edges that are open or opening */
    double f_sa = 0.0, f_at = 0.0, f_sb = 0.0, f_bt = 0.0;
    double d_sa = 0.0, d_at = 0.0, d_sb = 0.0, d_bt = 0.0;
    if (op > 0.0 || (side_pos && dodx > 0.0)) {
        f_sa = flow_root(p->p_s - pa, dp_tr2, &d_sa);
        f_bt = flow_root(pb - p->p_t, dp_tr2, &d_bt);
    }
    if (om > 0.0 || (!side_pos && dodx > 0.0)) {
        f_at = flow_root(pa - p->p_t, dp_tr2, &d_at);
        f_sb = flow_root(p->p_s - pb, dp_tr2, &d_sb);
    }
    const double kv = t->k_v, gv = p->g_v;
    /* Q_A = K_v [o+ phi(p_S - p_A) - o- phi(p_A - p_T)] + G_v (p_S + p_T - 2 p_A) */
    const double qa = kv * (op * f_sa - om * f_at) + gv * (p->p_s + p->p_t - 2.0 * pa);
    /* Q_B = K_v [o- phi(p_S - p_B) - o+ phi(p_B - p_T)] + G_v (p_S + p_T - 2 p_B) */
    const double qb = kv * (om * f_sb - op * f_bt) + gv * (p->p_s + p->p_t - 2.0 * pb);

    /* volumes V_A = V_0A + A_A x, V_B = V_0B + A_B (L - x), floored */
    double va = p->v0_a + p->a_a * x, vb = p->v0_b + p->a_b * (p->stroke - x);
    double dva = p->a_a, dvb = -p->a_b;
    if (va < t->v_min_a) {
        va = t->v_min_a;
        dva = 0.0;
    }
    if (vb < t->v_min_b) {
        vb = t->v_min_b;
        dvb = 0.0;
    }
    /* p_A' = beta/V_A (Q_A - C_in (p_A - p_B) - C_ex (p_A - p_T) - A_A v) */
    const double q_in = p->c_in * (pa - pb);
    const double ra = qa - q_in - p->c_ex * (pa - p->p_t) - p->a_a * v;
    /* p_B' = beta/V_B (Q_B + C_in (p_A - p_B) - C_ex (p_B - p_T) + A_B v) */
    const double rb = qb + q_in - p->c_ex * (pb - p->p_t) + p->a_b * v;
    const double iva = 1.0 / va, ivb = 1.0 / vb;
    const double ca = p->beta * iva, cb = p->beta * ivb;
    dq[2] = ca * ra;
    dq[3] = cb * rb;

    /* friction F_f = [F_c + (F_s - F_c) exp(-(v/v_s)^2)] tanh(v/v_eps) + b v; beyond the
     * arguments where exp underflows and tanh rounds to +-1 the library calls are skipped */
    const double vr = v / p->v_s, ve = v / p->v_eps;
    const double ev = vr * vr < 746.0 ? exp(-vr * vr) : 0.0;
    const double g = p->f_c + (p->f_s - p->f_c) * ev;
    const double th = fabs(ve) < 20.0 ? tanh(ve) : (ve > 0.0 ? 1.0 : -1.0);
    const double ff = g * th + p->b_v * v;
    /* end stops: one-sided spring-dampers that only push */
    double fes = 0.0, dfes_x = 0.0, dfes_v = 0.0;
    if (x < 0.0) {
        const double f = -p->k_es * x - p->c_es * v;
        if (f > 0.0) {
            fes = f;
            dfes_x = -p->k_es;
            dfes_v = -p->c_es;
        }
    } else if (x > p->stroke) {
        const double f = -p->k_es * (x - p->stroke) - p->c_es * v;
        if (f < 0.0) {
            fes = f;
            dfes_x = -p->k_es;
            dfes_v = -p->c_es;
        }
    }
    /* m v' = p_A A_A - p_B A_B - F_f(v) - F_L + F_es */
    const double im = t->inv_mass;
    dq[0] = v;
    dq[1] = (pa * p->a_a - pb * p->a_b - ff - p->f_load + fes) * im;

    if (!jac) {
        return;
    }
    const double dff = (p->f_s - p->f_c) * ev * (-2.0 * vr / p->v_s) * th +
                       g * (1.0 - th * th) / p->v_eps + p->b_v;
    jac->vx = dfes_x * im;
    jac->vv = (-dff + dfes_v) * im;
    jac->va = p->a_a * im;
    jac->vb = -p->a_b * im;
    /* dQ/dx_s on xb's side */
    const double sgn_pos = side_pos ? 1.0 : 0.0, sgn_neg = 1.0 - sgn_pos;
    const double dqa_xs = kv * dodx * (sgn_pos * f_sa + sgn_neg * f_at);
    const double dqb_xs = -kv * dodx * (sgn_neg * f_sb + sgn_pos * f_bt);
    const double dqa_pa = -kv * (op * d_sa + om * d_at) - 2.0 * gv;
    const double dqb_pb = -kv * (om * d_sb + op * d_bt) - 2.0 * gv;
    jac->as = ca * dqa_xs;
    jac->ax = -ca * iva * dva * ra;
    jac->av = -ca * p->a_a;
    jac->aa = ca * (dqa_pa - p->c_in - p->c_ex);
    jac->ab = ca * p->c_in;
    jac->bs = cb * dqb_xs;
    jac->bx = -cb * ivb * dvb * rb;
    jac->bv = cb * p->a_b;
    jac->ba = cb * p->c_in;
    jac->bb = cb * (dqb_pb - p->c_in - p->c_ex);
}

void eha_twin_rhs(const eha_twin_t *t, const double *y, double u_c, double *dy, double *jac)
{
    const eha_twin_params_t *p = &t->p;
    /* spool: v_s' = w_v^2 (u_c/10 - x_s) - 2 zeta_v w_v v_s */
    const double un = eha_clamp(u_c, -10.0, 10.0) / 10.0;
    const double w2 = p->w_v * p->w_v;
    dy[XS] = y[VS];
    dy[VS] = w2 * (un - y[XS]) - 2.0 * p->zeta_v * p->w_v * y[VS];
    hyd_jac_t hj;
    hydraulics(t, y + XP, y[XS], y[XS], dy + XP, jac ? &hj : NULL);
    if (!jac) {
        return;
    }
    memset(jac, 0, sizeof(double) * N * N);
    jac[XS * N + VS] = 1.0;
    jac[VS * N + XS] = -w2;
    jac[VS * N + VS] = -2.0 * p->zeta_v * p->w_v;
    jac[XP * N + VP] = 1.0;
    jac[VP * N + XP] = hj.vx;
    jac[VP * N + VP] = hj.vv;
    jac[VP * N + PA] = hj.va;
    jac[VP * N + PB] = hj.vb;
    jac[PA * N + XS] = hj.as;
    jac[PA * N + XP] = hj.ax;
    jac[PA * N + VP] = hj.av;
    jac[PA * N + PA] = hj.aa;
    jac[PA * N + PB] = hj.ab;
    jac[PB * N + XS] = hj.bs;
    jac[PB * N + XP] = hj.bx;
    jac[PB * N + VP] = hj.bv;
    jac[PB * N + PA] = hj.ba;
    jac[PB * N + PB] = hj.bb;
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
} hyd_w_t;

static void w_factor(const hyd_jac_t *restrict j, double g, hyd_w_t *restrict w)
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
static void w_solve(const hyd_w_t *restrict w, double *restrict r)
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

/* One ROS2 step of length hs of the hydraulic part with the spool position a known function
 * of time: x_s = xs0 at the start and xs1 at the end, moving at vs0 at the start.  ROS2 on the
 * system made autonomous (t' = 1), i.e. with the time derivative f_t = df/dx_s * vs0:
 *   W k1 = f(t0, q) + g f_t,   W k2 = f(t0 + hs, q + hs k1) - 2 k1 - g f_t,
 *   q+ = q + hs (3/2 k1 + 1/2 k2),   W = I - g J,  g = gamma hs. */
static void ros2_hyd(const eha_twin_t *t, double *q, double xs0, double vs0, double xs1, double xb,
                     double hs)
{
    double k1[4], k2[4], q1[4];
    hyd_jac_t j;
    hyd_w_t w;
    hydraulics(t, q, xs0, xb, k1, &j);
    const double g = ROS2_GAMMA * hs;
    w_factor(&j, g, &w);
    const double fta = j.as * vs0, ftb = j.bs * vs0;
    k1[2] += g * fta;
    k1[3] += g * ftb;
    w_solve(&w, k1);
    for (int i = 0; i < 4; ++i) {
        q1[i] = q[i] + hs * k1[i];
    }
    hydraulics(t, q1, xs1, xb, k2, NULL);
    for (int i = 0; i < 4; ++i) {
        k2[i] -= 2.0 * k1[i];
    }
    k2[2] -= g * fta;
    k2[3] -= g * ftb;
    w_solve(&w, k2);
    for (int i = 0; i < 4; ++i) {
        q[i] += hs * (1.5 * k1[i] + 0.5 * k2[i]);
    }
}

void eha_twin_step(eha_twin_t *t, double u)
{
    const eha_twin_params_t *p = &t->p;
    const double uc = isfinite(u) ? eha_clamp(u, -10.0, 10.0) : 0.0;
    const double up = t->u_prev;
    const double *e = t->sp_e, *g = t->sp_g;
    double z[2] = { t->y[XS], t->y[VS] };
    /* The previous command acts until tau_d after the sample instant, this one from then on:
     * the spool is linear and stepped exactly, with the change inside its sub-step map, so the
     * hydraulic steps never split there. */
    for (int j = 0; j < p->n_sub; ++j) {
        double zn[2];
        zn[0] = e[0] * z[0] + e[1] * z[1];
        zn[1] = e[2] * z[0] + e[3] * z[1];
        if (j < t->j_delay) {
            zn[0] += g[0] * up;
            zn[1] += g[1] * up;
        } else if (j == t->j_delay) {
            zn[0] += t->sp_gp[0] * up + t->sp_gn[0] * uc;
            zn[1] += t->sp_gp[1] * up + t->sp_gn[1] * uc;
        } else {
            zn[0] += g[0] * uc;
            zn[1] += g[1] * uc;
        }
        /* the Jacobian sees the branch of the flow map at the middle of the sub-step */
        ros2_hyd(t, t->y + XP, z[0], z[1], zn[0], 0.5 * (z[0] + zn[0]), t->h);
        z[0] = zn[0];
        z[1] = zn[1];
    }
    t->y[XS] = z[0];
    t->y[VS] = z[1];
    t->u_prev = uc;
}

double eha_twin_position(const eha_twin_t *t)
{
    return 1000.0 * t->y[XP];
}

double eha_twin_measure(eha_twin_t *t)
{
    double y = eha_twin_position(t);
    if (t->p.noise_std > 0.0) {
        y += t->p.noise_std * eha_rng_normal(&t->rng);
    }
    if (t->p.quant > 0.0) {
        y = t->p.quant * floor(y / t->p.quant + 0.5);
    }
    return y;
}

void eha_twin_get_state(const eha_twin_t *t, double *x)
{
    memcpy(x, t->y, sizeof(t->y));
    x[N] = t->u_prev;
}

eha_status_t eha_twin_set_state(eha_twin_t *t, const double *x)
{
    if (!t || !x) {
        return EHA_ERR_ARG;
    }
    if (!eha_all_finite(x, N + 1)) {
        return EHA_ERR_VALUE;
    }
    memcpy(t->y, x, sizeof(t->y));
    t->u_prev = x[N];
    return EHA_OK;
}

static double measure_cb(void *self)
{
    return eha_twin_measure(self);
}
static double position_cb(void *self)
{
    return eha_twin_position(self);
}
static void step_cb(void *self, double u)
{
    eha_twin_step(self, u);
}

eha_plant_t eha_twin_interface(eha_twin_t *t)
{
    eha_plant_t plant = { t, measure_cb, position_cb, step_cb };
    return plant;
}

size_t eha_sizeof_twin(void)
{
    return sizeof(eha_twin_t);
}
size_t eha_sizeof_twin_params(void)
{
    return sizeof(eha_twin_params_t);
}
