/**
 * @file io_sim.h
 * @brief I/O driver: an in-process plant (linear or twin) on the loop's clock.
 *
 * The plant is a sampled eha_plant_t.  read(k) first advances it to sample
 * k with the held command (a sample the loop missed still passes for the
 * plant), then measures; write(k, u) holds u and advances to k + 1.  With
 * every sample on time this is exactly the batch runner's sequence, so a run
 * on sim reproduces eha_run() bit for bit.
 */
#ifndef EHA_RT_IO_SIM_H
#define EHA_RT_IO_SIM_H

#include <stdint.h>

#include "eha/common.h"
#include "eha/plant/plant.h"
#include "eha/rt/io.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    eha_plant_t plant;
    void (*reset)(void *self, double y0); /**< rest at y0 (mm); NULL: the caller resets */
    uint64_t k;                           /**< the plant's present sample */
    double u_held;                        /**< V */
    double y_rest;
} eha_io_sim_t;

eha_status_t eha_io_sim_init(eha_io_sim_t *d, eha_plant_t plant,
                             void (*reset)(void *self, double y0));
eha_io_t eha_io_sim_interface(eha_io_sim_t *d);
size_t eha_sizeof_io_sim(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_IO_SIM_H */
