/**
 * @file pid.h
 * @brief PID law on the tracking error.
 *
 * PID, positional form with a filtered derivative and clamping anti-windup:
 *   d(k) = alpha d(k-1) + (1 - alpha) (e(k) - e(k-1))
 *   u(k) = Kp e(k) + Ki sum_{j<=k} e(j) + Kd d(k)
 * Ki and Kd are per-sample gains (Ki = Kp Ts / Ti, Kd = Kp Td / Ts).
 * The integral is frozen while the output is saturated in the direction
 * the error pushes it.
 */
#ifndef EHA_CONTROL_PID_H
#define EHA_CONTROL_PID_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    eha_real_t kp, ki, kd;   /**< gains, V/mm, V/(mm sample), V sample/mm */
    eha_real_t alpha;        /**< derivative filter pole in [0, 1) */
    eha_real_t u_min, u_max; /**< limits used by the anti-windup, V */
    eha_real_t integ;        /**< sum of e, mm sample */
    eha_real_t e_prev, d;    /**< previous error, filtered difference */
} eha_pid_t;

eha_status_t eha_pid_init(eha_pid_t *pid, double kp, double ki, double kd, double alpha,
                          double u_min, double u_max);

/** Integral to integ0 and previous error to e0. */
void eha_pid_reset(eha_pid_t *pid, double integ0, double e0);

/** u(k) from e(k) = r(k) - y(k). */
eha_real_t eha_pid_step(eha_pid_t *pid, eha_real_t e);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_PID_H */
