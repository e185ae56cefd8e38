/**
 * @file loop.h
 * @brief The real-time executor: a controller and an I/O driver on a
 *        periodic CLOCK_MONOTONIC schedule, with its fail-safe behaviour.
 *
 * Sample k starts at the absolute deadline t0 + k Ts:
 *
 *   a wake-up later than stall_limit (the loop's own process stalled)
 *                                                -> fault STALL
 *   read y(k) from the driver, due read_timeout after the deadline; a loop
 *   that woke after that is late itself: it takes no reading (SKIPPED) and
 *   runs the sample on the observer's prediction (not the link's fault)
 *   plausibility (range, rate) of y(k)          -> fault RANGE / RATE
 *   a reading that stays put with the valve open -> fault FROZEN
 *   lost, late or stale reading: up to watchdog consecutive samples are
 *   ridden out on the observer's prediction     -> fault WATCHDOG after that
 *   u(k) = controller(y(k), r(k + P)); its stroke guard -> fault STROKE
 *   write u(k); log the sample (lock-free ring, see log.h)
 *
 * Faults latch with their cause, sample, time, the loop's lateness and the
 * consecutive readings missed (so a report can tell a stalled loop from a
 * silent link).  On every way out (end of the reference, a fault, an I/O
 * error, a stop or e-stop request) the loop enters the safe state: the
 * command goes to u_safe, stepped, or ramped at safe_ramp V/s (faster when
 * needed to arrive within safe_ramp_time, at most EHA_RT_RAMP_TIME_MAX).
 * The ramp is for ways out the loop can still trust: the end, a stop request,
 * the link's or the loop's timing (watchdog, stall, io).  A fault that a
 * reading or the command tripped (stroke guard, range, rate, frozen,
 * non-finite) and an e-stop step straight to u_safe: a ramp would go on
 * driving the piston the way that tripped it.  During the ramp the readings
 * are still checked (plausibility, stroke guard, watchdog) and a failed check,
 * a new stop request (a second signal) or an e-stop steps straight to u_safe.
 * Then the driver's safe() writes u_safe and confirms it (stats.safe_confirmed,
 * and stats.confirmed_by says what confirmed it, EHA_IO_CONFIRMS_*; a failure
 * is in stats.safe_error, beside the fault's own io_error), that write is the
 * log's last row, and the driver is closed.  While it runs the loop holds the
 * CPU-latency request (/dev/cpu_dma_latency at 0 us, as cyclictest does) where
 * permitted, and touches its stack before the first sample (no page fault on
 * it later).  No allocation and no unbounded wait inside the loop.  A driver
 * that paces the plant itself (eha_io_t.paced: the in-process plant waits for
 * the loop) has no stall fault.
 */
#ifndef EHA_RT_LOOP_H
#define EHA_RT_LOOP_H

#include <stdint.h>

#include "eha/common.h"
#include "eha/control/controller.h"
#include "eha/control/safety.h"
#include "eha/rt/clock.h"
#include "eha/rt/config.h"
#include "eha/rt/io.h"
#include "eha/rt/log.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Latched fault causes (the log's fault column). */
typedef enum {
    EHA_FAULT_NONE = 0,
    EHA_FAULT_STROKE = 1,    /**< measured position left the stroke guard */
    EHA_FAULT_RANGE = 2,     /**< implausible reading: out of the sensor range or not finite */
    EHA_FAULT_RATE = 3,      /**< implausible reading: faster than the valve can move the piston */
    EHA_FAULT_WATCHDOG = 4,  /**< more consecutive lost / late readings than allowed */
    EHA_FAULT_IO = 5,        /**< the driver failed */
    EHA_FAULT_NONFINITE = 6, /**< the controller produced a non-finite command */
    EHA_FAULT_ESTOP = 7,     /**< emergency stop (request or plant side) */
    EHA_FAULT_FROZEN = 8,    /**< the reading does not move while the valve is open */
    EHA_FAULT_STALL = 9      /**< the loop's own process woke later than stall_limit */
} eha_fault_t;

/** The longest a safe ramp may take, s. */
#define EHA_RT_RAMP_TIME_MAX 2.0

/** How a safe ramp ended. */
typedef enum {
    EHA_RAMP_NONE = 0,   /**< no ramp, or it ran at its rate */
    EHA_RAMP_SIGNAL = 1, /**< a stop request (second signal) or e-stop during it */
    EHA_RAMP_CHECK = 2,  /**< a reading failed a check during it */
    EHA_RAMP_TIME = 3,   /**< its rate was raised to arrive within safe_ramp_time */
    EHA_RAMP_FAULT = 4   /**< skipped: the fault that began the safe state steps straight */
} eha_ramp_end_t;

/** How a run ended. */
typedef enum {
    EHA_STOP_NONE = 0, /**< still running */
    EHA_STOP_END = 1,  /**< the reference ran out */
    EHA_STOP_FAULT = 2,
    EHA_STOP_REQUEST = 3, /**< eha_rt_request_stop (SIGINT, SIGTERM) */
    EHA_STOP_OPEN = 4     /**< never started: the driver did not open, or the plant is not at
                               the reference's start (stats.io_error says which) */
} eha_stop_t;

/** Name of a fault cause ("stroke", "range", ...; "none"). */
const char *eha_rt_fault_name(int cause);
/** Name of a stop reason ("end", "fault", "request"). */
const char *eha_rt_stop_name(int stop);

/* eha_rt_config_t, the loop's settings, is declared in eha/rt/config.h (one declaration
 * that eharun and the Python binding read). */

/** Latency histogram: 1 us bins up to EHA_RT_HIST_US, the last bin for beyond. */
#define EHA_RT_HIST_US 20000

typedef struct {
    int cause; /**< eha_fault_t */
    uint64_t sample;
    double time;        /**< s from the start */
    double y;           /**< the reading that tripped it (NaN if none) */
    double lateness_us; /**< the loop's own wake-up lateness at that sample */
    int misses;         /**< consecutive readings lost or stale up to it */
} eha_rt_fault_t;

typedef struct {
    uint64_t samples;   /**< samples run (including the safe-state ramp) */
    uint64_t overruns;  /**< samples that started more than one period late */
    uint64_t lost;      /**< readings lost or late (TIMEOUT) */
    uint64_t stale;     /**< readings not newer than the previous */
    uint64_t predicted; /**< samples run on the observer's prediction */
    uint64_t skipped;   /**< readings not taken: the loop woke after their deadline */
    uint64_t log_dropped;
    uint64_t ramp_samples; /**< samples of the safe ramp */
    int ramp_end;          /**< eha_ramp_end_t */
    int safe_status;       /**< the driver's safe() status (eha_io_status_t) */
    int safe_confirmed;    /**< 1: the plant side confirmed it holds u_safe */
    double safe_us;        /**< how long the final safe write took */
    double lateness_max_us, compute_max_us, io_max_us;
    double compute_sum_us, io_sum_us;
    double u_last; /**< last command written, V */
    eha_rt_fault_t fault;
    int stop; /**< eha_stop_t */
    eha_rt_sched_t sched;
    uint32_t late_hist[EHA_RT_HIST_US + 1];
    uint32_t compute_hist[EHA_RT_HIST_US + 1];
    char io_error[160];    /**< the driver's message when it failed during the run */
    char safe_error[160];  /**< why the safe command was not confirmed ("" if it was) */
    char confirmed_by[32]; /**< what confirmed it (EHA_IO_CONFIRMS_*), "" if nothing did */
} eha_rt_stats_t;

typedef struct {
    eha_rt_config_t cfg;
    eha_controller_t *ctl;
    eha_io_t io;
    const double *ref;
    uint64_t n;
    eha_rt_log_t *log;
    eha_plausibility_t plaus;
    eha_frozen_t frozen;
    int stop_request;       /**< atomic: stop requests so far (each signal adds one) */
    int estop_request;      /**< atomic, set from any thread */
    uint64_t progress;      /**< atomic: samples done */
    uint64_t overruns_live; /**< atomic: overruns so far */
    eha_rt_stats_t stats;
} eha_rt_loop_t;

/** Check cfg and bind the parts (nothing is started).  ref holds n samples
 *  (mm) and must outlive the run; log may be NULL (no log). */
eha_status_t eha_rt_init(eha_rt_loop_t *loop, const eha_rt_config_t *cfg, eha_controller_t *ctl,
                         eha_io_t io, const double *ref, uint64_t n, eha_rt_log_t *log);

/** Open the driver at ref[0], reset the controller and run until the end, a
 *  fault or a stop request; the safe state and close happen before it returns.
 *  Returns the stop reason; statistics in loop->stats. */
int eha_rt_run(eha_rt_loop_t *loop);

/** Ask a running loop to stop (safe from a signal handler or another thread). */
void eha_rt_request_stop(eha_rt_loop_t *loop);
/** Latch an e-stop fault (same). */
void eha_rt_estop(eha_rt_loop_t *loop);
/** Samples done so far (any thread). */
uint64_t eha_rt_progress(const eha_rt_loop_t *loop);
/** Overruns so far (any thread; equals stats.overruns once the run has returned). */
uint64_t eha_rt_overruns(const eha_rt_loop_t *loop);

/** Percentile p (0..100) of the wake-up lateness or compute time, us (1 us bins). */
double eha_rt_lateness_percentile(const eha_rt_loop_t *loop, double p);
double eha_rt_compute_percentile(const eha_rt_loop_t *loop, double p);

/** The statistics of a run (valid after eha_rt_run returns). */
const eha_rt_stats_t *eha_rt_stats(const eha_rt_loop_t *loop);

size_t eha_sizeof_rt_loop(void);
size_t eha_sizeof_rt_config(void);
size_t eha_sizeof_rt_stats(void);
size_t eha_sizeof_rt_log(void);
size_t eha_sizeof_io(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_LOOP_H */
