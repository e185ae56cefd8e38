/* The run's log: single-producer single-consumer ring and a CSV writer thread. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/log.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "eha/rt/file.h"

/* GCC/Clang atomics: C99 has none of its own. */
#define LOAD_ACQ(p)     __atomic_load_n((p), __ATOMIC_ACQUIRE)
#define STORE_REL(p, v) __atomic_store_n((p), (v), __ATOMIC_RELEASE)

static const char HEADER[] = "k,t,r,y,u,u_raw,fault,io,lateness_us,compute_us,io_us\n";

static int write_record(FILE *f, const eha_rt_record_t *r)
{
    /* %.17g: the log holds the loop's numbers exactly */
    return fprintf(f, "%llu,%.17g,%.17g,%.17g,%.17g,%.17g,%d,%d,%.3f,%.3f,%.3f\n",
                   (unsigned long long)r->k, r->t, r->r, r->y, r->u, r->u_raw, (int)r->fault,
                   (int)r->io, r->lateness_us, r->compute_us, r->io_us);
}

static int drain(eha_rt_log_t *log)
{
    const uint64_t head = LOAD_ACQ(&log->head);
    uint64_t tail = log->tail;
    int rc = 0;
    while (tail < head && !log->failed) {
        if (write_record(log->f, &log->ring[tail & (log->cap - 1)]) < 0) {
            log->failed = 1;
            rc = -1;
        }
        ++tail;
        ++log->written;
    }
    STORE_REL(&log->tail, tail);
    if (fflush(log->f) != 0) {
        log->failed = 1;
        rc = -1;
    }
    return rc;
}

static void *writer(void *arg)
{
    eha_rt_log_t *log = arg;
    struct timespec ts;
    ts.tv_sec = (time_t)(log->flush_period_ns / 1000000000LL);
    ts.tv_nsec = (long)(log->flush_period_ns % 1000000000LL);
    while (!LOAD_ACQ(&log->stop)) {
        nanosleep(&ts, NULL);
        (void)drain(log);
    }
    return NULL;
}

eha_status_t eha_rt_log_open(eha_rt_log_t *log, const char *path, size_t capacity,
                             double flush_period)
{
    if (!log) {
        return EHA_ERR_ARG;
    }
    memset(log, 0, sizeof(*log));
    if (!path || capacity < 2 || !(flush_period > 0.0 && flush_period <= 1.0)) {
        snprintf(log->err, sizeof(log->err), "log: invalid settings");
        return EHA_ERR_ARG;
    }
    uint64_t cap = 2;
    while (cap < capacity) {
        cap <<= 1;
    }
    log->ring = calloc((size_t)cap, sizeof(eha_rt_record_t));
    if (!log->ring) {
        snprintf(log->err, sizeof(log->err), "log: no memory for %llu records",
                 (unsigned long long)cap);
        return EHA_ERR_ARG;
    }
    /* Touch every page now: calloc maps zero pages lazily, and the loop would otherwise take
     * a page fault (and zero a page) at each new one it pushes into, without mlockall. */
    volatile unsigned char *page = (volatile unsigned char *)log->ring;
    for (size_t b = 0; b < (size_t)cap * sizeof(eha_rt_record_t); b += 4096) {
        page[b] = 0;
    }
    log->cap = cap;
    log->flush_period_ns = (int64_t)(flush_period * 1e9);
    const int fd = eha_rt_create_regular(path, "log", log->err, sizeof(log->err));
    log->f = fd >= 0 ? fdopen(fd, "w") : NULL;
    if (!log->f) {
        if (fd >= 0) {
            close(fd);
        }
        free(log->ring);
        log->ring = NULL;
        return EHA_ERR_VALUE;
    }
    if (fputs(HEADER, log->f) < 0 || fflush(log->f) != 0) {
        snprintf(log->err, sizeof(log->err), "cannot write the log file %s", path);
        fclose(log->f);
        free(log->ring);
        log->ring = NULL;
        return EHA_ERR_VALUE;
    }
    if (pthread_create(&log->thread, NULL, writer, log) != 0) {
        fclose(log->f);
        free(log->ring);
        log->ring = NULL;
        return EHA_ERR_ARG;
    }
    log->running = 1;
    return EHA_OK;
}

int eha_rt_log_push(eha_rt_log_t *log, const eha_rt_record_t *rec)
{
    const uint64_t head = log->head;
    if (head - LOAD_ACQ(&log->tail) >= log->cap) {
        __atomic_add_fetch(&log->dropped, 1, __ATOMIC_RELAXED);
        return -1;
    }
    log->ring[head & (log->cap - 1)] = *rec;
    STORE_REL(&log->head, head + 1);
    return 0;
}

int eha_rt_log_close(eha_rt_log_t *log)
{
    if (!log || !log->running) {
        return -1;
    }
    STORE_REL(&log->stop, 1);
    pthread_join(log->thread, NULL);
    log->running = 0;
    int rc = drain(log);
    if (fclose(log->f) != 0) {
        rc = -1;
    }
    log->f = NULL;
    free(log->ring);
    log->ring = NULL;
    return rc || log->failed ? -1 : 0;
}

const char *eha_rt_log_error(const eha_rt_log_t *log)
{
    return log->err;
}
