/* I/O driver: a DAQ card through comedilib (built when EHA_HAVE_COMEDI). */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/io_comedi.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "eha/rt/clock.h"

#ifdef EHA_HAVE_COMEDI
#include <comedilib.h>
#endif

#define EHA_COMEDI_DESC(...) EHA_FIELD_DESC(eha_comedi_config_t, __VA_ARGS__)
static const eha_field_t FIELDS[] = { EHA_COMEDI_CONFIG_FIELDS(EHA_COMEDI_DESC) };

const eha_field_t *eha_comedi_config_fields(size_t *n)
{
    if (n) {
        *n = sizeof(FIELDS) / sizeof(FIELDS[0]);
    }
    return FIELDS;
}

void eha_comedi_config_default(eha_comedi_config_t *cfg, const char *device)
{
    memset(cfg, 0, sizeof(*cfg));
    eha_fields_default(FIELDS, sizeof(FIELDS) / sizeof(FIELDS[0]), cfg);
    snprintf(cfg->device, sizeof(cfg->device), "%s", device ? device : "/dev/comedi0");
}

int eha_io_comedi_available(void)
{
#ifdef EHA_HAVE_COMEDI
    return 1;
#else
    return 0;
#endif
}

static const char *cm_error(void *self)
{
    const eha_io_comedi_t *d = self;
    return d->err;
}

eha_status_t eha_io_comedi_init(eha_io_comedi_t *d, const eha_comedi_config_t *cfg)
{
    if (!d || !cfg) {
        return EHA_ERR_ARG;
    }
    memset(d, 0, sizeof(*d));
    d->cfg = *cfg;
    if (!eha_io_comedi_available()) {
        snprintf(d->err, sizeof(d->err),
                 "this runtime was built without comedilib (install libcomedi-dev and rebuild)");
        return EHA_ERR_ARG;
    }
    if (cfg->device[0] == '\0' || !isfinite(cfg->mm_per_volt) || cfg->mm_per_volt == 0.0 ||
        !isfinite(cfg->mm_offset) || cfg->ai_subdevice < 0 || cfg->ao_subdevice < 0 ||
        cfg->ai_channel < 0 || cfg->ao_channel < 0 || cfg->ai_range < 0 || cfg->ao_range < 0) {
        snprintf(d->err, sizeof(d->err), "invalid comedi configuration");
        return EHA_ERR_VALUE;
    }
    return EHA_OK;
}

#ifdef EHA_HAVE_COMEDI

static void cm_fail(eha_io_comedi_t *d, const char *what)
{
    snprintf(d->err, sizeof(d->err), "%s: %s: %s", d->cfg.device, what,
             comedi_strerror(comedi_errno()));
}

static int cm_read_volts(eha_io_comedi_t *d, double *v)
{
    const eha_comedi_config_t *c = &d->cfg;
    lsampl_t raw = 0;
    if (comedi_data_read((comedi_t *)d->dev, (unsigned)c->ai_subdevice, (unsigned)c->ai_channel,
                         (unsigned)c->ai_range, (unsigned)c->ai_aref, &raw) < 0) {
        cm_fail(d, "analog input");
        return -1;
    }
    *v = comedi_to_phys(raw, (comedi_range *)d->ai_rng, d->ai_max);
    return 0;
}

static int cm_open(void *self, double y0, double *y)
{
    eha_io_comedi_t *d = self;
    (void)y0; /* a real plant is where it is: the loop compares it with y0 */
    comedi_t *dev = comedi_open(d->cfg.device);
    if (!dev) {
        cm_fail(d, "cannot open");
        return EHA_IO_ERROR;
    }
    d->dev = dev;
    const eha_comedi_config_t *c = &d->cfg;
    comedi_range *ai = comedi_get_range(dev, (unsigned)c->ai_subdevice, (unsigned)c->ai_channel,
                                        (unsigned)c->ai_range);
    comedi_range *ao = comedi_get_range(dev, (unsigned)c->ao_subdevice, (unsigned)c->ao_channel,
                                        (unsigned)c->ao_range);
    if (!ai || !ao) {
        cm_fail(d, "analog input/output range");
        return EHA_IO_ERROR;
    }
    d->ai_rng = ai;
    d->ao_rng = ao;
    d->ai_max = comedi_get_maxdata(dev, (unsigned)c->ai_subdevice, (unsigned)c->ai_channel);
    d->ao_max = comedi_get_maxdata(dev, (unsigned)c->ao_subdevice, (unsigned)c->ao_channel);
    double v = 0.0;
    if (cm_read_volts(d, &v) != 0) {
        return EHA_IO_ERROR;
    }
    *y = c->mm_offset + c->mm_per_volt * v;
    return EHA_IO_OK;
}

static int cm_read(void *self, uint64_t k, int64_t deadline_ns, double *y)
{
    eha_io_comedi_t *d = self;
    const eha_comedi_config_t *c = &d->cfg;
    (void)k;
    if (c->estop_subdevice >= 0) {
        unsigned int bit = 0;
        if (comedi_dio_read((comedi_t *)d->dev, (unsigned)c->estop_subdevice,
                            (unsigned)c->estop_channel, &bit) < 0) {
            cm_fail(d, "e-stop input");
            return EHA_IO_ERROR;
        }
        if ((int)bit == c->estop_active) {
            return EHA_IO_ESTOP;
        }
    }
    double v = 0.0;
    if (cm_read_volts(d, &v) != 0) {
        return EHA_IO_ERROR;
    }
    if (eha_rt_now_ns() > deadline_ns) {
        return EHA_IO_TIMEOUT; /* the instruction itself overran the sample's I/O budget */
    }
    *y = c->mm_offset + c->mm_per_volt * v;
    return EHA_IO_OK;
}

static int cm_write_volts(eha_io_comedi_t *d, double u)
{
    const eha_comedi_config_t *c = &d->cfg;
    const comedi_range *r = d->ao_rng;
    const double v = u < r->min ? r->min : u > r->max ? r->max : u;
    const lsampl_t raw = comedi_from_phys(v, (comedi_range *)d->ao_rng, d->ao_max);
    if (comedi_data_write((comedi_t *)d->dev, (unsigned)c->ao_subdevice, (unsigned)c->ao_channel,
                          (unsigned)c->ao_range, (unsigned)c->ao_aref, raw) < 0) {
        cm_fail(d, "analog output");
        return EHA_IO_ERROR;
    }
    return EHA_IO_OK;
}

static int cm_write(void *self, uint64_t k, double u)
{
    (void)k;
    return cm_write_volts(self, u);
}

static int cm_safe(void *self, double u)
{
    eha_io_comedi_t *d = self;
    return d->dev ? cm_write_volts(d, u) : EHA_IO_ERROR;
}

static void cm_close(void *self)
{
    eha_io_comedi_t *d = self;
    if (d->dev) {
        comedi_close((comedi_t *)d->dev);
        d->dev = NULL;
    }
}

#else /* !EHA_HAVE_COMEDI: every operation reports the missing library */

static int cm_open(void *self, double y0, double *y)
{
    (void)self;
    (void)y0;
    (void)y;
    return EHA_IO_ERROR;
}

static int cm_read(void *self, uint64_t k, int64_t deadline_ns, double *y)
{
    (void)self;
    (void)k;
    (void)deadline_ns;
    (void)y;
    return EHA_IO_ERROR;
}

static int cm_write(void *self, uint64_t k, double u)
{
    (void)self;
    (void)k;
    (void)u;
    return EHA_IO_ERROR;
}

static int cm_safe(void *self, double u)
{
    (void)self;
    (void)u;
    return EHA_IO_ERROR;
}

static void cm_close(void *self)
{
    (void)self;
}

#endif

size_t eha_sizeof_io_comedi(void)
{
    return sizeof(eha_io_comedi_t);
}

size_t eha_sizeof_comedi_config(void)
{
    return sizeof(eha_comedi_config_t);
}

eha_io_t eha_io_comedi_interface(eha_io_comedi_t *d)
{
    eha_io_t io = { d,       cm_open,  cm_read,  cm_write,
                    cm_safe, cm_close, cm_error, EHA_IO_CONFIRMS_WRITE,
                    0 };
    return io;
}
