#include "eha/control/controller.h"

#include <string.h>

#include "common/internal.h"
#include "control/kernels.h"

/* The scheduled chain: a schedule (hold gains) and/or the valve's inverse.  Without a schedule
 * the hold gains are the move gains, so the blend changes nothing. */
static eha_status_t ext_init(eha_controller_t *ctl, const eha_controller_config_t *cfg, int comp_on)
{
    if ((cfg->sched_on != 0 && cfg->sched_on != 1) || (cfg->valve_on != 0 && cfg->valve_on != 1)) {
        return EHA_ERR_ARG;
    }
    if (!cfg->sched_on && !cfg->valve_on) {
        return EHA_OK;
    }
#if !EHA_WITH_SCHEDULE
    (void)ctl;
    (void)comp_on;
    return EHA_ERR_ARG; /* compiled without it */
#else
    if (cfg->switch_mode != EHA_SWITCH_NONE || comp_on) {
        return EHA_ERR_VALUE; /* the scheduled law has no switching; one compensation of the valve */
    }
    const int n = cfg->n;
    const double *k_hold = cfg->sched_on ? cfg->k_hold : cfg->k;
    const double *m_hold = cfg->sched_on ? cfg->m_hold : cfg->obs_gain;
    const int settle = cfg->sched_on ? cfg->sched_settle : 0;
    const int ramp = cfg->sched_on ? cfg->sched_ramp : 1;
    eha_status_t st = eha_sched_init(&ctl->sched, n, cfg->k, k_hold, cfg->obs_gain, m_hold,
                                     cfg->phi_cl, cfg->gamma, settle, ramp, cfg->sched_eps);
    if (st != EHA_OK) {
        return st;
    }
    if (cfg->valve_on) {
        st = eha_valve_init(&ctl->valve, cfg->valve_edge, cfg->valve_edge_max, cfg->valve_ramp,
                            cfg->valve_rate_edge, cfg->valve_rate_gain, cfg->valve_margin,
                            cfg->valve_tail);
        if (st != EHA_OK) {
            return st;
        }
    }
    ctl->ext_on = 1;
    ctl->valve_on = cfg->valve_on;
    return EHA_OK;
#endif
}

eha_status_t eha_controller_init(eha_controller_t *ctl, const eha_controller_config_t *cfg)
{
    if (!ctl || !cfg) {
        return EHA_ERR_ARG;
    }
    memset(ctl, 0, sizeof(*ctl));
    ctl->kind = cfg->kind;
    eha_status_t st = eha_safety_init(&ctl->safety, cfg->u_min, cfg->u_max, cfg->du_max, cfg->y_min,
                                      cfg->y_max, cfg->u_fault);
    if (st != EHA_OK) {
        return st;
    }
    st = eha_ff_init(&ctl->ff, cfg->ff_nb, cfg->ff_b, cfg->ff_na, cfg->ff_a, cfg->ff_preview);
    if (st != EHA_OK) {
        return st;
    }
    const int comp_on = cfg->comp_db != 0.0 || cfg->comp_fc != 0.0;
    if ((comp_on && !EHA_WITH_COMPENSATION) || (cfg->ilc_gain != 0.0 && !EHA_WITH_ILC)) {
        return EHA_ERR_ARG; /* a block this build leaves out */
    }
    if (cfg->kind == EHA_CTRL_PID) {
        if (comp_on || cfg->ilc_gain != 0.0) {
            return EHA_ERR_VALUE; /* both act on the state chain's feedforward and observer */
        }
        if (!isfinite(cfg->u_eq)) {
            return EHA_ERR_VALUE; /* as for state feedback: never replace a given number */
        }
        ctl->u_eq = cfg->u_eq;
        return eha_pid_init(&ctl->pid, cfg->kp, cfg->ki, cfg->kd, cfg->alpha, cfg->u_min,
                            cfg->u_max);
    }
    if (cfg->kind != EHA_CTRL_STATE) {
        return EHA_ERR_ARG;
    }
    const int n = cfg->n;
    if (n < 1 || n > EHA_MAX_ORDER || (EHA_FIXED_ORDER >= 0 && n != EHA_FIXED_ORDER)) {
        return EHA_ERR_ARG;
    }
    if (!eha_all_finite(cfg->x_eq, n) || !isfinite(cfg->u_eq)) {
        return EHA_ERR_VALUE;
    }
    memcpy(ctl->x_eq, cfg->x_eq, sizeof(double) * (size_t)n);
    ctl->u_eq = cfg->u_eq;
    st = eha_observer_init(&ctl->obs, n, cfg->phi, cfg->gamma, cfg->psi, cfg->obs_gain);
    if (st != EHA_OK) {
        return st;
    }
    if (cfg->obs_dist != 0 && cfg->obs_dist != 1) {
        return EHA_ERR_ARG;
    }
    ctl->obs_dist = cfg->obs_dist;
    if (EHA_WITH_COMPENSATION && comp_on) {
        st = eha_comp_init(&ctl->comp, cfg->comp_db, cfg->comp_db_width, cfg->comp_fc,
                           cfg->comp_v_width);
        if (st != EHA_OK) {
            return st;
        }
        ctl->comp_on = 1;
    }
    if (cfg->ilc_gain != 0.0 &&
        !(cfg->ilc_gain > 0.0 && cfg->ilc_gain < 2.0 && cfg->ilc_q >= 0.0 && cfg->ilc_q < 1.0)) {
        return EHA_ERR_VALUE;
    }
    ctl->ilc_gain = cfg->ilc_gain;
    ctl->ilc_q = cfg->ilc_q;
    st = ext_init(ctl, cfg, comp_on);
    if (st != EHA_OK) {
        return st;
    }
    return eha_sfb_init(&ctl->sfb, n, cfg->k, cfg->c, cfg->k_sw, (eha_switch_t)cfg->switch_mode,
                        cfg->phi_bl, cfg->phi_cl, cfg->gamma);
}

void eha_controller_reset(eha_controller_t *ctl, double y0, double r0)
{
    const double u0 = ctl->u_eq * y0;
    eha_ff_reset(&ctl->ff, r0);
    eha_safety_reset(&ctl->safety, u0);
    if (ctl->kind == EHA_CTRL_PID || EHA_FIXED_ORDER == 0) { /* a PID-only build has no other */
        /* At rest the integral alone holds the command that keeps y0. */
        const double ki = (double)ctl->pid.ki;
        const double integ0 = ki != 0.0 ? u0 / ki : 0.0;
        eha_pid_reset(&ctl->pid, integ0, r0 - y0);
    } else {
        double x[EHA_MAX_ORDER];
        const int n = ctl->obs.n;
        for (int i = 0; i < n; ++i) {
            x[i] = ctl->x_eq[i] * y0;
        }
        eha_observer_reset(&ctl->obs, x, u0);
        for (int i = 0; i < n; ++i) {
            x[i] = ctl->x_eq[i] * r0;
        }
        eha_sfb_reset(&ctl->sfb, x);
        if (EHA_WITH_COMPENSATION && ctl->comp_on) {
            eha_comp_reset(&ctl->comp, r0);
        }
        if (EHA_WITH_ILC && ctl->ilc_on) {
            eha_ilc_start(&ctl->ilc);
        }
#if EHA_WITH_SCHEDULE
        if (ctl->ext_on) {
            for (int i = 0; i < n; ++i) {
                x[i] = ctl->x_eq[i] * r0;
            }
            eha_sched_reset(&ctl->sched, x, r0);
        }
        if (ctl->valve_on) {
            eha_valve_reset(&ctl->valve);
        }
#endif
    }
    ctl->r = (eha_real_t)r0;
    ctl->v = (eha_real_t)(ctl->ff.dc_gain * r0);
    ctl->s = 0;
    ctl->c = 0;
    ctl->u_raw = ctl->u = (eha_real_t)u0;
}

void eha_ctl_learned(eha_controller_t *one, eha_real_t y)
{
#if EHA_WITH_ILC
    one->v += (eha_real_t)eha_ilc_step(&one->ilc, (double)(one->r - y));
#else
    (void)one;
    (void)y;
#endif
}

void eha_ctl_compensate(eha_controller_t *one, eha_real_t r_ahead)
{
#if EHA_WITH_COMPENSATION
    /* the command the model asks for without feedback on the estimation error (x_d(k), before
     * the law advances it), less the disturbance estimate the law cancels */
    const int n = one->obs.n;
    eha_real_t u_nom = one->v - eha_dot_r(n, one->sfb.k, one->sfb.xd);
    if (one->obs_dist) {
        u_nom -= one->sfb.k[n - 1] * one->obs.xhat[n - 1];
    }
    one->c = eha_comp_step(&one->comp, u_nom, r_ahead);
#else
    (void)one;
    (void)r_ahead;
#endif
}

#if EHA_WITH_SCHEDULE
/* The scheduled chain (controller.h): schedule, feedforward, observer with the blended gain,
 * the law in its error form, the valve's inverse, safety. */
static eha_real_t ext_step(eha_controller_t *ctl, eha_real_t y, eha_real_t r_preview)
{
    const int hold_ok = !ctl->valve_on || ctl->valve.side != 0; /* hold gains once it can hold */
    eha_sched_phase(&ctl->sched, r_preview, hold_ok);
    ctl->v = eha_ff_step(&ctl->ff, r_preview, &ctl->r);
    if (EHA_WITH_ILC && ctl->ilc_on) {
        eha_ctl_learned(ctl, y);
    }
    eha_sched_gain(&ctl->sched, ctl->obs.m);
    const eha_real_t *xhat = eha_observer_step(&ctl->obs, y);
    const eha_real_t u_lin = eha_sched_law(&ctl->sched, xhat, ctl->v);
    ctl->u_raw = ctl->valve_on
                     ? eha_valve_step(&ctl->valve, ctl->sched.dir, ctl->sched.u_ff, ctl->sched.fb)
                     : u_lin;
    ctl->c = ctl->u_raw - u_lin;
    ctl->s = 0;
    ctl->u = eha_safety_step(&ctl->safety, ctl->u_raw, y);
    eha_observer_commit(&ctl->obs, ctl->valve_on ? eha_valve_opening(&ctl->valve, ctl->u) : ctl->u);
    return ctl->u;
}
#endif

eha_real_t eha_controller_step(eha_controller_t *ctl, eha_real_t y, eha_real_t r_preview)
{
#if EHA_WITH_SCHEDULE
    if (ctl->ext_on) {
        return ext_step(ctl, y, r_preview);
    }
#endif
    const eha_ctl_shape_t sh = eha_ctl_shape_of(ctl);
    const eha_ctl_lanes_t c = eha_ctl_lanes_of(ctl);
#if EHA_FIXED_ORDER >= 0
    /* a target's build: one body, the kind read at run time (init accepts the one order; 0 is
     * PID only), so that each block's code is there once */
    eha_controller_k(&sh, &c, 1, EHA_FIXED_ORDER ? sh.kind : EHA_CTRL_PID, EHA_FIXED_ORDER, sh.mode,
                     ctl, &y, &r_preview);
#else
    /* the host's: orders 2-4 as constants, so that the kernels unroll and fuse into one body
     * per order */
    switch (sh.kind == EHA_CTRL_PID ? 0 : sh.n) {
    case 0:
        eha_controller_k(&sh, &c, 1, EHA_CTRL_PID, 0, 0, ctl, &y, &r_preview);
        break;
    case 2:
        eha_controller_k(&sh, &c, 1, EHA_CTRL_STATE, 2, sh.mode, ctl, &y, &r_preview);
        break;
    case 3:
        eha_controller_k(&sh, &c, 1, EHA_CTRL_STATE, 3, sh.mode, ctl, &y, &r_preview);
        break;
    case 4:
        eha_controller_k(&sh, &c, 1, EHA_CTRL_STATE, 4, sh.mode, ctl, &y, &r_preview);
        break;
    default:
        eha_controller_k(&sh, &c, 1, EHA_CTRL_STATE, sh.n, sh.mode, ctl, &y, &r_preview);
        break;
    }
#endif
    return ctl->u;
}

eha_status_t eha_controller_attach_ilc(eha_controller_t *ctl, double *corr, double *err, size_t len)
{
    if (!EHA_WITH_ILC || !ctl || ctl->kind != EHA_CTRL_STATE || ctl->ilc_gain == 0.0) {
        return EHA_ERR_ARG;
    }
    const eha_ff_t *ff = &ctl->ff;
    /* the learning filter in double; ff holds it as eha_real_t (float in an EHA_REAL_FLOAT build) */
    double b[EHA_MAX_FF_COEFS], a[EHA_MAX_FF_COEFS];
    for (int i = 0; i < ff->nb; ++i) {
        b[i] = (double)ff->b[i];
    }
    for (int i = 0; i < ff->na; ++i) {
        a[i] = (double)ff->a[i];
    }
    const eha_status_t st = eha_ilc_init(&ctl->ilc, corr, err, len, ctl->ilc_gain, ctl->ilc_q,
                                         ff->nb, b, ff->na, a, ff->preview);
    ctl->ilc_on = st == EHA_OK;
    return st;
}

eha_status_t eha_controller_learn(eha_controller_t *ctl)
{
    if (!EHA_WITH_ILC || !ctl || !ctl->ilc_on) {
        return EHA_ERR_ARG;
    }
    return eha_ilc_update(&ctl->ilc);
}

eha_status_t eha_controller_forget(eha_controller_t *ctl)
{
    if (!ctl || !ctl->valve_on) {
        return EHA_ERR_ARG;
    }
#if EHA_WITH_SCHEDULE
    eha_valve_forget(&ctl->valve);
#endif
    return EHA_OK;
}

eha_status_t eha_controller_valve_state(const eha_controller_t *ctl, double out[4])
{
    if (!ctl || !out || !ctl->valve_on) {
        return EHA_ERR_ARG;
    }
    out[0] = (double)ctl->valve.edge;
    out[1] = (double)ctl->valve.side;
    out[2] = (double)ctl->valve.gain[0];
    out[3] = (double)ctl->valve.gain[1];
    return EHA_OK;
}

size_t eha_sizeof_controller_config(void)
{
    return sizeof(eha_controller_config_t);
}
size_t eha_sizeof_controller(void)
{
    return sizeof(eha_controller_t);
}
