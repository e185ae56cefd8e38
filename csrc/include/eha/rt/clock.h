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
    int fifo;       /**< 1: the calling thread runs SCHED_FIFO at priority */
    int priority;   /**< the priority asked for */
    int locked;     /**< 1: mlockall(MCL_CURRENT | MCL_FUTURE) succeeded */
    char note[192]; /**< what failed and why, "" when everything asked for was granted */
} eha_rt_sched_t;

/** SCHED_FIFO at priority (1..99; 0 = do not ask) for the calling thread, and
 *  mlockall when lock_memory; fills out (never fails). */
void eha_rt_sched_setup(int priority, int lock_memory, eha_rt_sched_t *out);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_CLOCK_H */
