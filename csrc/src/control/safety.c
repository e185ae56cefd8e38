#include "eha/control/safety.h"

#include <math.h>
#include <string.h>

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
    sf->u_min = u_min;
    sf->u_max = u_max;
    sf->du_max = du_max;
    sf->y_min = y_min;
    sf->y_max = y_max;
    sf->u_fault = u_fault;
    return EHA_OK;
}

void eha_safety_reset(eha_safety_t *sf, double u0)
{
    sf->u_prev = u0;
    sf->fault = 0;
}

double eha_safety_step(eha_safety_t *sf, double u_raw, double y)
{
    if (!(y >= sf->y_min && y <= sf->y_max) || !isfinite(u_raw)) {
        sf->fault = 1;
    }
    double u = sf->fault ? sf->u_fault : u_raw;
    if (sf->du_max > 0.0) {
        u = eha_clamp(u, sf->u_prev - sf->du_max, sf->u_prev + sf->du_max);
    }
    u = eha_clamp(u, sf->u_min, sf->u_max);
    sf->u_prev = u;
    return u;
}
