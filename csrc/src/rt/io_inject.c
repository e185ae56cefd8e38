/* Fault injection around a driver: a frozen or glitching sensor. */
#include "eha/rt/io.h"

#include <string.h>

void eha_io_inject_init(eha_io_inject_t *inj, eha_io_t inner, int64_t freeze_at, int64_t glitch_at,
                        double glitch_mm)
{
    memset(inj, 0, sizeof(*inj));
    inj->inner = inner;
    inj->freeze_at = freeze_at;
    inj->glitch_at = glitch_at;
    inj->glitch_mm = glitch_mm;
}

static int inj_open(void *self, double y0, double *y)
{
    eha_io_inject_t *inj = self;
    return inj->inner.open(inj->inner.self, y0, y);
}

static int inj_read(void *self, uint64_t k, int64_t deadline_ns, double *y)
{
    eha_io_inject_t *inj = self;
    const int st = inj->inner.read(inj->inner.self, k, deadline_ns, y);
    if (st != EHA_IO_OK) {
        return st;
    }
    if (inj->freeze_at >= 0 && (int64_t)k >= inj->freeze_at) {
        if ((int64_t)k == inj->freeze_at) {
            inj->y_frozen = *y;
        }
        *y = inj->y_frozen;
    }
    if (inj->glitch_at >= 0 && (int64_t)k == inj->glitch_at) {
        *y += inj->glitch_mm;
    }
    return st;
}

static int inj_write(void *self, uint64_t k, double u)
{
    eha_io_inject_t *inj = self;
    return inj->inner.write(inj->inner.self, k, u);
}

static int inj_safe(void *self, double u)
{
    eha_io_inject_t *inj = self;
    return inj->inner.safe(inj->inner.self, u);
}

static void inj_close(void *self)
{
    eha_io_inject_t *inj = self;
    inj->inner.close(inj->inner.self);
}

static const char *inj_error(void *self)
{
    eha_io_inject_t *inj = self;
    return inj->inner.error(inj->inner.self);
}

size_t eha_sizeof_io_inject(void)
{
    return sizeof(eha_io_inject_t);
}

eha_io_t eha_io_inject_interface(eha_io_inject_t *inj)
{
    eha_io_t io = { inj,
                    inj_open,
                    inj_read,
                    inj_write,
                    inj_safe,
                    inj_close,
                    inj_error,
                    inj->inner.confirms,
                    inj->inner.paced };
    return io;
}
