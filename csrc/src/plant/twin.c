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
    const double q = sqrt(sqrt(r2)); /* (dp^2 + dp_tr^2)^(1/4) */
    *dphi = (0.5 * dp * dp + dp_tr2) / (r2 * q);
    return dp / q;
}

static int positive_finite(double v)
{
    return isfinite(v) && v > 0.0;
}
static int nonneg_finite(double v)
{
    return isfinite(v) && v >= 0.0;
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

void eha_twin_rhs(const eha_twin_t *t, const double *y, double u_c, double *dy, double *jac)
{
    const eha_twin_params_t *p = &t->p;
    const double xs = y[XS], vs = y[VS], x = y[XP], v = y[VP];
    const double pa = y[PA], pb = y[PB];
    const double dp_tr2 = p->dp_tr * p->dp_tr;

    /* spool: v_s' = w_v^2 (u_c/10 - x_s) - 2 zeta_v w_v v_s */
    const double un = eha_clamp(u_c, -10.0, 10.0) / 10.0;
    const double w2 = p->w_v * p->w_v;
    dy[XS] = vs;
    dy[VS] = w2 * (un - xs) - 2.0 * p->zeta_v * p->w_v * vs;

    /* opening o = sign(x_s) max(0, min(|x_s|,1) - e)/(1 - e), do/dx_s */
    const double axs = fabs(xs);
    double o = 0.0, dodx = 0.0;
    if (axs > p->overlap) {
        const double inv = 1.0 / (1.0 - p->overlap);
        o = (fmin(axs, 1.0) - p->overlap) * inv * (xs > 0.0 ? 1.0 : -1.0);
        dodx = axs < 1.0 ? inv : 0.0;
    }
    const double op = o > 0.0 ? o : 0.0, om = o < 0.0 ? -o : 0.0;

    /* per-edge flows K_v o phi(dp) */
    double d_sa, d_at, d_sb, d_bt;
    const double f_sa = flow_root(p->p_s - pa, dp_tr2, &d_sa);
    const double f_at = flow_root(pa - p->p_t, dp_tr2, &d_at);
    const double f_sb = flow_root(p->p_s - pb, dp_tr2, &d_sb);
    const double f_bt = flow_root(pb - p->p_t, dp_tr2, &d_bt);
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
    const double ca = p->beta / va, cb = p->beta / vb;
    dy[PA] = ca * ra;
    dy[PB] = cb * rb;

    /* friction F_f = [F_c + (F_s - F_c) exp(-(v/v_s)^2)] tanh(v/v_eps) + b v */
    const double ev = exp(-(v / p->v_s) * (v / p->v_s));
    const double g = p->f_c + (p->f_s - p->f_c) * ev;
    const double th = tanh(v / p->v_eps);
    const double ff = g * th + p->b_v * v;
    const double dff = (p->f_s - p->f_c) * ev * (-2.0 * v / (p->v_s * p->v_s)) * th +
                       g * (1.0 - th * th) / p->v_eps + p->b_v;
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
    const double im = 1.0 / p->mass;
    dy[XP] = v;
    dy[VP] = (pa * p->a_a - pb * p->a_b - ff - p->f_load + fes) * im;

    if (!jac) {
        return;
    }
    memset(jac, 0, sizeof(double) * N * N);
    jac[XS * N + VS] = 1.0;
    jac[VS * N + XS] = -w2;
    jac[VS * N + VS] = -2.0 * p->zeta_v * p->w_v;
    jac[XP * N + VP] = 1.0;
    jac[VP * N + XP] = dfes_x * im;
    jac[VP * N + VP] = (-dff + dfes_v) * im;
    jac[VP * N + PA] = p->a_a * im;
    jac[VP * N + PB] = -p->a_b * im;
    /* dQ/dx_s (one-sided at o = 0: the side x_s points to) */
    const double sgn_pos = xs >= 0.0 ? 1.0 : 0.0, sgn_neg = 1.0 - sgn_pos;
    const double dqa_xs = kv * dodx * (sgn_pos * f_sa + sgn_neg * f_at);
    const double dqb_xs = -kv * dodx * (sgn_neg * f_sb + sgn_pos * f_bt);
    const double dqa_pa = -kv * (op * d_sa + om * d_at) - 2.0 * gv;
    const double dqb_pb = -kv * (om * d_sb + op * d_bt) - 2.0 * gv;
    jac[PA * N + XS] = ca * dqa_xs;
    jac[PA * N + XP] = -ca / va * dva * ra;
    jac[PA * N + VP] = -ca * p->a_a;
    jac[PA * N + PA] = ca * (dqa_pa - p->c_in - p->c_ex);
    jac[PA * N + PB] = ca * p->c_in;
    jac[PB * N + XS] = cb * dqb_xs;
    jac[PB * N + XP] = -cb / vb * dvb * rb;
    jac[PB * N + VP] = cb * p->a_b;
    jac[PB * N + PA] = cb * p->c_in;
    jac[PB * N + PB] = cb * (dqb_pb - p->c_in - p->c_ex);
}

/* LU with partial pivoting of the N x N matrix m (in place). */
static void lu_factor(double *m, int *piv)
{
    for (int k = 0; k < N; ++k) {
        int best = k;
        double big = fabs(m[k * N + k]);
        for (int i = k + 1; i < N; ++i) {
            const double a = fabs(m[i * N + k]);
            if (a > big) {
                big = a;
                best = i;
            }
        }
        piv[k] = best;
        if (best != k) {
            for (int j = 0; j < N; ++j) {
                const double tmp = m[k * N + j];
                m[k * N + j] = m[best * N + j];
                m[best * N + j] = tmp;
            }
        }
        const double inv = 1.0 / m[k * N + k];
        for (int i = k + 1; i < N; ++i) {
            const double l = m[i * N + k] * inv;
            m[i * N + k] = l;
            for (int j = k + 1; j < N; ++j) {
                m[i * N + j] -= l * m[k * N + j];
            }
        }
    }
}

static void lu_solve(const double *m, const int *piv, double *b)
{
    /* rows were swapped whole, so apply every interchange first (LAPACK) */
    for (int k = 0; k < N; ++k) {
        if (piv[k] != k) {
            const double tmp = b[k];
            b[k] = b[piv[k]];
            b[piv[k]] = tmp;
        }
    }
    for (int k = 0; k < N; ++k) {
        for (int i = k + 1; i < N; ++i) {
            b[i] -= m[i * N + k] * b[k];
        }
    }
    for (int k = N - 1; k >= 0; --k) {
        for (int j = k + 1; j < N; ++j) {
            b[k] -= m[k * N + j] * b[j];
        }
        b[k] /= m[k * N + k];
    }
}

/* One ROS2 step of length h with the command u_c held. */
static void ros2_step(const eha_twin_t *t, double *y, double u_c, double h)
{
    if (!(h > 0.0)) {
        return;
    }
    double jac[N * N], k1[N], k2[N], y1[N];
    int piv[N];
    eha_twin_rhs(t, y, u_c, k1, jac);
    const double gh = ROS2_GAMMA * h;
    for (int i = 0; i < N * N; ++i) {
        jac[i] = -gh * jac[i]; /* W = I - gamma h J */
    }
    for (int i = 0; i < N; ++i) {
        jac[i * N + i] += 1.0;
    }
    lu_factor(jac, piv);
    lu_solve(jac, piv, k1);
    for (int i = 0; i < N; ++i) {
        y1[i] = y[i] + h * k1[i];
    }
    eha_twin_rhs(t, y1, u_c, k2, NULL);
    for (int i = 0; i < N; ++i) {
        k2[i] -= 2.0 * k1[i];
    }
    lu_solve(jac, piv, k2);
    for (int i = 0; i < N; ++i) {
        y[i] += h * (1.5 * k1[i] + 0.5 * k2[i]);
    }
}

void eha_twin_step(eha_twin_t *t, double u)
{
    const eha_twin_params_t *p = &t->p;
    const double uc = isfinite(u) ? eha_clamp(u, -10.0, 10.0) : 0.0;
    const int n = p->n_sub;
    const double h = p->ts / n;
    /* The previous command acts until tau_d after the sample instant, this
     * one from then on; the sub-step holding tau_d is split there. */
    for (int j = 0; j < n; ++j) {
        const double t0 = j * h, t1 = (j + 1) * h;
        if (p->tau_d <= t0) {
            ros2_step(t, t->y, uc, h);
        } else if (p->tau_d >= t1) {
            ros2_step(t, t->y, t->u_prev, h);
        } else {
            ros2_step(t, t->y, t->u_prev, p->tau_d - t0);
            ros2_step(t, t->y, uc, t1 - p->tau_d);
        }
    }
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
