/**
 * @file rng.h
 * @brief Seeded pseudo-random numbers for sensor noise (xoshiro256**).
 *
 * Each plant owns its generator: identical seeds give identical runs.
 */
#ifndef EHA_RNG_H
#define EHA_RNG_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    uint64_t s[4];
    double spare; /**< second normal deviate of the polar method */
    int has_spare;
} eha_rng_t;

void eha_rng_seed(eha_rng_t *rng, uint64_t seed);
/** Uniform on [0, 1). */
double eha_rng_uniform(eha_rng_t *rng);
/** Standard normal. */
double eha_rng_normal(eha_rng_t *rng);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RNG_H */
