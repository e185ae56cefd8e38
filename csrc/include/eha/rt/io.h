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
 *
 * Two facts about the driver go with the operations: confirms says what its
 * safe() returning EHA_IO_OK is evidence of (EHA_IO_CONFIRMS_*: a HIL server's
 * acknowledgement is not a DAQ card's successful write, and neither is a
 * read-back of the valve), and paced is 1 for a plant that waits for the loop
 * (in-process): a stall of the loop then harms nothing and is no fault.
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

/** What a driver's confirmed safe() is evidence of (eha_io_t.confirms). */
#define EHA_IO_CONFIRMS_ACK   "server ack"   /**< the HIL server acknowledged the command */
#define EHA_IO_CONFIRMS_WRITE "driver write" /**< the DAQ card's write succeeded, no read-back */
#define EHA_IO_CONFIRMS_PLANT "in-process plant" /**< the simulated plant took the command */
/** What EHA_IO_HELD is evidence of: the plant side's own watchdog (the HIL server's). */
#define EHA_IO_CONFIRMS_HELD "server watchdog"

/** What confirms (EHA_IO_CONFIRMS_*) is evidence of, as the end of a sentence "the safe
 *  command 0 V was ...": "acknowledged by the HIL server", "held by the HIL server's own
 *  watchdog", "taken by the in-process plant", and for a DAQ card "written to the card (its
 *  driver reported success; nothing reads the valve back)".  Reports and consoles (eharun's,
 *  ehatrack run's) say this, never a bare "confirmed" for a write nobody read back. */
const char *eha_io_confirms_words(const char *confirms);

typedef struct {
    void *self;
    int (*open)(void *self, double y0, double *y);
    int (*read)(void *self, uint64_t k, int64_t deadline_ns, double *y);
    int (*write)(void *self, uint64_t k, double u);
    int (*safe)(void *self, double u);
    void (*close)(void *self);
    const char *(*error)(void *self); /**< last error, "" if none */
    const char *confirms;             /**< EHA_IO_CONFIRMS_*: what safe()'s EHA_IO_OK means */
    int paced;                        /**< 1: the plant waits for the loop (a stall is no fault) */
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
