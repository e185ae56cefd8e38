#include <math.h>
#include <string.h>

#include "eha/plant/linear.h"
#include "common/internal.h"
#include "plant/kernels.h"

eha_status_t eha_plant_linear_init(eha_plant_linear_t *p, int n, const double *phi,
                                   const double *gamma, const double *psi, double u_min,
                                   double u_max, double deadband, double noise_std, double quant,
                                   uint64_t seed)
{
    if (!p || !phi || !gamma || !psi || n < 1 || n > EHA_MAX_ORDER) {
        return EHA_ERR_ARG;
    }
    if (!eha_all_finite(phi, n * n) || !eha_all_finite(gamma, n) || !eha_all_finite(psi, n) ||
        !(u_min < u_max) || !isfinite(u_min) || !isfinite(u_max) || !(deadband >= 0.0) ||
        !(noise_std >= 0.0) || !(quant >= 0.0) || !isfinite(deadband) || !isfinite(noise_std) ||
        !isfinite(quant)) {
        return EHA_ERR_VALUE;
    }
    memset(p, 0, sizeof(*p));
    p->n = n;
    memcpy(p->phi, phi, sizeof(double) * (size_t)(n * n));
    memcpy(p->gamma, gamma, sizeof(double) * (size_t)n);
    memcpy(p->psi, psi, sizeof(double) * (size_t)n);
    p->u_min = u_min;
    p->u_max = u_max;
    p->deadband = deadband;
    p->noise_std = noise_std;
    p->quant = quant;
    p->seed = seed;
    eha_rng_seed(&p->rng, seed);
    return EHA_OK;
}

void eha_plant_linear_reset(eha_plant_linear_t *p, const double *x0)
{
    for (int i = 0; i < p->n; ++i) {
        p->x[i] = x0 ? x0[i] : 0.0;
    }
    p->y = eha_dot(p->n, p->psi, p->x);
    eha_rng_seed(&p->rng, p->seed);
}

double eha_plant_linear_position(const eha_plant_linear_t *p)
{
    return p->y;
}

double eha_plant_linear_measure(eha_plant_linear_t *p)
{
    const double z = p->noise_std > 0.0 ? eha_rng_normal(&p->rng) : 0.0;
    double y;
    eha_sensor_k(1, p->noise_std > 0.0, p->quant > 0.0, &p->noise_std, &p->quant, &p->y, &z, &y);
    return y;
}

void eha_plant_linear_step(eha_plant_linear_t *p, double u)
{
    eha_linear_k(1, p->n, p->phi, p->gamma, p->psi, &p->u_min, &p->u_max, &p->deadband, p->x, &p->y,
                 &u);
}

static double measure_cb(void *self)
{
    return eha_plant_linear_measure(self);
}
static double position_cb(void *self)
{
    return eha_plant_linear_position(self);
}
static void step_cb(void *self, double u)
{
    eha_plant_linear_step(self, u);
}

eha_plant_t eha_plant_linear_interface(eha_plant_linear_t *p)
{
    eha_plant_t plant = { p, measure_cb, position_cb, step_cb };
    return plant;
}

size_t eha_sizeof_plant_linear(void)
{
    return sizeof(eha_plant_linear_t);
}
