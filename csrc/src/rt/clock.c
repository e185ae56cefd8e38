/* Monotonic time, absolute sleeps, SCHED_FIFO and locked memory. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/clock.h"

#include <errno.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

int64_t eha_rt_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

int eha_rt_sleep_until(int64_t t_ns)
{
    struct timespec ts;
    ts.tv_sec = (time_t)(t_ns / 1000000000LL);
    ts.tv_nsec = (long)(t_ns % 1000000000LL);
    const int rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
    return rc == 0 ? 0 : -1;
}

void eha_rt_sched_setup(int priority, int lock_memory, eha_rt_sched_t *out)
{
    memset(out, 0, sizeof(*out));
    out->priority = priority;
    size_t used = 0;
    if (priority > 0) {
        struct sched_param sp;
        memset(&sp, 0, sizeof(sp));
        const int lo = sched_get_priority_min(SCHED_FIFO), hi = sched_get_priority_max(SCHED_FIFO);
        sp.sched_priority = priority < lo ? lo : priority > hi ? hi : priority;
        const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
        if (rc == 0) {
            out->fifo = 1;
        } else {
            int w = snprintf(out->note, sizeof(out->note),
                             "SCHED_FIFO %d not permitted (%s): normal scheduling", priority,
                             strerror(rc));
            used = w > 0 ? (size_t)w : 0;
        }
    }
    if (lock_memory) {
        if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
            out->locked = 1;
        } else if (used < sizeof(out->note)) {
            snprintf(out->note + used, sizeof(out->note) - used, "%smlockall failed (%s)",
                     used ? "; " : "", strerror(errno));
        }
    }
}
