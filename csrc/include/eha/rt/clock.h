/**
 * @file clock.h
 * @brief Time and scheduling for the real-time loop (POSIX).
 *
 * Time is CLOCK_MONOTONIC in integer nanoseconds.  Sleeps are to absolute
 * deadlines (clock_nanosleep with TIMER_ABSTIME), so a late wake-up never
 * shifts the deadlines after it.  eha_rt_sched_setup() asks for SCHED_FIFO
 * and locked memory and reports what it got: without the privilege (no
 * CAP_SYS_NICE, RLIMIT_RTPRIO 0, RLIMIT_MEMLOCK too small) it falls back to
 * normal scheduling and says so in note.
 */
#ifndef EHA_RT_CLOCK_H
#define EHA_RT_CLOCK_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** CLOCK_MONOTONIC, ns. */
int64_t eha_rt_now_ns(void);

/** Sleep until the absolute CLOCK_MONOTONIC time t_ns; returns 0, or -1 when a
 *  signal interrupted the sleep (the caller checks its stop flag and sleeps again). */
int eha_rt_sleep_until(int64_t t_ns);

/** What eha_rt_sched_setup() obtained. */
typedef struct {
    int fifo;        /**< 1: the calling thread runs SCHED_FIFO at priority */
    int priority;    /**< the priority asked for */
    int locked;      /**< 1: mlockall(MCL_CURRENT | MCL_FUTURE) succeeded */
    int cpu_latency; /**< 1: /dev/cpu_dma_latency is held at 0 us */
    char note[192];  /**< what failed and why, "" when everything asked for was granted */
} eha_rt_sched_t;

/** SCHED_FIFO at priority (1..99; 0 = do not ask) for the calling thread, and
 *  mlockall when lock_memory; fills out (never fails). */
void eha_rt_sched_setup(int priority, int lock_memory, eha_rt_sched_t *out);

/** Ask the kernel for 0 us CPU wake-up latency (no deep idle states) while the
 *  returned descriptor stays open, as cyclictest and LinuxCNC do; -1 when
 *  /dev/cpu_dma_latency cannot be opened or written (no root). */
int eha_rt_cpu_latency_hold(void);
void eha_rt_cpu_latency_release(int fd);

/** What eha_rt_probe_latency() measured: the machine's timer wake-up latency. */
typedef struct {
    double seconds;  /**< measured for, s */
    double interval; /**< period of the wake-ups, s */
    uint64_t samples;
    double p50_us, p99_us, max_us;
    int fifo;        /**< the probe thread ran SCHED_FIFO */
    int cpu_latency; /**< it held /dev/cpu_dma_latency */
} eha_rt_latency_t;

/** Measure wake-up latency as cyclictest does: a thread of its own at
 *  priority (0: normal scheduling) sleeps to absolute deadlines every
 *  interval s for seconds s (each in (0, 60]) and records how late it woke.
 *  0, or -1 for bad arguments or when no thread could be started. */
int eha_rt_probe_latency(double seconds, double interval, int priority, eha_rt_latency_t *out);
size_t eha_sizeof_rt_latency(void);

/* The run against its pre-start measurement: the desktop profile sizes its deadlines from the
 * probe, and any profile's timing figures assume the machine stayed as it was measured. */
#define EHA_RT_LATENCY_RATIO_MAX 1.5 /**< a run's p99 lateness beyond this x the probe's: flagged */
#define EHA_RT_LATENCY_FLOOR_US                                                                    \
    100.0 /**< p99s below this are the timer's own jitter: never flagged */

/** Compare a run's wake-up lateness p99 with the probe's before the start.  Returns 1 when
 *  run_p99_us exceeds EHA_RT_LATENCY_RATIO_MAX x max(probe_p99_us, EHA_RT_LATENCY_FLOOR_US)
 *  (the machine got busier during the run than when it was measured) and writes one line
 *  into msg saying both figures; 0 when it did not (msg ""), -1 when either figure is not a
 *  finite number >= 0 (no run or no probe: msg says which). */
int eha_rt_latency_check(double probe_p99_us, double run_p99_us, char *msg, size_t n);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_CLOCK_H */
