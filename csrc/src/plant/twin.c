/* Nonlinear digital twin of the bench.  Equations in eha/twin.h; each
 * term is repeated beside the line that computes it. */
#include <math.h>
#include <string.h>

#include "eha/plant/twin.h"
#include "common/internal.h"
#include "plant/twin_kernels.h"

#define N EHA_TWIN_NSTATE
/* state indices */
enum { XS = 0, VS = 1, XP = 2, VP = 3, PA = 4, PB = 5 };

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
    t->k_v = p->q_n / eha_flow_root(p->dp_n, p->dp_tr * p->dp_tr, &dphi);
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

void eha_twin_rhs(const eha_twin_t *t, const double *y, double u_c, double *dy, double *jac)
{
    const eha_twin_params_t *p = &t->p;
    /* spool: v_s' = w_v^2 (u_c/10 - x_s) - 2 zeta_v w_v v_s */
    const double un = eha_clamp(u_c, -10.0, 10.0) / 10.0;
    const double w2 = p->w_v * p->w_v;
    dy[XS] = y[VS];
    dy[VS] = w2 * (un - y[XS]) - 2.0 * p->zeta_v * p->w_v * y[VS];
    /* the lane kernel's arithmetic on one lane: its arrays read, never written */
    const eha_twin_lanes_t v = eha_twin_lanes_of((eha_twin_t *)t);
    double vr, ev, th;
    eha_twin_friction_k(1, &v, &y[VP], &vr, &ev, &th);
    eha_hyd_jac_t hj;
    eha_twin_hyd(&v, 0, y + XP, y[XS], y[XS], ev, th, vr, dy + XP, jac ? &hj : NULL);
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

void eha_twin_step(eha_twin_t *t, double u)
{
    const eha_twin_lanes_t v = eha_twin_lanes_of(t);
    eha_twin_step_k(1, &v, &u);
}

double eha_twin_position(const eha_twin_t *t)
{
    return 1000.0 * t->y[XP];
}

double eha_twin_measure(eha_twin_t *t)
{
    return eha_twin_sense(eha_twin_position(t), t->p.noise_std, t->p.quant, &t->rng);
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
