/**
 * @file compensation.h
 * @brief Valve overlap (dead band) and Coulomb friction compensation.
 *
 * A command offset added after the feedback law, from noise-free signals only:
 *
 *   c(k) = d_db sat(u_nom(k) / w_db) + f_c sat(dr(k) / w_v)
 *
 *   u_nom(k) : the command the design model asks for without the feedback on the estimation
 *              error: v(k) - K x_d(k) - (disturbance estimate), V.  At rest it is the command
 *              that holds the piston, while moving the feedforward of the motion: its sign is
 *              the side of the valve's overlap the spool must be on.
 *   dr(k)    : r(k+P) - r(k+P-1), the previewed reference step, mm per sample: the direction
 *              of the coming motion, for the friction term.
 *   sat      : the ramp clamp(x, -1, 1); the widths w_db (V) and w_v (mm/sample) keep the
 *              offset continuous, so that noise near zero does not flip it.
 *
 * d_db cancels the overlap dead band of a valve whose opening starts at |u| = d_db (an inverse
 * dead zone driven by u_nom instead of the noisy command), f_c the direction-dependent offset
 * of Coulomb friction.  The design model knows neither nonlinearity: the controller hands the
 * observer the applied command minus c(k), the opening the plant sees past the dead band.
 * Both amplitudes 0 switch the block off.  No libm.
 */
#ifndef EHA_CONTROL_COMPENSATION_H
#define EHA_CONTROL_COMPENSATION_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    eha_real_t d_db;   /**< overlap half-width to bridge, V (>= 0) */
    eha_real_t w_db;   /**< ramp width of u_nom, V (> 0) */
    eha_real_t f_c;    /**< friction offset, V (>= 0) */
    eha_real_t w_v;    /**< ramp width of the reference step, mm per sample (> 0) */
    eha_real_t r_prev; /**< r(k+P-1), mm */
    eha_real_t out;    /**< c(k) of the last step, V */
} eha_comp_t;

/** Check and copy: finite, amplitudes >= 0, each width > 0 where its amplitude is (else >= 0). */
eha_status_t eha_comp_init(eha_comp_t *cp, double d_db, double w_db, double f_c, double w_v);

/** At rest: the previewed reference has been r0 (mm), no offset. */
void eha_comp_reset(eha_comp_t *cp, double r0);

/** Offset c(k), V, from u_nom(k) (V) and r(k+P) (mm), in the chain's arithmetic type. */
eha_real_t eha_comp_step(eha_comp_t *cp, eha_real_t u_nom, eha_real_t r_ahead);

/** True if the block adds anything (an amplitude is > 0). */
int eha_comp_active(const eha_comp_t *cp);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_COMPENSATION_H */
