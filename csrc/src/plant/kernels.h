/* Step kernels of the plants; not public API.  Same lane convention as control/kernels.h:
 * L runs side by side, element i of lane l at p[i * L + l]; the serial plants call them with
 * L = 1, the batched runner with its block of lanes. */
#ifndef EHA_PLANT_KERNELS_H
#define EHA_PLANT_KERNELS_H

#include <math.h>

#include "common/internal.h"

/* The sensor: y = y_true + std z (z a standard normal deviate, drawn by the caller only where
 * std > 0), then quantised to q (q > 0).  has_noise / has_quant say whether any lane has noise
 * or quantisation: a caller that knows passes a constant, and the work drops out. */
EHA_INLINE void eha_sensor_k(int L, int has_noise, int has_quant, const double *noise_std,
                             const double *quant, const double *y_true, const double *z,
                             double *y_meas)
{
    EHA_LANES(l, L)
    {
        double y = y_true[l];
        if (has_noise) {
            const double sd = noise_std[l];
            const double yn = y + sd * z[l];
            y = sd > 0.0 ? yn : y;
        }
        if (has_quant) {
            const double q = quant[l];
            const double yq = q * floor(y / q + 0.5);
            y = q > 0.0 ? yq : y;
        }
        y_meas[l] = y;
    }
}

/* The linear plant: u_eff = deadzone(sat(u)); x <- Phi x + Gamma u_eff; y = Psi x. */
EHA_INLINE void eha_linear_k(int L, int n, const double *phi, const double *gamma,
                             const double *psi, const double *u_min, const double *u_max,
                             const double *deadband, double *x, double *y, const double *u)
{
    EHA_LANES(l, L)
    {
        const double ue = eha_deadzone_k(eha_clamp_k(u[l], u_min[l], u_max[l]), deadband[l]);
        double xn[EHA_MAX_ORDER] = { 0.0 };
        EHA_UNROLL
        for (int i = 0; i < n; ++i) {
            double acc = 0.0;
            EHA_UNROLL
            for (int j = 0; j < n; ++j) {
                acc += phi[(i * n + j) * L + l] * x[j * L + l];
            }
            xn[i] = acc + gamma[i * L + l] * ue;
        }
        double py = 0.0;
        EHA_UNROLL
        for (int i = 0; i < n; ++i) {
            x[i * L + l] = xn[i];
            py += psi[i * L + l] * xn[i];
        }
        y[l] = py;
    }
}

#endif
