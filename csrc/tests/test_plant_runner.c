/* Linear plant, noise generator and closed-loop runner. */
#include <string.h>

#include "check.h"
#include "eha/plant/linear.h"
#include "eha/run/runner.h"

static void test_plant_markov(void)
{
    /* Controller canonical form of eq. (10); its impulse response must obey
     * the difference equation of the transfer function. */
    const double a1 = -1.887, a2 = 1.056, a3 = -0.1695;
    const double b1 = -0.03093, b2 = 0.3836, b3 = -0.2738;
    const double phi[9] = { -a1, -a2, -a3, 1, 0, 0, 0, 1, 0 };
    const double gamma[3] = { 1, 0, 0 }, psi[3] = { b1, b2, b3 };
    eha_plant_linear_t p;
    CHECK(eha_plant_linear_init(&p, 3, phi, gamma, psi, -10, 10, 0, 0, 0, 1) == EHA_OK);
    eha_plant_linear_reset(&p, NULL);
    double h[12] = { 0 };
    for (int k = 0; k < 12; ++k) {
        h[k] = eha_plant_linear_measure(&p);
        eha_plant_linear_step(&p, k == 0 ? 1.0 : 0.0);
    }
    const double b[4] = { 0, b1, b2, b3 }, a[4] = { 1, a1, a2, a3 };
    for (int k = 0; k < 12; ++k) {
        double expect = k < 4 ? b[k] : 0.0;
        for (int j = 1; j <= 3 && j <= k; ++j) {
            expect -= a[j] * h[k - j];
        }
        CHECK_NEAR(h[k], expect, 1e-12);
    }
    CHECK_NEAR(eha_deadzone(0.3, 0.5), 0.0, 0.0);
    CHECK_NEAR(eha_deadzone(0.8, 0.5), 0.3, 1e-15);
    CHECK_NEAR(eha_deadzone(-0.8, 0.5), -0.3, 1e-15);
    CHECK(eha_plant_linear_init(&p, 3, phi, gamma, psi, 10, -10, 0, 0, 0, 1) == EHA_ERR_VALUE);
    CHECK(eha_plant_linear_init(&p, 3, phi, gamma, psi, -10, 10, 0, -1, 0, 1) == EHA_ERR_VALUE);
}

static void test_noise(void)
{
    const double phi[1] = { 1 }, gamma[1] = { 0 }, psi[1] = { 1 };
    eha_plant_linear_t p, q;
    CHECK(eha_plant_linear_init(&p, 1, phi, gamma, psi, -1, 1, 0, 0.05, 0, 42) == EHA_OK);
    CHECK(eha_plant_linear_init(&q, 1, phi, gamma, psi, -1, 1, 0, 0.05, 0, 42) == EHA_OK);
    eha_plant_linear_reset(&p, NULL);
    eha_plant_linear_reset(&q, NULL);
    double sum = 0, sum2 = 0;
    const int n = 200000;
    int same = 1;
    for (int k = 0; k < n; ++k) {
        const double y = eha_plant_linear_measure(&p);
        same &= (y == eha_plant_linear_measure(&q));
        sum += y;
        sum2 += y * y;
    }
    CHECK(same);
    const double mean = sum / n, sd = sqrt(sum2 / n - mean * mean);
    CHECK_NEAR(mean, 0.0, 4.0 * 0.05 / sqrt((double)n));
    CHECK_NEAR(sd, 0.05, 0.05 * 0.01);
    /* quantisation to 0.1 mm */
    CHECK(eha_plant_linear_init(&p, 1, phi, gamma, psi, -1, 1, 0, 0, 0.1, 1) == EHA_OK);
    const double x0[1] = { 0.234 };
    eha_plant_linear_reset(&p, x0);
    CHECK_NEAR(eha_plant_linear_measure(&p), 0.2, 1e-15);
}

static eha_controller_config_t pid_config(double kp)
{
    eha_controller_config_t cfg;
    memset(&cfg, 0, sizeof(cfg));
    cfg.kind = EHA_CTRL_PID;
    cfg.ff_nb = cfg.ff_na = 1;
    cfg.ff_b[0] = cfg.ff_a[0] = 1.0;
    cfg.kp = kp;
    cfg.u_min = -10;
    cfg.u_max = 10;
    cfg.y_min = -1e3;
    cfg.y_max = 1e3;
    return cfg;
}

static void test_runner_p_loop(void)
{
    /* y(k+1) = y(k) + 0.1 u(k), u = r - y: the error decays as 0.9^k. */
    const double phi[1] = { 1 }, gamma[1] = { 0.1 }, psi[1] = { 1 };
    eha_plant_linear_t p;
    CHECK(eha_plant_linear_init(&p, 1, phi, gamma, psi, -10, 10, 0, 0, 0, 1) == EHA_OK);
    eha_plant_linear_reset(&p, NULL);
    eha_plant_t plant = eha_plant_linear_interface(&p);
    eha_controller_config_t cfg = pid_config(1.0);
    eha_controller_t ctl;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_OK);
    eha_controller_reset(&ctl, 0.0, 0.0);
    enum { N = 60 };
    double ref[N], y[N], u[N], r[N];
    for (int k = 0; k < N; ++k) {
        ref[k] = 5.0;
    }
    eha_log_t log;
    memset(&log, 0, sizeof(log));
    log.y_true = y;
    log.u = u;
    log.r = r;
    CHECK(eha_run(&ctl, &plant, ref, N, &log) == EHA_OK);
    for (int k = 0; k < N; ++k) {
        CHECK_NEAR(y[k], 5.0 * (1.0 - pow(0.9, k)), 1e-12);
        CHECK_NEAR(u[k], 5.0 * pow(0.9, k), 1e-12);
        CHECK_NEAR(r[k], 5.0, 0.0);
    }
    /* the runner reports a diverging loop */
    cfg = pid_config(-30.0);
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_OK);
    cfg.y_min = -INFINITY;
    cfg.y_max = INFINITY;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_OK);
    eha_controller_reset(&ctl, 0.0, 0.0);
    const double big_gamma[1] = { 1e150 };
    CHECK(eha_plant_linear_init(&p, 1, phi, big_gamma, psi, -1e300, 1e300, 0, 0, 0, 1) == EHA_OK);
    eha_plant_linear_reset(&p, NULL);
    ctl.safety.u_min = -1e300;
    ctl.safety.u_max = 1e300;
    CHECK(eha_run(&ctl, &plant, ref, N, NULL) == EHA_ERR_UNSTABLE);
    CHECK(eha_run(NULL, &plant, ref, N, NULL) == EHA_ERR_ARG);
}

static void test_controller_config_checks(void)
{
    eha_controller_config_t cfg = pid_config(1.0);
    eha_controller_t ctl;
    cfg.kind = 7;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_ERR_ARG);
    cfg = pid_config(1.0);
    cfg.u_max = -20;
    CHECK(eha_controller_init(&ctl, &cfg) != EHA_OK);
    cfg = pid_config(1.0);
    cfg.kind = EHA_CTRL_STATE;
    cfg.n = EHA_MAX_ORDER + 1;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_ERR_ARG);
    CHECK(eha_sizeof_controller_config() == sizeof(eha_controller_config_t));
}

int main(void)
{
    test_plant_markov();
    test_noise();
    test_runner_p_loop();
    test_controller_config_checks();
    return check_report("test_plant_runner");
}
