/* Overlap/friction compensation and iterative learning: hand-computed steps and identities. */
#include <string.h>

#include "check.h"
#include "eha/control/controller.h"

static void test_comp_steps(void)
{
    eha_comp_t cp;
    /* d_db 0.2 V over a 0.1 V ramp; friction 0.05 V complete at 0.5 mm/sample */
    CHECK(eha_comp_init(&cp, 0.2, 0.1, 0.05, 0.5) == EHA_OK);
    eha_comp_reset(&cp, 10.0);
    CHECK(eha_comp_active(&cp));
    /* u_nom 0.05 V: half the ramp, 0.1 V; reference still: no friction term */
    CHECK_NEAR(eha_comp_step(&cp, 0.05, 10.0), 0.1, 1e-15);
    /* u_nom -1 V: the full -0.2 V; reference step +0.25 mm: half of 0.05 V */
    CHECK_NEAR(eha_comp_step(&cp, -1.0, 10.25), -0.2 + 0.025, 1e-15);
    /* a fast step back saturates the friction term at -0.05 V */
    CHECK_NEAR(eha_comp_step(&cp, 3.0, 9.0), 0.2 - 0.05, 1e-15);
    CHECK_NEAR(cp.out, 0.15, 1e-15);
    /* off: both amplitudes 0 */
    CHECK(eha_comp_init(&cp, 0.0, 1.0, 0.0, 1.0) == EHA_OK);
    CHECK(!eha_comp_active(&cp));
    /* refused: negative amplitude, zero or non-finite width */
    CHECK(eha_comp_init(&cp, -0.1, 0.1, 0.0, 1.0) == EHA_ERR_VALUE);
    CHECK(eha_comp_init(&cp, 0.1, 0.0, 0.0, 1.0) == EHA_ERR_VALUE);
    CHECK(eha_comp_init(&cp, 0.0, 0.0, 0.1, 0.0) == EHA_ERR_VALUE);
    CHECK(eha_comp_init(&cp, 0.1, 0.1, 0.0, 0.0) == EHA_OK); /* the unused width may be 0 */
    eha_comp_reset(&cp, 0.0);
    CHECK_NEAR(eha_comp_step(&cp, 1.0, 5.0), 0.1, 1e-15);
    CHECK(eha_comp_init(&cp, 0.1, 0.1, 0.0, NAN) == EHA_ERR_VALUE);
    CHECK(eha_comp_init(NULL, 0.1, 0.1, 0.0, 1.0) == EHA_ERR_ARG);
}

#define LEN 64

static void test_ilc_update_identities(void)
{
    double corr[LEN], err[LEN];
    const double one = 1.0;
    eha_ilc_t ilc;
    /* L = 1, no lead, no filter: dv = gamma e */
    CHECK(eha_ilc_init(&ilc, corr, err, LEN, 0.5, 0.0, 1, &one, 1, &one, 0) == EHA_OK);
    for (int k = 0; k < LEN; ++k) {
        CHECK_NEAR(eha_ilc_step(&ilc, (double)k), 0.0, 0.0);
    }
    CHECK(eha_ilc_step(&ilc, 99.0) == 0.0); /* beyond the trial: nothing */
    CHECK(eha_ilc_update(&ilc) == EHA_OK);
    for (int k = 0; k < LEN; ++k) {
        CHECK_NEAR(corr[k], 0.5 * (double)k, 1e-15);
    }
    /* the next trial adds to it: dv2 = dv1 + gamma e2, and the step returns dv(k) */
    for (int k = 0; k < LEN; ++k) {
        CHECK_NEAR(eha_ilc_step(&ilc, 2.0), 0.5 * (double)k, 1e-15);
    }
    CHECK(eha_ilc_update(&ilc) == EHA_OK);
    CHECK_NEAR(corr[10], 5.0 + 1.0, 1e-15);
    CHECK(ilc.trials == 2);
    /* lead 2 with L = 2 - z^-1: f(k) = 2 e(k+2) - e(k+1), the error held beyond the end */
    const double b[2] = { 2.0, -1.0 };
    CHECK(eha_ilc_init(&ilc, corr, err, LEN, 1.0, 0.0, 2, b, 1, &one, 2) == EHA_OK);
    for (int k = 0; k < LEN; ++k) {
        (void)eha_ilc_step(&ilc, (double)(k * k));
    }
    CHECK(eha_ilc_update(&ilc) == EHA_OK);
    CHECK_NEAR(corr[0], 2.0 * 4.0 - 0.0, 1e-12); /* the filter at rest before e(2): f(0) = 2 e(2) */
    CHECK_NEAR(corr[5], 2.0 * 49.0 - 36.0, 1e-12);
    CHECK_NEAR(corr[LEN - 1], 2.0 * 3969.0 - 3969.0, 1e-12);
    /* Q: unit gain at DC (a constant stays), zero phase (an impulse spreads symmetrically) */
    CHECK(eha_ilc_init(&ilc, corr, err, LEN, 1.0, 0.7, 1, &one, 1, &one, 0) == EHA_OK);
    for (int k = 0; k < LEN; ++k) {
        (void)eha_ilc_step(&ilc, 3.0);
    }
    CHECK(eha_ilc_update(&ilc) == EHA_OK);
    for (int k = 0; k < LEN; ++k) {
        CHECK_NEAR(corr[k], 3.0, 1e-12);
    }
    eha_ilc_forget(&ilc);
    CHECK(corr[7] == 0.0 && ilc.trials == 0);
    for (int k = 0; k < LEN; ++k) {
        (void)eha_ilc_step(&ilc, k == 32 ? 1.0 : 0.0);
    }
    CHECK(eha_ilc_update(&ilc) == EHA_OK);
    /* forward then backward first-order: h(j) = (1-q)^2 q^|j| / (1 - q^2) away from the ends */
    const double q = 0.7, peak = (1.0 - q) * (1.0 - q) / (1.0 - q * q);
    CHECK_NEAR(corr[32], peak, 1e-9);
    for (int j = 1; j < 10; ++j) {
        CHECK_NEAR(corr[32 - j], corr[32 + j], 1e-9);
        CHECK_NEAR(corr[32 + j], peak * pow(q, (double)j), 1e-6);
    }
    /* a partial trial learns over what was recorded only */
    eha_ilc_forget(&ilc);
    CHECK(eha_ilc_update(&ilc) == EHA_ERR_ARG);
    /* refused: overlapping storage, gain outside (0, 2), pole outside [0, 1), unstable result */
    CHECK(eha_ilc_init(&ilc, corr, corr + 8, LEN, 0.5, 0.0, 1, &one, 1, &one, 0) == EHA_ERR_ARG);
    CHECK(eha_ilc_init(&ilc, corr, err, LEN, 2.0, 0.0, 1, &one, 1, &one, 0) == EHA_ERR_VALUE);
    CHECK(eha_ilc_init(&ilc, corr, err, LEN, 0.5, 1.0, 1, &one, 1, &one, 0) == EHA_ERR_VALUE);
    CHECK(eha_ilc_init(&ilc, corr, err, 0, 0.5, 0.0, 1, &one, 1, &one, 0) == EHA_ERR_ARG);
    const double a_bad[2] = { 1.0, -1.5 }; /* L = 1 / (1 - 1.5 z^-1) grows without bound */
    CHECK(eha_ilc_init(&ilc, corr, err, LEN, 0.5, 0.0, 1, &one, 2, a_bad, 0) == EHA_OK);
    for (int k = 0; k < LEN; ++k) {
        (void)eha_ilc_step(&ilc, 1e300);
    }
    CHECK(eha_ilc_update(&ilc) == EHA_ERR_UNSTABLE);
    CHECK(corr[LEN - 1] == 0.0); /* left as it was */
}

/* A first-order chain: phi = 1, gamma = 1, psi = 1, M = 0 (the estimate runs open loop),
 * K = 0.5, feedforward a pass-through. */
static eha_controller_config_t first_order(void)
{
    eha_controller_config_t cfg;
    memset(&cfg, 0, sizeof(cfg));
    cfg.kind = EHA_CTRL_STATE;
    cfg.n = 1;
    cfg.phi[0] = 1.0;
    cfg.gamma[0] = 1.0;
    cfg.psi[0] = 1.0;
    cfg.x_eq[0] = 1.0;
    cfg.k[0] = 0.5;
    cfg.phi_cl[0] = 0.5;
    cfg.ff_nb = cfg.ff_na = 1;
    cfg.ff_b[0] = cfg.ff_a[0] = 1.0;
    cfg.u_min = -10.0;
    cfg.u_max = 10.0;
    cfg.y_min = -INFINITY;
    cfg.y_max = INFINITY;
    return cfg;
}

static void test_controller_with_compensation(void)
{
    eha_controller_config_t cfg = first_order();
    cfg.comp_db = 0.2;
    cfg.comp_db_width = 0.5;
    eha_controller_t ctl;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_OK);
    eha_controller_reset(&ctl, 0.0, 0.0);
    /* k = 0: v = 1, xhat = 0, x_d = 0: u_nom = 1 -> c = 0.2; law 1 - 0.5 * 0 = 1; u = 1.2,
     * and the observer is handed the 1.0 past the overlap */
    CHECK_NEAR(eha_controller_step(&ctl, 0.0, 1.0), 1.2, 1e-15);
    CHECK_NEAR(ctl.c, 0.2, 1e-15);
    CHECK_NEAR(ctl.obs.u_prev, 1.0, 1e-15);
    /* k = 1: xhat = 0 + 1.0 = 1, x_d = 0.5 * 0 + 1 = 1: u_nom = 0.5 -> c = 0.2; law 0.5 */
    CHECK_NEAR(eha_controller_step(&ctl, 0.0, 1.0), 0.7, 1e-15);
    CHECK_NEAR(ctl.obs.u_prev, 0.5, 1e-15);
    /* with a disturbance state (n = 2, the last one cancelled with gain 1): u_nom less it */
    cfg.n = 2;
    const double phi2[4] = { 1.0, 1.0, 0.0, 1.0 };
    memcpy(cfg.phi, phi2, sizeof phi2);
    cfg.gamma[1] = 0.0;
    cfg.psi[1] = 0.0;
    cfg.x_eq[1] = 0.0;
    cfg.k[1] = 1.0;
    cfg.phi_cl[0] = 0.5;
    cfg.phi_cl[1] = cfg.phi_cl[2] = cfg.phi_cl[3] = 0.0;
    cfg.obs_dist = 1;
    cfg.obs_gain[0] = 0.0;
    cfg.obs_gain[1] = 1.0; /* the innovation goes to the disturbance estimate */
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_OK);
    eha_controller_reset(&ctl, 0.0, 0.0);
    /* y = 0.3, r = 0: xbar = 0, innovation 0.3 -> dhat = 0.3; u_nom = 0 - 0 - 0.3: c = -0.12;
     * law = 0 - 0.5 * 0 - 1 * 0.3 = -0.3; u = -0.42 */
    CHECK_NEAR(eha_controller_step(&ctl, 0.3, 0.0), -0.42, 1e-15);
    CHECK_NEAR(ctl.obs.u_prev, -0.3, 1e-15);
    cfg.obs_dist = 2;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_ERR_ARG);
    /* a PID has no compensation or learning */
    cfg = first_order();
    cfg.kind = EHA_CTRL_PID;
    cfg.kp = 1.0;
    cfg.comp_db = 0.1;
    cfg.comp_db_width = 0.1;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_ERR_VALUE);
}

static void test_controller_with_learning(void)
{
    eha_controller_config_t cfg = first_order();
    double corr[4], err[4];
    eha_controller_t ctl;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_OK);
    CHECK(eha_controller_attach_ilc(&ctl, corr, err, 4) == EHA_ERR_ARG); /* no ilc_gain */
    cfg.ilc_gain = 2.5;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_ERR_VALUE);
    cfg.ilc_gain = 0.5;
    CHECK(eha_controller_init(&ctl, &cfg) == EHA_OK);
    CHECK(eha_controller_learn(&ctl) == EHA_ERR_ARG); /* no storage yet */
    CHECK(eha_controller_attach_ilc(&ctl, corr, err, 4) == EHA_OK);
    eha_controller_reset(&ctl, 0.0, 0.0);
    /* trial 1: y = 0 while r = 2: e = 2 every sample; v = r */
    for (int k = 0; k < 4; ++k) {
        (void)eha_controller_step(&ctl, 0.0, 2.0);
        CHECK_NEAR(ctl.v, 2.0, 1e-15);
    }
    CHECK(eha_controller_learn(&ctl) == EHA_OK);
    /* trial 2 (after a reset): v = r + gamma L e = 2 + 0.5 * 2 (L = the pass-through filter) */
    eha_controller_reset(&ctl, 0.0, 0.0);
    (void)eha_controller_step(&ctl, 0.0, 2.0);
    CHECK_NEAR(ctl.v, 3.0, 1e-15);
    CHECK_NEAR(corr[3], 1.0, 1e-15);
}

int main(void)
{
    test_comp_steps();
    test_ilc_update_identities();
    test_controller_with_compensation();
    test_controller_with_learning();
    return check_report("test_comp_ilc");
}
