/**
 * @file log.h
 * @brief The run's log: a lock-free ring the loop pushes into, and a writer
 *        thread that streams it to a CSV file.
 *
 * One producer (the loop), one consumer (the writer): head and tail are
 * atomics, a record is copied in before head is published.  The writer wakes
 * every flush_period (at most 1 s), writes what is there and flushes, so a
 * killed process loses at most the last period.  A full ring never blocks
 * the loop: the record is counted in dropped.
 *
 * Columns: k,t,r,y,u,u_raw,fault,io,lateness_us,compute_us,io_us
 * (sample, nominal time s, reference mm, measured position mm, applied
 * command V, command before the safety block V, latched fault cause, I/O
 * status of the read (eha_io_status_t), wake-up lateness, controller compute
 * time, I/O time).  The last row is the final safe write (after the loop's
 * last sample, y NaN): io is EHA_RT_LOG_SAFE + the driver's safe() status,
 * so 10 confirmed, 14 held by the plant side's own watchdog, 11 not
 * confirmed in time, 9 refused or failed; io_us is how long it took.
 */
#ifndef EHA_RT_LOG_H
#define EHA_RT_LOG_H

#include <pthread.h>
#include <stdint.h>
#include <stdio.h>

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The io column of the final safe write: this + the driver's safe() status. */
#define EHA_RT_LOG_SAFE 10

typedef struct {
    uint64_t k;
    double t, r, y, u, u_raw;
    int32_t fault, io;
    double lateness_us, compute_us, io_us;
} eha_rt_record_t;

typedef struct {
    eha_rt_record_t *ring; /**< allocated by open, capacity a power of two */
    uint64_t cap;
    uint64_t head, tail; /**< atomics: pushed, written */
    uint64_t dropped;    /**< atomic: records lost to a full ring */
    uint64_t written;
    int64_t flush_period_ns;
    int stop; /**< atomic */
    int running;
    int failed; /**< a write error ended the stream */
    FILE *f;
    pthread_t thread;
    char err[320]; /**< why open failed */
} eha_rt_log_t;

/** Create path (truncating it; never through a symbolic link, only a regular file: see
 *  file.h), write the header and start the writer.  capacity: records (rounded up to a
 *  power of two); flush_period s in (0, 1].  On failure the reason is in log->err. */
eha_status_t eha_rt_log_open(eha_rt_log_t *log, const char *path, size_t capacity,
                             double flush_period);
/** Why eha_rt_log_open failed ("" if it did not). */
const char *eha_rt_log_error(const eha_rt_log_t *log);
/** Append one record (lock-free, never blocks); 0, or -1 if the ring was full. */
int eha_rt_log_push(eha_rt_log_t *log, const eha_rt_record_t *rec);
/** Write everything left, stop the writer, close the file; 0 or -1 on a write error. */
int eha_rt_log_close(eha_rt_log_t *log);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_LOG_H */
