/**
 * @file linear.h
 * @brief The discrete linear plant (eq. 10 or any model) with dead band,
 *        saturation and a noisy, quantised sensor.
 */
#ifndef EHA_PLANT_LINEAR_H
#define EHA_PLANT_LINEAR_H

#include "eha/common.h"
#include "eha/plant/plant.h"
#include "eha/rng.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * Discrete linear plant x(k+1) = Phi x + Gamma u_eff, y = Psi x, with
 * u_eff = deadzone(sat(u)) (dead band half-width db, V) and a sensor that
 * adds Gaussian noise (std, mm) then quantises (step q, mm; 0 = none).
 */
typedef struct {
    int n;
    double phi[EHA_MAX_ORDER * EHA_MAX_ORDER];
    double gamma[EHA_MAX_ORDER];
    double psi[EHA_MAX_ORDER];
    double x[EHA_MAX_ORDER];
    double y; /**< Psi x, kept current by reset and step */
    double u_min, u_max, deadband;
    double noise_std, quant;
    uint64_t seed;
    eha_rng_t rng;
} eha_plant_linear_t;

eha_status_t eha_plant_linear_init(eha_plant_linear_t *p, int n, const double *phi,
                                   const double *gamma, const double *psi, double u_min,
                                   double u_max, double deadband, double noise_std, double quant,
                                   uint64_t seed);
/** State to x0 (NULL: zero); reseeds the sensor noise. */
void eha_plant_linear_reset(eha_plant_linear_t *p, const double *x0);
double eha_plant_linear_measure(eha_plant_linear_t *p);
double eha_plant_linear_position(const eha_plant_linear_t *p);
void eha_plant_linear_step(eha_plant_linear_t *p, double u);
/** The interface view of a linear plant. */
eha_plant_t eha_plant_linear_interface(eha_plant_linear_t *p);

/** sizeof(eha_plant_linear_t), for bindings that allocate instances. */
size_t eha_sizeof_plant_linear(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_PLANT_LINEAR_H */
