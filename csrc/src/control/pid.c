#include "eha/control/pid.h"

#include <math.h>
#include <string.h>

#include "common/internal.h"
#include "control/kernels.h"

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
    const double gains[4] = { kp, ki, kd, alpha };
    eha_real_t g[4];
    if (!eha_to_real(g, gains, 4)) {
        return EHA_ERR_VALUE;
    }
    pid->kp = g[0];
    pid->ki = g[1];
    pid->kd = g[2];
    pid->alpha = g[3];
    pid->u_min = (eha_real_t)u_min;
    pid->u_max = (eha_real_t)u_max;
    return EHA_OK;
}

void eha_pid_reset(eha_pid_t *pid, double integ0, double e0)
{
    pid->integ = (eha_real_t)integ0;
    pid->e_prev = (eha_real_t)e0;
    pid->d = 0;
}

eha_real_t eha_pid_step(eha_pid_t *pid, eha_real_t e)
{
    eha_real_t u;
    eha_pid_k(1, &pid->kp, &pid->ki, &pid->kd, &pid->alpha, &pid->u_min, &pid->u_max, &pid->integ,
              &pid->e_prev, &pid->d, &e, &u);
    return u;
}
