#include "eha/control/safety.h"

#include <math.h>
#include <string.h>

#include "common/internal.h"
#include "control/kernels.h"

eha_status_t eha_safety_init(eha_safety_t *sf, double u_min, double u_max, double du_max,
                             double y_min, double y_max, double u_fault)
{
    if (!sf) {
        return EHA_ERR_ARG;
    }
    if (!isfinite(u_min) || !isfinite(u_max) || !(u_min < u_max) || !(du_max >= 0.0) ||
        isnan(y_min) || isnan(y_max) || !(y_min < y_max) ||
        !(u_fault >= u_min && u_fault <= u_max)) {
        return EHA_ERR_VALUE;
    }
    memset(sf, 0, sizeof(*sf));
    sf->u_min = (eha_real_t)u_min;
    sf->u_max = (eha_real_t)u_max;
    sf->du_max = (eha_real_t)du_max;
    sf->y_min = (eha_real_t)y_min;
    sf->y_max = (eha_real_t)y_max;
    sf->u_fault = (eha_real_t)u_fault;
    /* The limits as eha_real_t keep their order (a float build rounds them). */
    if (!isfinite(sf->u_min) || !isfinite(sf->u_max) || !(sf->u_min < sf->u_max) ||
        !(sf->y_min < sf->y_max)) {
        return EHA_ERR_VALUE;
    }
    return EHA_OK;
}

void eha_safety_reset(eha_safety_t *sf, double u0)
{
    sf->u_prev = (eha_real_t)u0;
    sf->fault = 0;
}

eha_real_t eha_safety_step(eha_safety_t *sf, eha_real_t u_raw, eha_real_t y)
{
    eha_real_t u;
    eha_safety_k(1, &sf->u_min, &sf->u_max, &sf->du_max, &sf->y_min, &sf->y_max, &sf->u_fault,
                 &sf->u_prev, &sf->fault, &u_raw, &y, &u);
    return u;
}

eha_status_t eha_plausibility_init(eha_plausibility_t *pl, double y_lo, double y_hi,
                                   double rate_max, double ts)
{
    if (!pl) {
        return EHA_ERR_ARG;
    }
    if (!isfinite(y_lo) || !isfinite(y_hi) || !(y_lo < y_hi) || !(rate_max > 0.0) ||
        !isfinite(ts) || !(ts > 0.0)) {
        return EHA_ERR_VALUE;
    }
    memset(pl, 0, sizeof(*pl));
    pl->y_lo = y_lo;
    pl->y_hi = y_hi;
    pl->step_max = rate_max * ts;
    pl->y_prev = 0.5 * (y_lo + y_hi);
    pl->gap = 1.0;
    return EHA_OK;
}

void eha_plausibility_reset(eha_plausibility_t *pl, double y0)
{
    pl->y_prev = y0;
    pl->gap = 1.0;
    pl->fault = EHA_PLAUS_OK;
}

int eha_plausibility_step(eha_plausibility_t *pl, double y)
{
    /* Comparisons as 0/1 values: no branch on the measurement.  NaN fails
     * both range comparisons and so counts as out of range. */
    const int in_range = (y >= pl->y_lo) & (y <= pl->y_hi);
    const int in_rate = fabs(y - pl->y_prev) <= pl->step_max * pl->gap;
    const int cause = (!in_range) * EHA_PLAUS_RANGE + (in_range & !in_rate) * EHA_PLAUS_RATE;
    const int ok = (cause == 0) & (pl->fault == 0);
    pl->fault = pl->fault ? pl->fault : cause;
    pl->y_prev = ok ? y : pl->y_prev;
    pl->gap = ok ? 1.0 : pl->gap;
    return pl->fault;
}

void eha_plausibility_skip(eha_plausibility_t *pl)
{
    pl->gap += 1.0;
}

eha_status_t eha_frozen_init(eha_frozen_t *fz, int window, double y_tol, double u_open)
{
    if (!fz) {
        return EHA_ERR_ARG;
    }
    if (window < 0 || !isfinite(y_tol) || !(y_tol >= 0.0) || !isfinite(u_open) || !(u_open > 0.0)) {
        return EHA_ERR_VALUE;
    }
    memset(fz, 0, sizeof(*fz));
    fz->window = window;
    fz->y_tol = y_tol;
    fz->u_open = u_open;
    return EHA_OK;
}

void eha_frozen_reset(eha_frozen_t *fz, double y0)
{
    fz->y_anchor = y0;
    fz->u_sum = 0.0;
    fz->count = 0;
    fz->fault = 0;
}

int eha_frozen_step(eha_frozen_t *fz, double y, double u_prev)
{
    const int moved = fabs(y - fz->y_anchor) > fz->y_tol;
    fz->y_anchor = moved ? y : fz->y_anchor;
    fz->u_sum = moved ? 0.0 : fz->u_sum + u_prev;
    fz->count = moved ? 0 : fz->count + 1;
    const int stuck = (fz->window > 0) & (fz->count >= fz->window) &
                      (fabs(fz->u_sum) > fz->u_open * (double)fz->count);
    fz->fault |= stuck;
    return fz->fault;
}
