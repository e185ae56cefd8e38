/**
 * @file runner.h
 * @brief Closed-loop runner: N samples of controller and plant in one call.
 *
 * At each sample k:  y = measure();  u = controller(y, ref[min(k+P, N-1)]);
 * step(u).  The reference beyond the end is held at its last value.
 * Controller and plant are used as they are (reset them first).
 */
#ifndef EHA_RUN_RUNNER_H
#define EHA_RUN_RUNNER_H

#include "eha/control/controller.h"
#include "eha/plant/plant.h"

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

eha_status_t eha_run(eha_controller_t *ctl, const eha_plant_t *plant, const double *ref, size_t n,
                     eha_log_t *log);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RUN_RUNNER_H */
