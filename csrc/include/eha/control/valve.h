/**
 * @file valve.h
 * @brief The valve's inverse, learned on line: overlap (dead band) and flow gain per direction.
 *
 * A proportional valve with overlap passes no flow while |u| < e (the twin: o = sign(x_s)
 * max(0, |x_s| - e)/(1 - e)); its flow per volt also differs between extension and retraction
 * (single-rod cylinder, supply and flow rating of each bench).  The block puts a linear command
 * u_lin = u_ff + fb (V of the design model: schedule.h) through the inverse of that valve:
 *
 *   side(k) = dir(k)            while the previewed reference moves in direction dir (+1/-1)
 *           = s_h               in a hold: the side on which this bench holds (learned; 0 unknown)
 *   c(k)    = c(k-1) + clamp(e_hat side(k) - c(k-1), -2 e_hat/n_r, +2 e_hat/n_r)
 *             (the offset moves to the other edge over n_r samples: the spool, a lightly damped
 *             second-order system, overshoots a step across the dead band and kicks the piston;
 *             a feedforward preview of n_r samples lets the ramp end as the reference starts)
 *   u(k)    = c(k) + (1 + g_dir) u_lin(k)          (g_dir = 0 in a hold)
 *   opening = dz(u_applied, e_hat) / (1 + g_dir)    what the observer is handed: the command
 *             past the learned edge, in model volts (dz: 0 inside +-e_hat, u -+ e_hat beyond).
 *             Inside the dead band the observer sees no input, as the plant does, so the
 *             disturbance estimate does not wind up while the spool crosses.  In a hold whose
 *             side is not yet known the offset heads for 0 and the observer gets u - c, the
 *             law's own command: the loop finds the edge as one without compensation does.
 *
 * Learning, at the end of each phase (a hold, or a move in one direction) that lasted n_t
 * samples or more, from fb: its tail mean fbbar (first-order filter over n_t samples) is what
 * the loop still had to add:
 *   end of a hold:  fbbar_h = fbbar;  s_h = sign(ubar) where |ubar| > e_hat / 2 (ubar: the
 *                   applied command's tail mean: the spool rests at the edge of its side); as
 *                   long as no crossing move has taught the edge, e_hat = |ubar| - margin
 *                   (the edge plus the small opening that holds the load: a first estimate)
 *   end of a move in direction d != s_h, after a hold of the same trial:
 *                   e_hat += rate_e ((fbbar - fbbar_h) / (2 d) - margin),   clamped to [0, e_max]
 *                   (the loop adds +(e - e_hat) on one side and -(e - e_hat) on the other;
 *                   margin biases the estimate low, since an edge set too far out makes the
 *                   hold limit-cycle across the dead band)
 *   end of a move:  (1 + g_d) *= 1 + rate_g beta, beta the least-squares slope of fb on u_ff
 *                   over the move (with an intercept: the constant part is the edge's), g_d
 *                   clamped to [EHA_VALVE_G_MIN, EHA_VALVE_G_MAX].
 * What was learned survives eha_valve_reset (a rig that repeats its task keeps it);
 * eha_valve_forget returns to the initial guess.  No heap, no libm.
 */
#ifndef EHA_CONTROL_VALVE_H
#define EHA_CONTROL_VALVE_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Range of the learned relative gain correction g (the opening is scaled by 1 + g). */
#define EHA_VALVE_G_MIN (-0.5)
#define EHA_VALVE_G_MAX 1.0

typedef struct {
    /* configuration */
    eha_real_t edge0, edge_max; /**< initial guess and largest plausible overlap, V */
    eha_real_t inv_ramp;        /**< 1 / n_r */
    eha_real_t rate_e, rate_g;  /**< learning rates in [0, 1] (0: that part does not learn) */
    eha_real_t margin;          /**< V, >= 0 */
    eha_real_t alpha;           /**< 1 / n_t, tail filter coefficient */
    /* learned (kept across resets) */
    eha_real_t edge;    /**< e_hat, V */
    int side;           /**< s_h: -1, +1, 0 (not yet known) */
    eha_real_t gain[2]; /**< g for moves in + (index 0) and - (index 1) direction */
    int updates;        /**< learning updates since the last forget */
    int crossings;      /**< of those, edge updates from crossing moves */
    /* per trial */
    eha_real_t c;     /**< offset of the last sample, V */
    eha_real_t g_now; /**< gain correction of the last sample */
    int phase;        /**< -1, 0, +1 */
    int len;          /**< samples of the present phase (capped) */
    int tail;         /**< n_t */
    eha_real_t fb_avg, u_avg, fb_hold;
    int have_hold;
    eha_real_t n, su, suu, sf, sfu; /**< sums of the present move */
} eha_valve_t;

/**
 * Check and copy: 0 <= edge0 <= edge_max (finite), ramp >= 1 and tail >= 1 samples, rates in
 * [0, 1], margin >= 0.  Starts with what it was given (forget).
 */
eha_status_t eha_valve_init(eha_valve_t *v, double edge0, double edge_max, int ramp,
                            double rate_edge, double rate_gain, double margin, int tail);

/** Start a trial at rest in a hold; the learned edge, side and gains are kept. */
void eha_valve_reset(eha_valve_t *v);

/** Forget what was learned (back to edge0, side unknown, no gain correction) and reset. */
void eha_valve_forget(eha_valve_t *v);

/**
 * One sample: dir the previewed reference's direction (+1, -1, 0: schedule.h), u_ff and fb
 * the parts of the linear command (V); returns the command u(k), V, before the safety block.
 */
eha_real_t eha_valve_step(eha_valve_t *v, int dir, eha_real_t u_ff, eha_real_t fb);

/** The applied command u (V, after safety) as the design model's input: the opening past the
 *  learned edge, divided by 1 + g. */
eha_real_t eha_valve_opening(eha_valve_t *v, eha_real_t u_applied);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_VALVE_H */
