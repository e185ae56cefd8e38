/**
 * @file safety.h
 * @brief Output limits and stroke guard applied to every command.
 *
 * u is clamped to [u_min, u_max] and its change per sample to du_max
 * (0 disables the rate limit).  If the measured position leaves
 * [y_min, y_max] the block latches a fault and commands u_fault until reset.
 *
 * eha_plausibility_t checks a measurement before anything uses it: a reading
 * outside the sensor's plausible range [y_lo, y_hi], or one that implies a
 * speed beyond rate_max (mm/s) since the last accepted reading, is a fault
 * (a glitch is not a position).  Both blocks latch; only reset clears them.
 */
#ifndef EHA_CONTROL_SAFETY_H
#define EHA_CONTROL_SAFETY_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    eha_real_t u_min, u_max; /**< V */
    eha_real_t du_max;       /**< V per sample, 0 = off */
    eha_real_t y_min, y_max; /**< mm */
    eha_real_t u_fault;      /**< V, command while faulted */
    eha_real_t u_prev;
    int fault; /**< latched: 1 after a stroke violation */
} eha_safety_t;

eha_status_t eha_safety_init(eha_safety_t *sf, double u_min, double u_max, double du_max,
                             double y_min, double y_max, double u_fault);
void eha_safety_reset(eha_safety_t *sf, double u0);
/** Limited command from the raw command and the measured position. */
eha_real_t eha_safety_step(eha_safety_t *sf, eha_real_t u_raw, eha_real_t y);

/** Causes a plausibility check reports (0: plausible). */
typedef enum {
    EHA_PLAUS_OK = 0,
    EHA_PLAUS_RANGE = 1, /**< outside [y_lo, y_hi] or not finite */
    EHA_PLAUS_RATE = 2   /**< implies |dy/dt| > rate_max */
} eha_plaus_t;

typedef struct {
    double y_lo, y_hi; /**< plausible sensor range, mm */
    double step_max;   /**< largest change per sample, mm (rate_max Ts) */
    double y_prev;     /**< last accepted reading, mm */
    double gap;        /**< samples since the last accepted reading (>= 1) */
    int fault;         /**< latched eha_plaus_t, 0 while plausible */
} eha_plausibility_t;

/** rate_max in mm/s (> 0; INFINITY disables), ts in s, y_lo < y_hi (mm). */
eha_status_t eha_plausibility_init(eha_plausibility_t *pl, double y_lo, double y_hi,
                                   double rate_max, double ts);
/** Clear the fault; y0 (mm) is the last accepted reading. */
void eha_plausibility_reset(eha_plausibility_t *pl, double y0);
/** Check reading y; returns the latched cause (0 while every reading was plausible). */
int eha_plausibility_step(eha_plausibility_t *pl, double y);
/** A sample without a reading: the allowed change grows by one sample. */
void eha_plausibility_skip(eha_plausibility_t *pl);

/**
 * Frozen-sensor check: the reading stays within y_tol (mm) of where it was
 * for window samples while the mean command over them is beyond u_open (V)
 * from null: the valve is open, so the piston moves, so the sensor is stuck.
 * window 0 disables it.
 */
typedef struct {
    int window;
    double y_tol, u_open;
    double y_anchor, u_sum;
    int count;
    int fault; /**< latched: 1 once the sensor was found frozen */
} eha_frozen_t;

eha_status_t eha_frozen_init(eha_frozen_t *fz, int window, double y_tol, double u_open);
void eha_frozen_reset(eha_frozen_t *fz, double y0);
/** Reading y(k) and the command u(k-1) applied before it; returns the latched fault. */
int eha_frozen_step(eha_frozen_t *fz, double y, double u_prev);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_SAFETY_H */
