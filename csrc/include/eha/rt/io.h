/**
 * @file io.h
 * @brief The I/O driver interface of the real-time loop.
 *
 * A driver connects the loop to a plant: UDP to a HIL server (io_udp.h), an
 * in-process plant (io_sim.h), a DAQ card (io_comedi.h).  Each has its own
 * init (configuration, no I/O) and exposes five operations through eha_io_t:
 *
 *   open(y0, &y)        start: put a simulated plant at rest at y0 (mm), or
 *                        check a real one; y is its position (mm) at rest
 *   read(k, dl, &y)      the position of sample k, mm, before the absolute
 *                        CLOCK_MONOTONIC deadline dl (ns)
 *   write(k, u)          the command of sample k, V (never blocks)
 *   safe(u)              the safe command, V, on every way out: EHA_IO_OK when
 *                        the plant side confirmed it holds u, EHA_IO_HELD
 *                        when it already held u by its own watchdog,
 *                        EHA_IO_TIMEOUT when nothing confirmed it in time
 *   close()              release everything (after safe)
 *
 * read() returns an eha_io_status_t: a missed deadline or a reading that is
 * not new is not an error, the loop's watchdog decides what it means.
 */
#ifndef EHA_RT_IO_H
#define EHA_RT_IO_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    EHA_IO_OK = 0,
    EHA_IO_TIMEOUT = 1, /**< no reading before the deadline (lost or late) */
    EHA_IO_STALE = 2,   /**< the reading is not newer than the last one */
    EHA_IO_ESTOP = 3,   /**< the plant side signals an emergency stop */
    EHA_IO_HELD = 4,    /**< safe(): the plant side's own watchdog already applied u */
    EHA_IO_SKIPPED = 5, /**< the loop took no reading: it woke after the read's deadline */
    EHA_IO_ERROR = -1   /**< the I/O failed (see error()) */
} eha_io_status_t;

typedef struct {
    void *self;
    int (*open)(void *self, double y0, double *y);
    int (*read)(void *self, uint64_t k, int64_t deadline_ns, double *y);
    int (*write)(void *self, uint64_t k, double u);
    int (*safe)(void *self, double u);
    void (*close)(void *self);
    const char *(*error)(void *self); /**< last error, "" if none */
} eha_io_t;

/**
 * Fault injection around another driver, for commissioning and tests: the
 * sensor freezes from sample freeze_at (reads repeat the last value) or
 * jumps by glitch_mm at sample glitch_at (one sample).  -1 disables each.
 */
typedef struct {
    eha_io_t inner;
    int64_t freeze_at, glitch_at;
    double glitch_mm;
    double y_frozen;
} eha_io_inject_t;

void eha_io_inject_init(eha_io_inject_t *inj, eha_io_t inner, int64_t freeze_at, int64_t glitch_at,
                        double glitch_mm);
eha_io_t eha_io_inject_interface(eha_io_inject_t *inj);
size_t eha_sizeof_io_inject(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_IO_H */
