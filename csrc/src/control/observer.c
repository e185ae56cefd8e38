#include "eha/control/observer.h"

#include <string.h>

#include "common/internal.h"
#include "control/kernels.h"

eha_status_t eha_observer_init(eha_observer_t *obs, int n, const double *phi, const double *gamma,
                               const double *psi, const double *m)
{
    if (!obs || !phi || !gamma || !psi || !m || n < 1 || n > EHA_MAX_ORDER) {
        return EHA_ERR_ARG;
    }
    if (!eha_all_finite(phi, n * n) || !eha_all_finite(gamma, n) || !eha_all_finite(psi, n) ||
        !eha_all_finite(m, n)) {
        return EHA_ERR_VALUE;
    }
    memset(obs, 0, sizeof(*obs));
    obs->n = n;
    if (!eha_to_real(obs->phi, phi, n * n) || !eha_to_real(obs->gamma, gamma, n) ||
        !eha_to_real(obs->psi, psi, n) || !eha_to_real(obs->m, m, n)) {
        return EHA_ERR_VALUE;
    }
    return EHA_OK;
}

void eha_observer_reset(eha_observer_t *obs, const double *x0, double u0)
{
    for (int i = 0; i < obs->n; ++i) {
        obs->xhat[i] = x0 ? (eha_real_t)x0[i] : 0;
    }
    obs->u_prev = (eha_real_t)u0;
    obs->innovation = 0;
}

const eha_real_t *eha_observer_step(eha_observer_t *obs, eha_real_t y)
{
    eha_observer_k(1, obs->n, obs->phi, obs->gamma, obs->psi, obs->m, obs->xhat, &obs->u_prev, &y,
                   &obs->innovation);
    return obs->xhat;
}

void eha_observer_commit(eha_observer_t *obs, eha_real_t u_applied)
{
    obs->u_prev = u_applied;
}

eha_real_t eha_observer_predict(const eha_observer_t *obs)
{
    eha_real_t xbar[EHA_MAX_ORDER] = { 0 };
    eha_matvec_r(obs->n, obs->phi, obs->xhat, xbar);
    for (int i = 0; i < obs->n; ++i) {
        xbar[i] += obs->gamma[i] * obs->u_prev;
    }
    return eha_dot_r(obs->n, obs->psi, xbar);
}
