/**
 * @file observer.h
 * @brief Current state estimator for the canonical discrete model.
 *
 * Model:  x(k+1) = Phi x(k) + Gamma u(k),  y(k) = Psi x(k).
 * Step at sample k, measured y(k), previous applied command u(k-1):
 *   prediction   xbar = Phi xhat(k-1) + Gamma u(k-1)
 *   correction   xhat(k) = xbar + M (y(k) - Psi xbar)
 * M is the innovation gain of a steady-state Kalman current estimator or of
 * a deadbeat one; both are designed off line.  The applied (saturated)
 * command is handed back with eha_observer_commit().
 */
#ifndef EHA_CONTROL_OBSERVER_H
#define EHA_CONTROL_OBSERVER_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    int n;                                         /**< state order */
    eha_real_t phi[EHA_MAX_ORDER * EHA_MAX_ORDER]; /**< row-major n x n */
    eha_real_t gamma[EHA_MAX_ORDER];
    eha_real_t psi[EHA_MAX_ORDER];
    eha_real_t m[EHA_MAX_ORDER];    /**< innovation gain */
    eha_real_t xhat[EHA_MAX_ORDER]; /**< estimate x(k|k) */
    eha_real_t u_prev;              /**< applied u(k-1), V */
    eha_real_t innovation;          /**< y(k) - Psi xbar, mm */
} eha_observer_t;

/** Copy and check the model and gain.  Leaves the estimate at zero. */
eha_status_t eha_observer_init(eha_observer_t *obs, int n, const double *phi, const double *gamma,
                               const double *psi, const double *m);

/** Set the estimate to x0 (NULL: zero) and the previous command to u0. */
void eha_observer_reset(eha_observer_t *obs, const double *x0, double u0);

/** Take y(k), return a pointer to xhat(k|k) (valid until the next call). */
const eha_real_t *eha_observer_step(eha_observer_t *obs, eha_real_t y);

/** Record the command actually applied at this sample. */
void eha_observer_commit(eha_observer_t *obs, eha_real_t u_applied);

/**
 * One-step output prediction y(k|k-1) = Psi (Phi xhat(k-1) + Gamma u(k-1)), mm.
 *
 * The output the model expects at the coming sample from the current estimate
 * and the last applied command, i.e. the measurement that would give a zero
 * innovation.  A real-time loop feeds it to the controller in place of a lost
 * or late sample.  Reads the observer only; no side effect.
 */
eha_real_t eha_observer_predict(const eha_observer_t *obs);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_OBSERVER_H */
