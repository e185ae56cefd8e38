/**
 * @file controller.h
 * @brief One complete controller: observer -> feedforward -> law -> safety.
 *
 * The configuration is plain numbers (a ControllerSpec turned into C).  The
 * same struct serves simulation, batch runs and real time:
 *
 *     eha_controller_t ctl;
 *     eha_controller_init(&ctl, &config);
 *     eha_controller_reset(&ctl, y0, r0);
 *     every Ts:  u = eha_controller_step(&ctl, y_measured, r_preview);
 *
 * r_preview is r(k + P): the reference P samples ahead (P = ff_preview).
 *
 * The state chain, at sample k (blocks in their headers):
 *   v     = feedforward(r(k+P))  [+ dv(k) learned by the ILC, if one is attached]
 *   xhat  = observer(y(k))
 *   u_raw = law(xhat, v)  [+ c(k), the overlap and friction compensation, if configured]
 *   u     = safety(u_raw, y);  the observer is handed u - c(k)
 * With a schedule or a valve inverse configured (sched_on, valve_on) the law is the scheduled
 * one of schedule.h and the command goes through the valve's inverse of valve.h:
 *   u_lin = u_ff + fb (gains blended by the reference schedule),  u_raw = valve(u_lin),
 *   u = safety(u_raw, y);  the observer is handed the opening past the learned edge.
 * What the valve learns is kept across resets (eha_controller_forget clears it).
 * A rig that repeats a trajectory attaches the ILC's storage once
 * (eha_controller_attach_ilc), runs a trial from each reset and calls
 * eha_controller_learn between trials.
 */
#ifndef EHA_CONTROL_CONTROLLER_H
#define EHA_CONTROL_CONTROLLER_H

#include "eha/common.h"
#include "eha/control/compensation.h"
#include "eha/control/feedforward.h"
#include "eha/control/ilc.h"
#include "eha/control/sfb.h"
#include "eha/control/pid.h"
#include "eha/control/observer.h"
#include "eha/control/safety.h"
#include "eha/control/schedule.h"
#include "eha/control/valve.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    EHA_CTRL_STATE = 0, /**< observer + feedforward + state feedback (+ switching) */
    EHA_CTRL_PID = 1    /**< PID on r(k) - y(k), reference through the preview buffer */
} eha_ctrl_kind_t;

/** Every number a controller needs.  Arrays beyond n (or nb/na) are ignored. */
typedef struct {
    int kind;                                  /**< eha_ctrl_kind_t */
    int n;                                     /**< model order (state kind) */
    double phi[EHA_MAX_ORDER * EHA_MAX_ORDER]; /**< design model, row-major */
    double gamma[EHA_MAX_ORDER];
    double psi[EHA_MAX_ORDER];
    double obs_gain[EHA_MAX_ORDER]; /**< observer innovation gain M */
    double x_eq[EHA_MAX_ORDER];     /**< rest state per mm of output */
    double u_eq;                    /**< rest command per mm, V/mm (finite) */
    double k[EHA_MAX_ORDER];        /**< state gain */
    double c[EHA_MAX_ORDER];        /**< sliding surface */
    double phi_cl[EHA_MAX_ORDER * EHA_MAX_ORDER];
    double k_sw;     /**< switching gain, V */
    int switch_mode; /**< eha_switch_t */
    double phi_bl;   /**< boundary width, or power-law exponent */
    int ff_nb, ff_na, ff_preview;
    double ff_b[EHA_MAX_FF_COEFS];
    double ff_a[EHA_MAX_FF_COEFS];
    int obs_dist; /**< 1: the observer's last state is an input disturbance (V) the law cancels */
    double comp_db, comp_db_width; /**< overlap compensation amplitude and ramp width, V (0: off) */
    double comp_fc, comp_v_width;  /**< friction offset V, ramp width mm/sample (0: off) */
    double ilc_gain, ilc_q;       /**< learning gain in (0, 2) and low-pass pole (0 gain: no ILC) */
    double kp, ki, kd, alpha;     /**< PID kind */
    double u_min, u_max, du_max;  /**< V, V per sample */
    double y_min, y_max, u_fault; /**< stroke guard, mm; V */
    /* the scheduled chain (schedule.h, valve.h): state kind without switching only */
    int sched_on;                      /**< 1: hold gains below once the reference stands still */
    double k_hold[EHA_MAX_ORDER];      /**< hold design's state gain (a disturbance entry: 1) */
    double m_hold[EHA_MAX_ORDER];      /**< hold design's innovation gain */
    int sched_settle, sched_ramp;      /**< samples of move gains after a move, of the blend */
    double sched_eps;                  /**< previewed step that counts as motion, mm per sample */
    int valve_on;                      /**< 1: the valve's inverse, learned on line */
    double valve_edge, valve_edge_max; /**< initial and largest overlap half-width, V */
    int valve_ramp, valve_tail;        /**< samples: crossing ramp, tail mean of the learning */
    double valve_rate_edge, valve_rate_gain, valve_margin; /**< rates in [0, 1]; V */
} eha_controller_config_t;

typedef struct {
    int kind;
    double x_eq[EHA_MAX_ORDER];
    double u_eq;
    eha_observer_t obs;
    eha_ff_t ff;
    eha_sfb_t sfb;
    eha_pid_t pid;
    eha_safety_t safety;
    eha_comp_t comp;
    eha_ilc_t ilc;
    int obs_dist, comp_on, ilc_on;
    double ilc_gain, ilc_q;
    /* signals of the last step, for logging */
    eha_real_t r, v, s, u_raw, u, c;
    eha_sched_t sched;
    eha_valve_t valve;
    int ext_on, valve_on; /**< the scheduled chain runs (a schedule, a valve inverse or both) */
} eha_controller_t;

eha_status_t eha_controller_init(eha_controller_t *ctl, const eha_controller_config_t *cfg);

/** Start at rest: measured position y0 (mm), reference history r0 (mm). */
void eha_controller_reset(eha_controller_t *ctl, double y0, double r0);

/** One sample: measured y(k), reference r(k+P); returns the applied u(k), V. */
eha_real_t eha_controller_step(eha_controller_t *ctl, eha_real_t y, eha_real_t r_preview);

/**
 * Give a controller configured with ilc_gain > 0 the storage of its learning (two arrays of
 * len samples, the caller's, kept across resets); the learning filter is the controller's
 * feedforward.  EHA_ERR_ARG for a controller without ILC or bad storage.
 */
eha_status_t eha_controller_attach_ilc(eha_controller_t *ctl, double *corr, double *err,
                                       size_t len);

/** Between trials: learn from the trial since the last reset (eha_ilc_update). */
eha_status_t eha_controller_learn(eha_controller_t *ctl);

/** Forget what the valve's inverse learned (valve.h); EHA_ERR_ARG without one. */
eha_status_t eha_controller_forget(eha_controller_t *ctl);

/** What the valve's inverse learned: out = {edge V, side, gain up, gain down}; EHA_ERR_ARG without one. */
eha_status_t eha_controller_valve_state(const eha_controller_t *ctl, double out[4]);

/** Size of the structs, so that bindings can check their layout. */
size_t eha_sizeof_controller_config(void);
size_t eha_sizeof_controller(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_CONTROLLER_H */
