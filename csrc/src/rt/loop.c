/* The real-time executor: periodic controller + driver with latched faults and a safe state. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/loop.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define LOAD(p)     __atomic_load_n((p), __ATOMIC_ACQUIRE)
#define STORE(p, v) __atomic_store_n((p), (v), __ATOMIC_RELEASE)

static const char *const FAULT_NAMES[] = { "none", "stroke",    "range", "rate",  "watchdog",
                                           "io",   "nonfinite", "estop", "frozen" };
static const char *const STOP_NAMES[] = { "running", "end", "fault", "request", "open" };

const char *eha_rt_fault_name(int cause)
{
    return cause >= 0 && cause <= EHA_FAULT_FROZEN ? FAULT_NAMES[cause] : "unknown";
}

const char *eha_rt_stop_name(int stop)
{
    return stop >= 0 && stop <= EHA_STOP_OPEN ? STOP_NAMES[stop] : "unknown";
}

eha_status_t eha_rt_init(eha_rt_loop_t *loop, const eha_rt_config_t *cfg, eha_controller_t *ctl,
                         eha_io_t io, const double *ref, uint64_t n, eha_rt_log_t *log)
{
    if (!loop || !cfg || !ctl || !ref || n < 1 || !io.open || !io.read || !io.write || !io.safe ||
        !io.close || !io.error) {
        return EHA_ERR_ARG;
    }
    const eha_safety_t *sf = &ctl->safety;
    if (eha_rt_config_check(cfg, NULL, 0) != 0) { /* every range, and the rules between them */
        return EHA_ERR_VALUE;
    }
    if (!isfinite(cfg->ts) || !(cfg->ts > 0.0) || !isfinite(cfg->read_timeout) ||
        !(cfg->read_timeout > 0.0) || !(cfg->read_timeout < cfg->ts) || cfg->watchdog < 0 ||
        !isfinite(cfg->u_safe) || !(cfg->u_safe >= sf->u_min && cfg->u_safe <= sf->u_max) ||
        !isfinite(cfg->safe_ramp) || !(cfg->safe_ramp >= 0.0) || cfg->priority < 0 ||
        cfg->priority > 99 || !(cfg->start_tolerance >= 0.0)) {
        return EHA_ERR_VALUE;
    }
    for (uint64_t k = 0; k < n; ++k) {
        if (!isfinite(ref[k])) {
            return EHA_ERR_VALUE;
        }
    }
    memset(loop, 0, sizeof(*loop));
    eha_status_t st =
        eha_plausibility_init(&loop->plaus, cfg->y_lo, cfg->y_hi, cfg->rate_max, cfg->ts);
    if (st != EHA_OK) {
        return st;
    }
    if (!(cfg->frozen_time >= 0.0) || !isfinite(cfg->frozen_time)) {
        return EHA_ERR_VALUE;
    }
    st = eha_frozen_init(&loop->frozen, (int)llround(cfg->frozen_time / cfg->ts), cfg->frozen_tol,
                         cfg->frozen_u > 0.0 ? cfg->frozen_u : 1.0);
    if (st != EHA_OK) {
        return st;
    }
    loop->cfg = *cfg;
    loop->ctl = ctl;
    loop->io = io;
    loop->ref = ref;
    loop->n = n;
    loop->log = log;
    loop->stats.fault.y = NAN;
    return EHA_OK;
}

void eha_rt_request_stop(eha_rt_loop_t *loop)
{
    STORE(&loop->stop_request, 1);
}

void eha_rt_estop(eha_rt_loop_t *loop)
{
    STORE(&loop->estop_request, 1);
}

uint64_t eha_rt_progress(const eha_rt_loop_t *loop)
{
    return LOAD(&loop->progress);
}

uint64_t eha_rt_overruns(const eha_rt_loop_t *loop)
{
    return LOAD(&loop->overruns_live);
}

/* The output the controller's model expects now: what a missing reading is replaced by.
 * State kind: Psi (Phi xhat + Gamma u_prev), which makes the innovation zero. */
static double predicted_output(const eha_controller_t *ctl, double y_last)
{
    /* A PID has no model: hold the last good sample. */
    return ctl->kind == EHA_CTRL_PID ? y_last : eha_observer_predict(&ctl->obs);
}

static void latch(eha_rt_loop_t *loop, int cause, uint64_t k, double y, int *safe)
{
    eha_rt_stats_t *s = &loop->stats;
    if (s->fault.cause == EHA_FAULT_NONE) {
        s->fault.cause = cause;
        s->fault.sample = k;
        s->fault.time = (double)k * loop->cfg.ts;
        s->fault.y = y;
        s->stop = EHA_STOP_FAULT;
    }
    *safe = 1;
}

static void hist_add(uint32_t *hist, double us)
{
    const long bin = us <= 0.0 ? 0 : us >= EHA_RT_HIST_US ? EHA_RT_HIST_US : (long)us;
    hist[bin]++;
}

static double hist_percentile(const uint32_t *hist, uint64_t total, double p)
{
    if (total == 0) {
        return NAN;
    }
    const double want = p / 100.0 * (double)total;
    uint64_t acc = 0;
    for (int i = 0; i <= EHA_RT_HIST_US; ++i) {
        acc += hist[i];
        if ((double)acc >= want && acc > 0) {
            return (double)i;
        }
    }
    return (double)EHA_RT_HIST_US;
}

double eha_rt_lateness_percentile(const eha_rt_loop_t *loop, double p)
{
    return hist_percentile(loop->stats.late_hist, loop->stats.samples, p);
}

double eha_rt_compute_percentile(const eha_rt_loop_t *loop, double p)
{
    return hist_percentile(loop->stats.compute_hist, loop->stats.samples, p);
}

static void copy_io_error(eha_rt_loop_t *loop)
{
    const char *e = loop->io.error(loop->io.self);
    if (e && e[0] && loop->stats.io_error[0] == '\0') {
        snprintf(loop->stats.io_error, sizeof(loop->stats.io_error), "%s", e);
    }
}

int eha_rt_run(eha_rt_loop_t *loop)
{
    eha_rt_stats_t *s = &loop->stats;
    const eha_rt_config_t *c = &loop->cfg;
    eha_io_t io = loop->io;
    eha_controller_t *ctl = loop->ctl;
    const double *ref = loop->ref;
    const uint64_t n = loop->n;

    eha_rt_sched_setup(c->priority, c->lock_memory, &s->sched);
    double y_rest = NAN;
    if (io.open(io.self, ref[0], &y_rest) != EHA_IO_OK) {
        copy_io_error(loop);
        io.close(io.self);
        s->stop = EHA_STOP_OPEN;
        return s->stop;
    }
    if (!(fabs(y_rest - ref[0]) <= c->start_tolerance)) {
        snprintf(s->io_error, sizeof(s->io_error),
                 "the plant is at %.6g mm, the reference starts at %.6g mm (tolerance %g mm)",
                 y_rest, ref[0], c->start_tolerance);
        io.safe(io.self, c->u_safe);
        io.close(io.self);
        s->stop = EHA_STOP_OPEN;
        return s->stop;
    }
    /* Reset as the batch runner does: at rest at the reference's start. */
    eha_controller_reset(ctl, ref[0], ref[0]);
    eha_plausibility_reset(&loop->plaus, ref[0]);
    eha_frozen_reset(&loop->frozen, ref[0]);

    const int64_t ts_ns = (int64_t)llround(c->ts * 1e9);
    const int64_t rt_ns = (int64_t)llround(c->read_timeout * 1e9);
    const uint64_t preview = (uint64_t)ctl->ff.preview;
    const double ramp_step = c->safe_ramp * c->ts;
    int safe = 0;
    int misses = 0;
    double u_last = ctl->u, y_last = ref[0];
    const int64_t t0 = eha_rt_now_ns();

    for (uint64_t k = 0;; ++k) {
        if (!safe && k >= n) {
            s->stop = EHA_STOP_END;
            safe = 1;
            if (ramp_step <= 0.0 || u_last == c->u_safe) {
                break; /* nothing to ramp: the safe command is written below */
            }
        }
        const int64_t deadline = t0 + (int64_t)k * ts_ns;
        while (eha_rt_sleep_until(deadline) != 0 && !LOAD(&loop->stop_request)) {
        }
        const int64_t wake = eha_rt_now_ns();
        const double late_us = (double)(wake - deadline) / 1e3;
        if (wake - deadline > ts_ns) {
            s->overruns++;
            STORE(&loop->overruns_live, s->overruns);
        }
        if (!safe && LOAD(&loop->estop_request)) {
            latch(loop, EHA_FAULT_ESTOP, k, NAN, &safe);
        } else if (!safe && LOAD(&loop->stop_request)) {
            s->stop = EHA_STOP_REQUEST;
            safe = 1;
        }

        double y = NAN;
        const int io_st = io.read(io.self, k, deadline + rt_ns, &y);
        const int64_t t_read = eha_rt_now_ns();
        double y_use = y_last;
        if (!safe) {
            if (io_st == EHA_IO_OK) {
                const int cause = eha_plausibility_step(&loop->plaus, y);
                if (cause == EHA_PLAUS_RANGE) {
                    latch(loop, EHA_FAULT_RANGE, k, y, &safe);
                } else if (cause == EHA_PLAUS_RATE) {
                    latch(loop, EHA_FAULT_RATE, k, y, &safe);
                } else if (eha_frozen_step(&loop->frozen, y, u_last)) {
                    latch(loop, EHA_FAULT_FROZEN, k, y, &safe);
                } else {
                    misses = 0;
                    y_use = y_last = y;
                }
            } else if (io_st == EHA_IO_TIMEOUT || io_st == EHA_IO_STALE) {
                s->lost += io_st == EHA_IO_TIMEOUT;
                s->stale += io_st == EHA_IO_STALE;
                eha_plausibility_skip(&loop->plaus);
                if (++misses > c->watchdog) {
                    latch(loop, EHA_FAULT_WATCHDOG, k, NAN, &safe);
                } else {
                    y_use = predicted_output(ctl, y_last);
                    s->predicted++;
                }
            } else if (io_st == EHA_IO_ESTOP) {
                latch(loop, EHA_FAULT_ESTOP, k, NAN, &safe);
            } else {
                copy_io_error(loop);
                latch(loop, EHA_FAULT_IO, k, NAN, &safe);
            }
        }

        double u = u_last, u_raw = u_last, compute_us = 0.0;
        if (!safe) {
            const uint64_t ka = k + preview < n ? k + preview : n - 1;
            const int64_t tc = eha_rt_now_ns();
            u = eha_controller_step(ctl, y_use, ref[ka]);
            compute_us = (double)(eha_rt_now_ns() - tc) / 1e3;
            u_raw = ctl->u_raw;
            if (ctl->safety.fault) {
                latch(loop, EHA_FAULT_STROKE, k, y_use, &safe);
            } else if (!isfinite(u)) {
                latch(loop, EHA_FAULT_NONFINITE, k, y_use, &safe);
            }
        }
        if (safe) {
            /* The safe state: step to u_safe, or ramp towards it on the sample clock. */
            const double d = c->u_safe - u_last;
            u = (ramp_step > 0.0 && fabs(d) > ramp_step) ? u_last + (d > 0 ? ramp_step : -ramp_step)
                                                         : c->u_safe;
            u = isfinite(u) ? u : c->u_safe;
        }
        const int64_t tw = eha_rt_now_ns();
        if (io.write(io.self, k, u) != EHA_IO_OK && !safe) {
            copy_io_error(loop);
            latch(loop, EHA_FAULT_IO, k, NAN, &safe);
        }
        const int64_t t_end = eha_rt_now_ns();
        u_last = u;
        const double io_us = (double)((t_read - wake) + (t_end - tw)) / 1e3;

        s->samples++;
        hist_add(s->late_hist, late_us);
        hist_add(s->compute_hist, compute_us);
        s->lateness_max_us = late_us > s->lateness_max_us ? late_us : s->lateness_max_us;
        s->compute_max_us = compute_us > s->compute_max_us ? compute_us : s->compute_max_us;
        s->io_max_us = io_us > s->io_max_us ? io_us : s->io_max_us;
        s->compute_sum_us += compute_us;
        s->io_sum_us += io_us;
        if (loop->log) {
            eha_rt_record_t rec;
            rec.k = k;
            rec.t = (double)k * c->ts;
            rec.r = ref[k < n ? k : n - 1];
            rec.y = y;
            rec.u = u;
            rec.u_raw = safe ? u : u_raw;
            rec.fault = s->fault.cause;
            rec.io = io_st;
            rec.lateness_us = late_us;
            rec.compute_us = compute_us;
            rec.io_us = io_us;
            (void)eha_rt_log_push(loop->log, &rec);
        }
        STORE(&loop->progress, s->samples);
        if (safe && u == c->u_safe) {
            break;
        }
    }
    /* Every way out writes the safe command through the driver, then closes it. */
    if (io.safe(io.self, c->u_safe) != EHA_IO_OK) {
        copy_io_error(loop);
    }
    s->u_last = c->u_safe;
    io.close(io.self);
    if (loop->log) {
        s->log_dropped = LOAD(&loop->log->dropped);
    }
    return s->stop;
}

const eha_rt_stats_t *eha_rt_stats(const eha_rt_loop_t *loop)
{
    return &loop->stats;
}

size_t eha_sizeof_rt_stats(void)
{
    return sizeof(eha_rt_stats_t);
}

size_t eha_sizeof_rt_log(void)
{
    return sizeof(eha_rt_log_t);
}

size_t eha_sizeof_io(void)
{
    return sizeof(eha_io_t);
}

size_t eha_sizeof_rt_loop(void)
{
    return sizeof(eha_rt_loop_t);
}

size_t eha_sizeof_rt_config(void)
{
    return sizeof(eha_rt_config_t);
}
