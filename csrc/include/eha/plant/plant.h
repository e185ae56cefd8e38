/**
 * @file plant.h
 * @brief The sampled plant interface the runner and the real-time loop drive.
 *
 * A plant is sampled: measure() returns the sensor reading y(k) (mm) of the
 * present sample, step(u) holds the command u(k) (V) over one sample and
 * advances to k+1.  Call measure() exactly once per sample.
 */
#ifndef EHA_PLANT_PLANT_H
#define EHA_PLANT_PLANT_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    void *self;
    double (*measure)(void *self);      /**< sensor reading, mm */
    double (*position)(void *self);     /**< true position, mm */
    void (*step)(void *self, double u); /**< hold u over one sample */
} eha_plant_t;

#ifdef __cplusplus
}
#endif

#endif /* EHA_PLANT_PLANT_H */
