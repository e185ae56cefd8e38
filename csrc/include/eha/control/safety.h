/**
 * @file safety.h
 * @brief Output limits and stroke guard applied to every command.
 *
 * u is clamped to [u_min, u_max] and its change per sample to du_max
 * (0 disables the rate limit).  If the measured position leaves
 * [y_min, y_max] the block latches a fault and commands u_fault until reset.
 */
#ifndef EHA_CONTROL_SAFETY_H
#define EHA_CONTROL_SAFETY_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    double u_min, u_max; /**< V */
    double du_max;       /**< V per sample, 0 = off */
    double y_min, y_max; /**< mm */
    double u_fault;      /**< V, command while faulted */
    double u_prev;
    int fault; /**< latched: 1 after a stroke violation */
} eha_safety_t;

eha_status_t eha_safety_init(eha_safety_t *sf, double u_min, double u_max, double du_max,
                             double y_min, double y_max, double u_fault);
void eha_safety_reset(eha_safety_t *sf, double u0);
/** Limited command from the raw command and the measured position. */
double eha_safety_step(eha_safety_t *sf, double u_raw, double y);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_SAFETY_H */
