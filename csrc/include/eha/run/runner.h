/**
 * @file runner.h
 * @brief Closed-loop runner: N samples of controller and plant in one call.
 *
 * At each sample k:  y = measure();  u = controller(y, ref[min(k+P, N-1)]);
 * step(u).  The reference beyond the end is held at its last value.
 * Controller and plant are used as they are (reset them first).
 *
 * eha_run drives any plant through its eha_plant_t callbacks.  eha_run_linear and eha_run_twin
 * are the same loop with the plant's step inlined and the controller's shape (kind, order,
 * switching) and the sensor's (noise, quantisation) fixed before the loop, so that no branch
 * a configuration decides is taken per sample: the same arithmetic, bit for bit, in fewer
 * instructions (benchmarks/callgrind_loop.py).  The batched runner, N runs in lock-step, is
 * eha/run/batch.h.
 */
#ifndef EHA_RUN_RUNNER_H
#define EHA_RUN_RUNNER_H

#include "eha/control/controller.h"
#include "eha/plant/plant.h"
#include "eha/plant/linear.h"
#include "eha/plant/twin.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Per-sample logs, each of length n; any pointer may be NULL. */
typedef struct {
    double *y_meas; /**< sensor reading, mm */
    double *y_true; /**< true position, mm */
    double *u;      /**< applied command, V */
    double *u_raw;  /**< command before the safety block, V */
    double *v;      /**< feedforward output, V */
    double *r;      /**< reference r(k), mm */
    double *s;      /**< sliding variable */
} eha_log_t;

/** n samples; EHA_ERR_UNSTABLE at the first non-finite measurement (the logs hold the samples
 *  before it). */
eha_status_t eha_run(eha_controller_t *ctl, const eha_plant_t *plant, const double *ref, size_t n,
                     eha_log_t *log);
/** eha_run on a linear plant, its step inlined. */
eha_status_t eha_run_linear(eha_controller_t *ctl, eha_plant_linear_t *plant, const double *ref,
                            size_t n, eha_log_t *log);
/** eha_run on the twin, without the callbacks. */
eha_status_t eha_run_twin(eha_controller_t *ctl, eha_twin_t *plant, const double *ref, size_t n,
                          eha_log_t *log);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RUN_RUNNER_H */
