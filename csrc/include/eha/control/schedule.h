/**
 * @file schedule.h
 * @brief Reference-scheduled state feedback: move gains while the reference moves, hold gains
 *        once it has stood still, from the previewed reference (known in advance).
 *
 * Two designs of the same loop share the model, the feedforward and the desired state: a move
 * design (K_m, M_m: fast, for the model error of a motion) and a hold design (K_h, M_h: heavy
 * averaging of the sensor noise where the plant stands still).  Per sample k:
 *
 *   dr(k)    = r(k+P) - r(k+P-1)            previewed reference step, mm
 *   moving   = |dr(k)| > eps                 (eps > 0, mm per sample)
 *   still(k) = samples since the last moving sample (0 while moving)
 *   sigma(k) = 1                             still <= settle (and while the hold is not allowed)
 *            = 1 - (still - settle) / ramp   then, down to 0: a linear blend over ramp samples
 *   M(k)     = M_h + sigma (M_m - M_h)       the observer's innovation gain (written into it)
 *   K(k)     = K_h + sigma (K_m - K_h)
 *   u_ff(k)  = v(k) - K_m x_d(k)             the open-loop feedforward command, V
 *   fb(k)    = -K(k) (xhat(k) - x_d(k))      feedback on the estimation error, V
 *   u_lin(k) = u_ff(k) + fb(k);   x_d(k+1) = (Phi - Gamma K_m) x_d(k) + Gamma v(k)
 *
 * With sigma = 1 this is the plain law u = v - K_m xhat.  Written in the error form, the
 * feedforward and the desired state are the move design's whatever sigma is, so a change of
 * gains never moves the command of a loop that tracks (xhat = x_d).  A disturbance state of the
 * observer has gain 1 in both K (the law cancels it) and 0 in x_d.  The blend of two stable
 * designs is stable at every frozen sigma for the designs this project makes (checked at design
 * time on a grid of sigma); the ramp keeps the variation slow.  No heap, no libm.
 */
#ifndef EHA_CONTROL_SCHEDULE_H
#define EHA_CONTROL_SCHEDULE_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    int n;
    eha_real_t k_move[EHA_MAX_ORDER], k_hold[EHA_MAX_ORDER];
    eha_real_t m_move[EHA_MAX_ORDER], m_hold[EHA_MAX_ORDER];
    eha_real_t phi_cl[EHA_MAX_ORDER * EHA_MAX_ORDER]; /**< Phi - Gamma K_m, row-major */
    eha_real_t gamma[EHA_MAX_ORDER];
    eha_real_t xd[EHA_MAX_ORDER]; /**< desired state x_d(k) */
    eha_real_t eps;               /**< mm per sample */
    eha_real_t inv_ramp;          /**< 1 / ramp */
    int settle, ramp;             /**< samples */
    int still;                    /**< samples since the previewed reference moved (capped) */
    int dir;                      /**< sign of the last previewed step: +1, -1, 0 (still) */
    eha_real_t r_prev;            /**< r(k+P-1), mm */
    eha_real_t sigma;             /**< 1: move gains ... 0: hold gains */
    eha_real_t u_ff, fb;          /**< parts of the last command, V */
} eha_sched_t;

/**
 * Check and copy both designs: n in 1..EHA_MAX_ORDER, finite numbers, settle >= 0, ramp >= 1,
 * eps > 0 (EHA_ERR_VALUE / EHA_ERR_ARG otherwise).  Starts in the hold.
 */
eha_status_t eha_sched_init(eha_sched_t *s, int n, const double *k_move, const double *k_hold,
                            const double *m_move, const double *m_hold, const double *phi_cl,
                            const double *gamma, int settle, int ramp, double eps);

/** At rest: desired state xd0 (NULL: zero), previewed reference r0 (mm), hold gains. */
void eha_sched_reset(eha_sched_t *s, const double *xd0, double r0);

/**
 * Take r(k+P), mm; set dir and return sigma(k).  hold_ok = 0 keeps the move gains (sigma 1)
 * in a hold: for a caller that does not yet know how to hold (the valve's side, valve.h).
 */
eha_real_t eha_sched_phase(eha_sched_t *s, eha_real_t r_ahead, int hold_ok);

/** The blended innovation gain M(k) into m (n entries): the observer's gain for this sample. */
void eha_sched_gain(const eha_sched_t *s, eha_real_t *m);

/** u_lin(k) = u_ff + fb from xhat(k) and v(k), V; advances x_d.  Sets u_ff and fb. */
eha_real_t eha_sched_law(eha_sched_t *s, const eha_real_t *xhat, eha_real_t v);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_SCHEDULE_H */
