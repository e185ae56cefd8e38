/**
 * @file ilc.h
 * @brief Iterative learning control on the feedforward, for a rig that repeats a trajectory.
 *
 * Over trial j the block adds a learned correction dv_j(k) to the feedforward output v(k)
 * and records the tracking error e_j(k) = r(k) - y(k).  Between trials it learns
 *
 *   dv_{j+1} = Q [ dv_j + gamma L e_j ]
 *
 *   L : the learning filter, an IIR b(z^-1)/a(z^-1) applied with a lead of P samples
 *       (f(k) = [b/a] e(k+P)): the feedforward's own ZPETC of the closed loop T(z), so that
 *       T L has zero phase and a gain in (0, 1] at every frequency, and every frequency
 *       converges for 0 < gamma < 2 on the design model (|1 - gamma T L| < 1);
 *   Q : a zero-phase low-pass, the first-order y(k) = q y(k-1) + (1-q) x(k) run forward and
 *       then backward over the trial (gain (1-q)^2 / |1 - q e^-jw|^2, no phase), which stops
 *       learning where the model is wrong and averages the sensor noise; q = 0: no filter.
 *
 * The trial is non-causal in the update only (the whole record is known between trials); the
 * run-time step is one read and one write.  Storage is the caller's (two arrays of len
 * samples, as CMSIS-DSP's state buffers): no heap.  Samples beyond len get no correction and
 * are not recorded.
 */
#ifndef EHA_CONTROL_ILC_H
#define EHA_CONTROL_ILC_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    double *corr;    /**< dv(k), V, len samples (caller's storage) */
    double *err;     /**< e(k) of the present trial, mm, len samples (caller's storage) */
    size_t len;      /**< samples of a trial */
    size_t k;        /**< next sample of the present trial */
    size_t recorded; /**< samples recorded in the present trial */
    double gain;     /**< gamma, in (0, 2) */
    double q;        /**< pole of the zero-phase low-pass, [0, 1) */
    int nb, na, lead;
    double b[EHA_MAX_FF_COEFS]; /**< learning filter numerator, z^-1 powers */
    double a[EHA_MAX_FF_COEFS]; /**< denominator, a[0] != 0 */
    int trials;                 /**< updates done since the last forget */
} eha_ilc_t;

/**
 * Check and copy; corr and err must not overlap and hold len (>= 1) samples.  Starts with
 * no correction (corr set to zero) and at the first sample of a trial.
 */
eha_status_t eha_ilc_init(eha_ilc_t *ilc, double *corr, double *err, size_t len, double gain,
                          double q, int nb, const double *b, int na, const double *a, int lead);

/** Start a trial at its first sample; what was learned is kept. */
void eha_ilc_start(eha_ilc_t *ilc);

/** Forget what was learned (corr = 0, trials = 0) and start a trial. */
void eha_ilc_forget(eha_ilc_t *ilc);

/** Sample k of the trial: record e(k) (mm), return dv(k) (V); advances k. */
double eha_ilc_step(eha_ilc_t *ilc, double e);

/**
 * Learn from the recorded trial (between trials; O(len)): corr <- Q[corr + gamma L err] over
 * the recorded samples, then start the next trial.  Returns EHA_ERR_UNSTABLE and leaves corr
 * as it was if the result is not finite, EHA_ERR_ARG if nothing was recorded.
 */
eha_status_t eha_ilc_update(eha_ilc_t *ilc);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_ILC_H */
