/* Reference schedule and the valve's inverse: hand-computed steps, identities, refusals. */
#include <string.h>

#include "check.h"
#include "eha/control/controller.h"

static void test_schedule_phase_and_blend(void)
{
    eha_sched_t s;
    const double km = 2.0, kh = 0.5, mm = 0.8, mh = 0.2, pcl = 0.5, g = 1.0;
    CHECK(eha_sched_init(&s, 1, &km, &kh, &mm, &mh, &pcl, &g, 2, 4, 1e-6) == EHA_OK);
    const double xd0 = 0.0;
    eha_sched_reset(&s, &xd0, 0.0);
    CHECK_NEAR(s.sigma, 0.0, 0.0); /* at rest: the hold */
    CHECK_NEAR(eha_sched_phase(&s, 0.0, 1), 0.0, 0.0);
    CHECK(s.dir == 0);
    /* a previewed step: move gains at once */
    CHECK_NEAR(eha_sched_phase(&s, 1.0, 1), 1.0, 0.0);
    CHECK(s.dir == 1);
    /* still: settle = 2 samples of move gains, then the blend over ramp = 4 samples */
    const double expect[] = { 1.0, 1.0, 0.75, 0.5, 0.25, 0.0, 0.0, 0.0 };
    for (int k = 0; k < 8; ++k) {
        CHECK_NEAR(eha_sched_phase(&s, 1.0, 1), expect[k], 1e-15);
        CHECK(s.dir == 0);
    }
    /* a step within eps is not motion; a step down is, in direction -1 */
    CHECK_NEAR(eha_sched_phase(&s, 1.0 - 0.5e-6, 1), 0.0, 0.0);
    CHECK_NEAR(eha_sched_phase(&s, 0.5, 1), 1.0, 0.0);
    CHECK(s.dir == -1);
    for (int k = 0; k < 6; ++k) {
        eha_sched_phase(&s, 0.5, 1);
    }
    CHECK_NEAR(s.sigma, 0.0, 0.0);
    /* hold not allowed: move gains in the hold */
    CHECK_NEAR(eha_sched_phase(&s, 0.5, 0), 1.0, 0.0);
    /* the gain and the law at sigma = 0.25 (still = settle + 3) */
    eha_sched_reset(&s, &xd0, 0.0);
    eha_sched_phase(&s, 1.0, 1);
    for (int k = 0; k < 5; ++k) {
        eha_sched_phase(&s, 1.0, 1);
    }
    CHECK_NEAR(s.sigma, 0.25, 1e-15);
    eha_real_t m;
    eha_sched_gain(&s, &m);
    CHECK_NEAR(m, 0.2 + 0.25 * 0.6, 1e-15);
    /* x_d = 0, v = 1, xhat = 0.3: u_ff = 1, K = 0.5 + 0.25 * 1.5 = 0.875, fb = -0.2625 */
    eha_real_t xh = 0.3;
    CHECK_NEAR(eha_sched_law(&s, &xh, 1.0), 1.0 - 0.2625, 1e-15);
    CHECK_NEAR(s.u_ff, 1.0, 0.0);
    CHECK_NEAR(s.fb, -0.2625, 1e-15);
    CHECK_NEAR(s.xd[0], 1.0, 0.0); /* 0.5 * 0 + 1 * 1 */
    /* on the desired state the gains do not matter: u = u_ff = v - K_m x_d */
    xh = 1.0;
    CHECK_NEAR(eha_sched_law(&s, &xh, 1.0), 1.0 - 2.0, 1e-15);
    CHECK_NEAR(s.fb, 0.0, 0.0);
    /* refused */
    CHECK(eha_sched_init(&s, 1, &km, &kh, &mm, &mh, &pcl, &g, 2, 0, 1e-6) == EHA_ERR_VALUE);
    CHECK(eha_sched_init(&s, 1, &km, &kh, &mm, &mh, &pcl, &g, -1, 4, 1e-6) == EHA_ERR_VALUE);
    CHECK(eha_sched_init(&s, 1, &km, &kh, &mm, &mh, &pcl, &g, 2, 4, 0.0) == EHA_ERR_VALUE);
    CHECK(eha_sched_init(&s, 1, &km, &kh, &mm, &mh, &pcl, &g, 2, 4, NAN) == EHA_ERR_VALUE);
    const double bad = NAN;
    CHECK(eha_sched_init(&s, 1, &km, &bad, &mm, &mh, &pcl, &g, 2, 4, 1e-6) == EHA_ERR_VALUE);
    CHECK(eha_sched_init(&s, 0, &km, &kh, &mm, &mh, &pcl, &g, 2, 4, 1e-6) == EHA_ERR_ARG);
    CHECK(eha_sched_init(&s, 1, NULL, &kh, &mm, &mh, &pcl, &g, 2, 4, 1e-6) == EHA_ERR_ARG);
}

/* With sigma = 1 the scheduled law is the plain state feedback u = v - K xhat (sfb.h). */
static void test_schedule_is_the_plain_law_in_moves(void)
{
    const double k[3] = { 0.61, -0.46, 0.083 }, m[3] = { 2.3, 1.9, 1.3 };
    const double phi[9] = { 1.887, -1.056, 0.1695, 1, 0, 0, 0, 1, 0 };
    const double gam[3] = { 1, 0, 0 }, c[3] = { 0, 0, 0 };
    double pcl[9];
    for (int i = 0; i < 9; ++i) {
        pcl[i] = phi[i] - (i < 3 ? k[i] : 0.0);
    }
    eha_sched_t s;
    eha_sfb_t law;
    CHECK(eha_sched_init(&s, 3, k, k, m, m, pcl, gam, 0, 1, 1e-9) == EHA_OK);
    CHECK(eha_sfb_init(&law, 3, k, c, 0.0, EHA_SWITCH_NONE, 0.0, pcl, gam) == EHA_OK);
    const double xd0[3] = { 1.0, 2.0, 3.0 };
    eha_sched_reset(&s, xd0, 0.0);
    eha_sfb_reset(&law, xd0);
    double worst = 0.0;
    for (int j = 0; j < 200; ++j) {
        const eha_real_t xh[3] = { (eha_real_t)(0.01 * j), (eha_real_t)(1.0 - 0.02 * j),
                                   (eha_real_t)(0.5 * (j % 7)) };
        const eha_real_t v = (eha_real_t)(0.1 * (j % 11) - 0.3);
        eha_sched_phase(&s, (eha_real_t)j, 1); /* moving every sample: sigma 1 */
        const double a = (double)eha_sched_law(&s, xh, v), b = (double)eha_sfb_step(&law, xh, v);
        worst = fabs(a - b) > worst ? fabs(a - b) : worst;
    }
    CHECK(worst < 1e-9);
}

static void test_valve_steps_and_learning(void)
{
    eha_valve_t v;
    /* edge 0.2 V, at most 1 V, ramp 4 samples, rates 0.5, margin 0.01 V, tail 1 (last value) */
    CHECK(eha_valve_init(&v, 0.2, 1.0, 4, 0.5, 0.5, 0.01, 1) == EHA_OK);
    CHECK(v.side == 0);
    CHECK_NEAR(v.c, 0.0, 0.0);
    /* a hold with the side unknown: no offset, gain 1; the observer gets the law's command */
    CHECK_NEAR(eha_valve_step(&v, 0, 0.0, 0.1), 0.1, 1e-15);
    CHECK_NEAR(eha_valve_opening(&v, 0.1), 0.1, 0.0);
    CHECK_NEAR(eha_valve_opening(&v, -0.5), -0.5, 0.0); /* the hold rests on the - edge */
    /* a move up: the hold ends (side -1, residual 0.1 V); the offset ramps 0.1 V per sample */
    CHECK_NEAR(eha_valve_step(&v, 1, 1.0, 0.05), 0.1 + 1.05, 1e-15);
    CHECK(v.side == -1);
    CHECK_NEAR(v.fb_hold, 0.1, 1e-15);
    /* with the side known the observer gets the opening past the edge */
    CHECK_NEAR(eha_valve_opening(&v, 1.15), 0.95, 1e-15);
    CHECK_NEAR(eha_valve_opening(&v, 0.15), 0.0, 0.0);
    CHECK_NEAR(eha_valve_opening(&v, -0.5), -0.3, 1e-15);
    CHECK_NEAR(eha_valve_step(&v, 1, 2.0, 0.15), 0.2 + 2.15, 1e-15);
    /* the move ends: edge += 0.5 ((0.15 - 0.1) / 2 - 0.01); slope of fb on u_ff 0.1 -> g+ 0.05 */
    const double c3 = 0.2 - 2.0 * 0.2075 / 4.0;
    CHECK_NEAR(eha_valve_step(&v, 0, 0.0, 0.0), c3, 1e-15);
    CHECK_NEAR(v.edge, 0.2075, 1e-15);
    CHECK_NEAR(v.gain[0], 0.05, 1e-15);
    CHECK_NEAR(v.gain[1], 0.0, 0.0);
    CHECK(v.updates == 2 && v.crossings == 1);
    /* back to the hold's edge: -0.2075 reached in steps of 2 e / 4, never past it */
    CHECK_NEAR(eha_valve_step(&v, 0, 0.0, 0.0), c3 - 0.10375, 1e-15);
    CHECK_NEAR(eha_valve_step(&v, 0, 0.0, 0.0), c3 - 2 * 0.10375, 1e-15);
    CHECK_NEAR(eha_valve_step(&v, 0, 0.0, 0.0), -0.2075, 1e-15);
    CHECK_NEAR(eha_valve_step(&v, 0, 0.0, 0.0), -0.2075, 1e-15);
    /* the learned gain scales a move up and the opening the observer sees */
    eha_valve_opening(&v, -0.3);
    CHECK_NEAR(eha_valve_step(&v, 1, 1.0, 0.0), -0.2075 + 0.10375 + 1.05, 1e-15);
    CHECK_NEAR(eha_valve_opening(&v, 1.2075 + 0.105), 1.105 / 1.05, 1e-14);
    /* a reset keeps what was learned and starts on the hold's edge */
    eha_valve_reset(&v);
    CHECK_NEAR(v.c, -0.2075, 1e-15);
    CHECK_NEAR(v.gain[0], 0.05, 1e-15);
    CHECK(v.side == -1 && v.have_hold == 0);
    /* a move straight from the reset (no hold of n_t samples before it) teaches no edge */
    eha_valve_step(&v, 1, 1.0, 0.3);
    eha_valve_step(&v, 0, 0.0, 0.0);
    CHECK_NEAR(v.edge, 0.2075, 1e-15);
    CHECK(v.have_hold == 0);
    /* a move on the hold's own side teaches no edge either (nothing to cross) */
    eha_valve_step(&v, 0, 0.0, 0.0);
    eha_valve_step(&v, -1, -1.0, 0.5);
    eha_valve_step(&v, 0, 0.0, 0.0);
    CHECK_NEAR(v.edge, 0.2075, 1e-15);
    CHECK(v.crossings == 1);
    /* forget: the initial guess */
    eha_valve_forget(&v);
    CHECK_NEAR(v.edge, 0.2, 0.0);
    CHECK(v.side == 0 && v.updates == 0 && v.crossings == 0);
    CHECK_NEAR(v.gain[0], 0.0, 0.0);
}

static void test_valve_clamps_and_refusals(void)
{
    eha_valve_t v;
    CHECK(eha_valve_init(&v, 0.2, 0.25, 1, 1.0, 1.0, 0.0, 1) == EHA_OK);
    eha_valve_step(&v, 0, 0.0, -1.0);
    eha_valve_opening(&v, 1.0); /* side +1 */
    eha_valve_step(&v, 0, 0.0, -1.0);
    /* a move down after a hold on the + side: a huge residual, the edge stops at edge_max */
    eha_valve_step(&v, -1, -1.0, 0.0);
    CHECK(v.side == 1);
    eha_valve_step(&v, -1, -2.0, -10.0);
    eha_valve_step(&v, 0, 0.0, 0.0);
    CHECK_NEAR(v.edge, 0.25, 0.0);
    CHECK_NEAR(v.gain[1], EHA_VALVE_G_MAX, 0.0); /* slope 10: (1 + 10) - 1 clamped at 1 */
    /* the other way: the edge never goes below 0, the gain not below its minimum */
    eha_valve_step(&v, -1, -1.0, 0.0);
    eha_valve_step(&v, -1, -2.0, 10.0);
    eha_valve_step(&v, 0, 0.0, 0.0);
    CHECK(v.edge >= 0.0);
    CHECK_NEAR(v.gain[1], EHA_VALVE_G_MIN, 0.0);
    CHECK(eha_valve_init(&v, -0.1, 1.0, 4, 0.5, 0.5, 0.0, 1) == EHA_ERR_VALUE);
    CHECK(eha_valve_init(&v, 0.3, 0.2, 4, 0.5, 0.5, 0.0, 1) == EHA_ERR_VALUE);
    CHECK(eha_valve_init(&v, 0.2, 1.0, 0, 0.5, 0.5, 0.0, 1) == EHA_ERR_VALUE);
    CHECK(eha_valve_init(&v, 0.2, 1.0, 4, 1.5, 0.5, 0.0, 1) == EHA_ERR_VALUE);
    CHECK(eha_valve_init(&v, 0.2, 1.0, 4, 0.5, -0.1, 0.0, 1) == EHA_ERR_VALUE);
    CHECK(eha_valve_init(&v, 0.2, 1.0, 4, 0.5, 0.5, -0.01, 1) == EHA_ERR_VALUE);
    CHECK(eha_valve_init(&v, 0.2, 1.0, 4, 0.5, 0.5, 0.0, 0) == EHA_ERR_VALUE);
    CHECK(eha_valve_init(&v, NAN, 1.0, 4, 0.5, 0.5, 0.0, 1) == EHA_ERR_VALUE);
    CHECK(eha_valve_init(&v, 0.2, INFINITY, 4, 0.5, 0.5, 0.0, 1) == EHA_ERR_VALUE);
    CHECK(eha_valve_init(NULL, 0.2, 1.0, 4, 0.5, 0.5, 0.0, 1) == EHA_ERR_ARG);
}

/* A state controller of eq. (10) without switching, as the fuzz target's baseline. */
static void lqr_config(eha_controller_config_t *c)
{
    memset(c, 0, sizeof(*c));
    c->kind = EHA_CTRL_STATE;
    c->n = 3;
    const double phi[9] = { 1.887, -1.056, 0.1695, 1, 0, 0, 0, 1, 0 };
    memcpy(c->phi, phi, sizeof phi);
    c->gamma[0] = 1.0;
    c->psi[0] = -0.03093;
    c->psi[1] = 0.3836;
    c->psi[2] = -0.2738;
    c->obs_gain[0] = 2.2998;
    c->obs_gain[1] = 1.8953;
    c->obs_gain[2] = 1.3360;
    c->x_eq[0] = c->x_eq[1] = c->x_eq[2] = 12.3;
    c->k[0] = 0.6141;
    c->k[1] = -0.4608;
    c->k[2] = 0.0825;
    for (int i = 0; i < 9; ++i) {
        c->phi_cl[i] = phi[i] - (i < 3 ? c->k[i] : 0.0);
    }
    c->switch_mode = EHA_SWITCH_NONE;
    c->ff_nb = 5;
    c->ff_na = 2;
    c->ff_preview = 2;
    const double b[5] = { -0.1028, 0.1397, -0.0724, 0.0142, -0.00077 };
    memcpy(c->ff_b, b, sizeof b);
    c->ff_a[0] = -0.03093;
    c->ff_a[1] = 0.02352;
    c->u_min = -10.0;
    c->u_max = 10.0;
    c->y_min = -INFINITY;
    c->y_max = INFINITY;
    c->sched_eps = 1e-9;
}

static void test_controller_scheduled_chain(void)
{
    eha_controller_config_t cfg;
    lqr_config(&cfg);
    eha_controller_t plain, sched;
    CHECK(eha_controller_init(&plain, &cfg) == EHA_OK);
    /* a schedule whose hold design is the move design: the plain chain, to rounding */
    cfg.sched_on = 1;
    memcpy(cfg.k_hold, cfg.k, sizeof cfg.k);
    memcpy(cfg.m_hold, cfg.obs_gain, sizeof cfg.obs_gain);
    cfg.sched_settle = 10;
    cfg.sched_ramp = 20;
    CHECK(eha_controller_init(&sched, &cfg) == EHA_OK);
    CHECK(sched.ext_on == 1 && sched.valve_on == 0);
    eha_controller_reset(&plain, 10.0, 10.0);
    eha_controller_reset(&sched, 10.0, 10.0);
    double worst = 0.0;
    for (int k = 0; k < 400; ++k) {
        const eha_real_t r = (eha_real_t)(k < 100 ? 10.0 : 10.0 + 0.05 * (k - 100));
        const eha_real_t y = (eha_real_t)(10.0 + 0.01 * (k % 13));
        const double a = (double)eha_controller_step(&plain, y, r);
        const double b = (double)eha_controller_step(&sched, y, r);
        worst = fabs(a - b) > worst ? fabs(a - b) : worst;
    }
    CHECK(worst < 1e-9);
    /* hold gains of their own: the blended gain is written into the observer in a hold */
    for (int i = 0; i < 3; ++i) {
        cfg.m_hold[i] = 0.1 * cfg.obs_gain[i];
    }
    CHECK(eha_controller_init(&sched, &cfg) == EHA_OK);
    eha_controller_reset(&sched, 10.0, 10.0);
    eha_controller_step(&sched, 10.0, 10.0);
    CHECK_NEAR(sched.obs.m[0], 0.1 * cfg.obs_gain[0], 1e-12);
    /* the valve's inverse: its offset is in u - u_lin, the observer gets the opening */
    cfg.valve_on = 1;
    cfg.valve_edge = 0.2;
    cfg.valve_edge_max = 0.5;
    cfg.valve_ramp = 1;
    cfg.valve_tail = 1;
    cfg.valve_rate_edge = 0.5;
    cfg.valve_rate_gain = 0.5;
    CHECK(eha_controller_init(&sched, &cfg) == EHA_OK);
    eha_controller_reset(&sched, 10.0, 10.0);
    eha_controller_step(&sched, 10.0, 10.0);
    eha_controller_step(&sched, 10.0, 10.5); /* a move up: offset +edge at once (ramp 1) */
    const double e = (double)sched.valve.edge;
    CHECK(e > 0.0 && e <= 0.5);
    CHECK_NEAR(sched.c, e, 1e-15);
    const double u = (double)sched.u;
    CHECK_NEAR(sched.obs.u_prev, u > e ? u - e : (u < -e ? u + e : 0.0), 1e-15);
    CHECK(eha_controller_forget(&sched) == EHA_OK);
    CHECK(eha_controller_forget(&plain) == EHA_ERR_ARG);
    /* refused: switching, both compensations, flags other than 0/1, eps 0 */
    eha_controller_config_t bad = cfg;
    bad.switch_mode = EHA_SWITCH_SIGN;
    bad.k_sw = 1.0;
    CHECK(eha_controller_init(&sched, &bad) == EHA_ERR_VALUE);
    bad = cfg;
    bad.comp_db = 0.1;
    bad.comp_db_width = 0.1;
    CHECK(eha_controller_init(&sched, &bad) == EHA_ERR_VALUE);
    bad = cfg;
    bad.sched_on = 2;
    CHECK(eha_controller_init(&sched, &bad) == EHA_ERR_ARG);
    bad = cfg;
    bad.sched_eps = 0.0;
    CHECK(eha_controller_init(&sched, &bad) == EHA_ERR_VALUE);
    bad = cfg;
    bad.valve_ramp = 0;
    CHECK(eha_controller_init(&sched, &bad) == EHA_ERR_VALUE);
}

int main(void)
{
    test_schedule_phase_and_blend();
    test_schedule_is_the_plain_law_in_moves();
    test_valve_steps_and_learning();
    test_valve_clamps_and_refusals();
    test_controller_scheduled_chain();
    return check_report("test_sched_valve");
}
