/**
 * @file plant.h
 * @brief Plant interface used by the runner, and the discrete linear plant.
 *
 * A plant is sampled: measure() returns the sensor reading y(k) (mm) of the
 * present sample, step(u) holds the command u(k) (V) over one sample and
 * advances to k+1.  Call measure() exactly once per sample.
 */
#ifndef EHA_PLANT_H
#define EHA_PLANT_H

#include "eha/common.h"
#include "eha/rng.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    void *self;
    double (*measure)(void *self);      /**< sensor reading, mm */
    double (*position)(void *self);     /**< true position, mm */
    void (*step)(void *self, double u); /**< hold u over one sample */
} eha_plant_t;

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
    double y;            /**< Psi x, kept current by reset and step */
    double u_min, u_max, deadband;
    double noise_std, quant;
    uint64_t seed;
    eha_rng_t rng;
} eha_plant_linear_t;

eha_status_t eha_plant_linear_init(eha_plant_linear_t *p, int n,
                                   const double *phi, const double *gamma,
                                   const double *psi, double u_min,
                                   double u_max, double deadband,
                                   double noise_std, double quant,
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

/** Dead zone of half-width db: 0 inside, u - sign(u) db outside. */
double eha_deadzone(double u, double db);
/** Clamp u to [lo, hi]. */
double eha_clamp(double u, double lo, double hi);

#ifdef __cplusplus
}
#endif

#endif /* EHA_PLANT_H */
