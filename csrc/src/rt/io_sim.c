/* I/O driver: an in-process sampled plant on the loop's clock. */
#include "eha/rt/io_sim.h"

#include <string.h>

eha_status_t eha_io_sim_init(eha_io_sim_t *d, eha_plant_t plant,
                             void (*reset)(void *self, double y0))
{
    if (!d || !plant.measure || !plant.step || !plant.position) {
        return EHA_ERR_ARG;
    }
    memset(d, 0, sizeof(*d));
    d->plant = plant;
    d->reset = reset;
    return EHA_OK;
}

static int sim_open(void *self, double y0, double *y)
{
    eha_io_sim_t *d = self;
    if (d->reset) {
        d->reset(d->plant.self, y0);
    }
    d->k = 0;
    d->u_held = 0.0;
    /* The true position, not a sensor reading: measure() belongs to sample 0. */
    *y = d->plant.position(d->plant.self);
    return EHA_IO_OK;
}

static int sim_read(void *self, uint64_t k, int64_t deadline_ns, double *y)
{
    eha_io_sim_t *d = self;
    (void)deadline_ns;
    while (d->k < k) { /* samples the loop missed pass with the held command */
        d->plant.step(d->plant.self, d->u_held);
        d->k++;
    }
    *y = d->plant.measure(d->plant.self);
    return EHA_IO_OK;
}

static int sim_write(void *self, uint64_t k, double u)
{
    eha_io_sim_t *d = self;
    if (k != d->k) {
        return EHA_IO_OK; /* a command for a sample that is gone */
    }
    d->u_held = u;
    d->plant.step(d->plant.self, u);
    d->k++;
    return EHA_IO_OK;
}

static int sim_safe(void *self, double u)
{
    eha_io_sim_t *d = self;
    d->u_held = u;
    return EHA_IO_OK;
}

static void sim_close(void *self)
{
    (void)self;
}

static const char *sim_error(void *self)
{
    (void)self;
    return "";
}

size_t eha_sizeof_io_sim(void)
{
    return sizeof(eha_io_sim_t);
}

eha_io_t eha_io_sim_interface(eha_io_sim_t *d)
{
    eha_io_t io = { d,        sim_open,  sim_read,  sim_write,
                    sim_safe, sim_close, sim_error, EHA_IO_CONFIRMS_PLANT,
                    1 };
    return io;
}
