/* Physics checks of the nonlinear twin that hold without Python. */
#include <string.h>

#include "check.h"
#include "eha/plant/twin.h"

static eha_twin_params_t bench(void)
{
    eha_twin_params_t p;
    memset(&p, 0, sizeof(p));
    p.ts = 0.005;
    p.tau_d = 0.001;
    p.n_sub = 5;
    p.w_v = 190.0;
    p.zeta_v = 0.25;
    p.overlap = 0.02;
    p.q_n = 32.0 / 60000.0;
    p.dp_n = 5e5;
    p.dp_tr = 2e5;
    p.g_v = 1e-13;
    p.p_s = 80e5;
    p.p_t = 1e5;
    p.a_a = 3.1172e-3;
    p.a_b = 2.4104e-3;
    p.stroke = 0.3;
    p.v0_a = 1e-4;
    p.v0_b = 1e-4;
    p.beta = 1e9;
    p.c_in = 2e-13;
    p.c_ex = 0.0;
    p.mass = 20.0;
    p.f_c = 200.0;
    p.f_s = 260.0;
    p.v_s = 0.005;
    p.v_eps = 1e-5;
    p.b_v = 1500.0;
    p.f_load = 0.0;
    p.k_es = 5e7;
    p.c_es = 2e4;
    p.noise_std = 0.02;
    p.quant = 0.005;
    p.seed = 7;
    return p;
}

static void test_init_rejects(void)
{
    eha_twin_t t;
    eha_twin_params_t p = bench();
    CHECK(eha_twin_init(&t, &p) == EHA_OK);
    CHECK(eha_twin_init(NULL, &p) == EHA_ERR_ARG);
    p = bench();
    p.a_b = p.a_a; /* rod >= bore */
    CHECK(eha_twin_init(&t, &p) == EHA_ERR_VALUE);
    p = bench();
    p.p_s = p.p_t; /* supply <= tank */
    CHECK(eha_twin_init(&t, &p) == EHA_ERR_VALUE);
    p = bench();
    p.beta = -1.0;
    CHECK(eha_twin_init(&t, &p) == EHA_ERR_VALUE);
    p = bench();
    p.mass = NAN;
    CHECK(eha_twin_init(&t, &p) == EHA_ERR_VALUE);
    p = bench();
    p.tau_d = 2.0 * p.ts;
    CHECK(eha_twin_init(&t, &p) == EHA_ERR_VALUE);
    p = bench();
    p.f_s = 0.5 * p.f_c; /* static below Coulomb */
    CHECK(eha_twin_init(&t, &p) == EHA_ERR_VALUE);
    p = bench();
    p.n_sub = 0;
    CHECK(eha_twin_init(&t, &p) == EHA_ERR_ARG);
}

/* Reset: at rest, force balance, so every derivative except the pressure
 * drift of the leakages is zero. */
static void test_reset_equilibrium(void)
{
    eha_twin_t t;
    eha_twin_params_t p = bench();
    p.f_load = 1500.0;
    CHECK(eha_twin_init(&t, &p) == EHA_OK);
    eha_twin_reset(&t, 120.0);
    double x[EHA_TWIN_NSTATE + 1], dy[EHA_TWIN_NSTATE];
    eha_twin_get_state(&t, x);
    CHECK_NEAR(x[2], 0.120, 1e-15);
    CHECK_NEAR(x[4] * p.a_a - x[5] * p.a_b, p.f_load, 1e-6);
    CHECK_NEAR(x[4] + x[5], p.p_s + p.p_t, 1e-6);
    eha_twin_rhs(&t, x, 0.0, dy, NULL);
    CHECK_NEAR(dy[3], 0.0, 1e-9);
    CHECK_NEAR(eha_twin_position(&t), 120.0, 1e-12);
}

/* Held opening, both directions: the steady velocity solves
 *   A_A v = K_v o sqrt(p_S - p_A),  A_B v = K_v o sqrt(p_B - p_T),
 *   p_A A_A - p_B A_B = F_c + b v                      (extending)
 * i.e. (A_A^3 + A_B^3)/(K_v o)^2 v^2 + b v + F_c - (A_A p_S - A_B p_T) = 0,
 * and with the roles of supply and tank swapped when retracting. */
static double steady_speed(const eha_twin_params_t *p, double o, int extend)
{
    const double kv = p->q_n / sqrt(p->dp_n);
    const double a = (p->a_a * p->a_a * p->a_a + p->a_b * p->a_b * p->a_b) / (kv * o * kv * o);
    const double drive =
        extend ? p->a_a * p->p_s - p->a_b * p->p_t : p->a_b * p->p_s - p->a_a * p->p_t;
    const double c = p->f_c - drive;
    return (-p->b_v + sqrt(p->b_v * p->b_v - 4.0 * a * c)) / (2.0 * a);
}

static void test_steady_velocity(void)
{
    eha_twin_params_t p = bench();
    p.dp_tr = 1e3; /* turbulent orifices: phi = sqrt to 1e-6 here */
    p.c_in = 0.0;
    p.g_v = 0.0;
    p.tau_d = 0.0;
    const double u[2] = { 1.0, -1.0 };
    for (int d = 0; d < 2; ++d) {
        eha_twin_t t;
        CHECK(eha_twin_init(&t, &p) == EHA_OK);
        eha_twin_reset(&t, 150.0);
        for (int k = 0; k < 60; ++k) { /* 0.3 s to settle */
            eha_twin_step(&t, u[d]);
        }
        const double y0 = eha_twin_position(&t);
        for (int k = 0; k < 100; ++k) { /* 0.5 s measured */
            eha_twin_step(&t, u[d]);
        }
        const double v = (eha_twin_position(&t) - y0) / 1000.0 / 0.5;
        const double o = (fabs(u[d]) / 10.0 - p.overlap) / (1.0 - p.overlap);
        const double expect = steady_speed(&p, o, d == 0);
        CHECK(expect > 0.01);
        CHECK_NEAR(fabs(v), expect, 2e-3 * expect);
        CHECK(d == 0 ? v > 0.0 : v < 0.0);
    }
}

/* A brisk command sweep at mid-stroke keeps p_T <= p <= p_S. */
static void test_pressure_bounds(void)
{
    eha_twin_t t;
    eha_twin_params_t p = bench();
    CHECK(eha_twin_init(&t, &p) == EHA_OK);
    eha_twin_reset(&t, 150.0);
    double pmin = 1e30, pmax = -1e30, ymin = 1e30, ymax = -1e30;
    for (int k = 0; k < 2000; ++k) {
        const double tk = k * p.ts;
        const double u = 3.0 * sin(6.283185307179586 * (1.0 + 2.0 * tk) * tk);
        eha_twin_step(&t, u);
        double x[EHA_TWIN_NSTATE + 1];
        eha_twin_get_state(&t, x);
        pmin = fmin(pmin, fmin(x[4], x[5]));
        pmax = fmax(pmax, fmax(x[4], x[5]));
        ymin = fmin(ymin, 1000.0 * x[2]);
        ymax = fmax(ymax, 1000.0 * x[2]);
    }
    CHECK(pmin >= p.p_t);
    CHECK(pmax <= p.p_s);
    CHECK(ymax - ymin > 5.0); /* it did move */
    CHECK(ymin > 0.0 && ymax < 300.0);
}

/* Full command into each end stop and back: finite, bounded, and it leaves
 * the stop again. */
static void test_end_stops(void)
{
    eha_twin_t t;
    eha_twin_params_t p = bench();
    CHECK(eha_twin_init(&t, &p) == EHA_OK);
    eha_twin_reset(&t, 150.0);
    double ymin = 1e30, ymax = -1e30, pmax = 0.0, pmin = 1e30;
    int finite = 1;
    for (int k = 0; k < 8000; ++k) {
        const double u = (k < 2000 || k >= 6000) ? 10.0 : -10.0;
        eha_twin_step(&t, u);
        double x[EHA_TWIN_NSTATE + 1];
        eha_twin_get_state(&t, x);
        for (int i = 0; i < EHA_TWIN_NSTATE; ++i) {
            finite &= isfinite(x[i]);
        }
        ymin = fmin(ymin, 1000.0 * x[2]);
        ymax = fmax(ymax, 1000.0 * x[2]);
        pmin = fmin(pmin, fmin(x[4], x[5]));
        pmax = fmax(pmax, fmax(x[4], x[5]));
        if (k == 1999) {
            CHECK(1000.0 * x[2] > 299.0); /* sits on the rod-out stop */
        }
        if (k == 5999) {
            CHECK(1000.0 * x[2] < 1.0); /* and on the rod-in stop */
        }
    }
    CHECK(finite);
    CHECK(ymax < 301.0);
    CHECK(ymin > -1.0);
    CHECK(pmax <= 1.01 * p.p_s);
    CHECK(pmin >= 0.0);
    CHECK(eha_twin_position(&t) > 299.0);
}

static void test_seed(void)
{
    eha_twin_t a, b, c;
    eha_twin_params_t p = bench();
    CHECK(eha_twin_init(&a, &p) == EHA_OK);
    CHECK(eha_twin_init(&b, &p) == EHA_OK);
    p.seed = 8;
    CHECK(eha_twin_init(&c, &p) == EHA_OK);
    int same = 1, differ = 0;
    for (int k = 0; k < 500; ++k) {
        const double ya = eha_twin_measure(&a), yb = eha_twin_measure(&b);
        const double yc = eha_twin_measure(&c);
        same &= (ya == yb);
        differ |= (ya != yc);
        const double u = 2.0 * sin(0.05 * k);
        eha_twin_step(&a, u);
        eha_twin_step(&b, u);
        eha_twin_step(&c, u);
    }
    CHECK(same);
    CHECK(differ);
    /* reset reseeds: the same sequence again */
    eha_twin_reset(&a, 150.0);
    eha_twin_reset(&b, 150.0);
    const double y1 = eha_twin_measure(&a);
    eha_twin_step(&b, 0.0);
    eha_twin_reset(&b, 150.0);
    CHECK(eha_twin_measure(&b) == y1);
}

/* The spool is stepped exactly: from rest, a command held from tau_d on gives the step
 * response of the second-order spool over t - tau_d,
 *   x_s = u/10 (1 - e^(-zeta w t') (cos(w_d t') + zeta/sqrt(1 - zeta^2) sin(w_d t'))),
 * whatever the sub-step count, and where the delay falls inside a sub-step. */
static void test_spool_exact_with_delay(void)
{
    const int subs[3] = { 1, 3, 7 };
    for (int c = 0; c < 3; ++c) {
        eha_twin_params_t p = bench();
        p.n_sub = subs[c];
        p.tau_d = 0.0013; /* inside a sub-step for every count above */
        eha_twin_t t;
        CHECK(eha_twin_init(&t, &p) == EHA_OK);
        eha_twin_reset(&t, 150.0);
        const double u = 4.0, w = p.w_v, z = p.zeta_v, wd = w * sqrt(1.0 - z * z);
        for (int k = 1; k <= 6; ++k) {
            eha_twin_step(&t, u);
            double x[EHA_TWIN_NSTATE + 1];
            eha_twin_get_state(&t, x);
            const double tp = k * p.ts - p.tau_d;
            const double xs =
                u / 10.0 *
                (1.0 - exp(-z * w * tp) * (cos(wd * tp) + z / sqrt(1.0 - z * z) * sin(wd * tp)));
            CHECK_NEAR(x[0], xs, 1e-12);
            CHECK_NEAR(x[6], u, 0.0);
        }
    }
}

int main(void)
{
    test_init_rejects();
    test_reset_equilibrium();
    test_steady_velocity();
    test_pressure_bounds();
    test_end_stops();
    test_seed();
    test_spool_exact_with_delay();
    return check_report("test_twin");
}
