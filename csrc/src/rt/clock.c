/* Monotonic time, absolute sleeps, SCHED_FIFO and locked memory. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/clock.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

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

int eha_rt_cpu_latency_hold(void)
{
    const int fd = open("/dev/cpu_dma_latency", O_WRONLY);
    if (fd < 0) {
        return -1;
    }
    const int32_t zero = 0; /* the kernel reads a binary s32, us */
    if (write(fd, &zero, sizeof(zero)) != (ssize_t)sizeof(zero)) {
        close(fd);
        return -1;
    }
    return fd;
}

void eha_rt_cpu_latency_release(int fd)
{
    if (fd >= 0) {
        close(fd);
    }
}

#define PROBE_BINS 20000 /* 1 us bins; the last one holds everything beyond */

typedef struct {
    double seconds, interval;
    int priority;
    eha_rt_latency_t *out;
} probe_arg_t;

static void *probe_thread(void *argp)
{
    probe_arg_t *a = argp;
    eha_rt_latency_t *o = a->out;
    static const size_t bins = PROBE_BINS + 1;
    uint32_t hist[PROBE_BINS + 1];
    memset(hist, 0, sizeof(hist));
    eha_rt_sched_t sched;
    eha_rt_sched_setup(a->priority, 0, &sched);
    const int lat_fd = eha_rt_cpu_latency_hold();
    o->fifo = sched.fifo;
    o->cpu_latency = lat_fd >= 0;
    const int64_t step = (int64_t)llround(a->interval * 1e9);
    const uint64_t n = (uint64_t)llround(a->seconds / a->interval);
    int64_t t = eha_rt_now_ns() + step;
    double max_us = 0.0;
    for (uint64_t i = 0; i < n; ++i, t += step) {
        while (eha_rt_sleep_until(t) != 0) {
        }
        const double late = (double)(eha_rt_now_ns() - t) / 1e3;
        const size_t bin = late <= 0.0 ? 0 : late >= PROBE_BINS ? PROBE_BINS : (size_t)late;
        hist[bin]++;
        max_us = late > max_us ? late : max_us;
    }
    eha_rt_cpu_latency_release(lat_fd);
    o->samples = n;
    o->max_us = max_us;
    uint64_t acc = 0;
    o->p50_us = o->p99_us = NAN;
    for (size_t b = 0; b < bins; ++b) {
        acc += hist[b];
        if (isnan(o->p50_us) && (double)acc >= 0.5 * (double)n) {
            o->p50_us = (double)b;
        }
        if (isnan(o->p99_us) && (double)acc >= 0.99 * (double)n) {
            o->p99_us = (double)b;
        }
    }
    return NULL;
}

int eha_rt_probe_latency(double seconds, double interval, int priority, eha_rt_latency_t *out)
{
    if (!out || !(seconds > 0.0 && seconds <= 60.0) || !(interval > 0.0 && interval <= 60.0) ||
        interval > seconds || priority < 0 || priority > 99) {
        return -1;
    }
    memset(out, 0, sizeof(*out));
    out->seconds = seconds;
    out->interval = interval;
    probe_arg_t arg = { seconds, interval, priority, out };
    pthread_t th;
    if (pthread_create(&th, NULL, probe_thread, &arg) != 0) {
        return -1;
    }
    pthread_join(th, NULL);
    return 0;
}

size_t eha_sizeof_rt_latency(void)
{
    return sizeof(eha_rt_latency_t);
}

int eha_rt_latency_check(double probe_p99_us, double run_p99_us, char *msg, size_t n)
{
    char tmp[8];
    if (!msg || !n) {
        msg = tmp;
        n = sizeof(tmp);
    }
    msg[0] = '\0';
    if (!(isfinite(probe_p99_us) && probe_p99_us >= 0.0) ||
        !(isfinite(run_p99_us) && run_p99_us >= 0.0)) {
        snprintf(msg, n, "no latency check: the %s p99 is %s",
                 isfinite(probe_p99_us) && probe_p99_us >= 0.0 ? "run's" : "pre-start probe's",
                 "not measured");
        return -1;
    }
    const double base =
        probe_p99_us > EHA_RT_LATENCY_FLOOR_US ? probe_p99_us : EHA_RT_LATENCY_FLOOR_US;
    if (!(run_p99_us > EHA_RT_LATENCY_RATIO_MAX * base)) {
        return 0;
    }
    char measured[96];
    if (probe_p99_us >= EHA_RT_LATENCY_FLOOR_US) {
        snprintf(measured, sizeof(measured), "measured before the start");
    } else {
        snprintf(measured, sizeof(measured), "floor (measured before the start: %.0f us)",
                 probe_p99_us);
    }
    snprintf(msg, n,
             "the run's wake-up lateness p99 was %.0f us, %.1fx the %.0f us %s, beyond %gx: the "
             "machine was busier during the run than when it was measured; deadlines sized from "
             "that measurement (the desktop profile's) and this run's timing are not the measured "
             "machine's",
             run_p99_us, run_p99_us / base, base, measured, EHA_RT_LATENCY_RATIO_MAX);
    return 1;
}
