#include "eha/control/pid.h"

#include <math.h>
#include <string.h>

#include "common/internal.h"

eha_status_t eha_pid_init(eha_pid_t *pid, double kp, double ki, double kd, double alpha,
                          double u_min, double u_max)
{
    if (!pid) {
        return EHA_ERR_ARG;
    }
    if (!isfinite(kp) || !isfinite(ki) || !isfinite(kd) || !isfinite(alpha) ||
        !(alpha >= 0.0 && alpha < 1.0) || !(u_min < u_max)) {
        return EHA_ERR_VALUE;
    }
    memset(pid, 0, sizeof(*pid));
    pid->kp = kp;
    pid->ki = ki;
    pid->kd = kd;
    pid->alpha = alpha;
    pid->u_min = u_min;
    pid->u_max = u_max;
    return EHA_OK;
}

void eha_pid_reset(eha_pid_t *pid, double integ0, double e0)
{
    pid->integ = integ0;
    pid->e_prev = e0;
    pid->d = 0.0;
}

double eha_pid_step(eha_pid_t *pid, double e)
{
    pid->d = pid->alpha * pid->d + (1.0 - pid->alpha) * (e - pid->e_prev);
    pid->e_prev = e;
    const double u_pd = pid->kp * e + pid->kd * pid->d;
    const double integ_new = pid->integ + e;
    const double u_try = u_pd + pid->ki * integ_new;
    /* Clamping anti-windup: do not integrate further into a saturated side. */
    const int windup =
        (u_try > pid->u_max && pid->ki * e > 0.0) || (u_try < pid->u_min && pid->ki * e < 0.0);
    if (!windup) {
        pid->integ = integ_new;
    }
    return u_pd + pid->ki * pid->integ;
}
