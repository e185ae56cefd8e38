/* The real-time executor: periodic controller + driver with latched faults and a safe state. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/loop.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define LOAD(p)     __atomic_load_n((p), __ATOMIC_ACQUIRE)
#define STORE(p, v) __atomic_store_n((p), (v), __ATOMIC_RELEASE)

static const char *const FAULT_NAMES[] = { "none", "stroke",    "range", "rate",   "watchdog",
                                           "io",   "nonfinite", "estop", "frozen", "stall" };
static const char *const STOP_NAMES[] = { "running", "end", "fault", "request", "open" };

const char *eha_rt_fault_name(int cause)
{
    return cause >= 0 && cause <= EHA_FAULT_STALL ? FAULT_NAMES[cause] : "unknown";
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
        !isfinite(cfg->safe_ramp) || !(cfg->safe_ramp >= 0.0) ||
        !(cfg->safe_ramp_time >= 0.0 && cfg->safe_ramp_time <= EHA_RT_RAMP_TIME_MAX) ||
        !(cfg->stall_limit >= 0.0 && cfg->stall_limit <= EHA_RT_STALL_MAX) || cfg->priority < 0 ||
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
    __atomic_add_fetch(&loop->stop_request, 1, __ATOMIC_ACQ_REL);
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

/* What the loop knows about the sample a fault trips at. */
typedef struct {
    uint64_t k;
    double late_us;
    int misses;
} where_t;

static void latch(eha_rt_loop_t *loop, int cause, const where_t *at, double y, int *safe)
{
    eha_rt_stats_t *s = &loop->stats;
    if (s->fault.cause == EHA_FAULT_NONE) {
        s->fault.cause = cause;
        s->fault.sample = at->k;
        s->fault.time = (double)at->k * loop->cfg.ts;
        s->fault.y = y;
        s->fault.lateness_us = at->late_us;
        s->fault.misses = at->misses;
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

static void push_record(eha_rt_loop_t *loop, uint64_t k, double y, double u, double u_raw, int io,
                        double late_us, double compute_us, double io_us)
{
    if (!loop->log) {
        return;
    }
    const uint64_t n = loop->n;
    eha_rt_record_t rec;
    rec.k = k;
    rec.t = (double)k * loop->cfg.ts;
    rec.r = loop->ref[k < n ? k : n - 1];
    rec.y = y;
    rec.u = u;
    rec.u_raw = u_raw;
    rec.fault = loop->stats.fault.cause;
    rec.io = io;
    rec.lateness_us = late_us;
    rec.compute_us = compute_us;
    rec.io_us = io_us;
    (void)eha_rt_log_push(loop->log, &rec);
}

/* The driver's safe() on the way out: confirmed or not, timed, and the log's last row. */
static void final_safe(eha_rt_loop_t *loop, uint64_t k_next)
{
    eha_rt_stats_t *s = &loop->stats;
    const double u_safe = loop->cfg.u_safe;
    const int64_t t = eha_rt_now_ns();
    const int st = loop->io.safe(loop->io.self, u_safe);
    s->safe_us = (double)(eha_rt_now_ns() - t) / 1e3;
    s->safe_status = st;
    s->safe_confirmed = st == EHA_IO_OK || st == EHA_IO_HELD;
    const char *by = st == EHA_IO_HELD   ? EHA_IO_CONFIRMS_HELD
                     : loop->io.confirms ? loop->io.confirms
                                         : "driver";
    snprintf(s->confirmed_by, sizeof(s->confirmed_by), "%s", s->safe_confirmed ? by : "");
    if (!s->safe_confirmed) { /* its own message: the fault's (io_error) is kept */
        const char *e = loop->io.error(loop->io.self);
        snprintf(s->safe_error, sizeof(s->safe_error), "%s",
                 e && e[0] ? e : "the driver did not confirm the safe command");
    }
    s->u_last = u_safe;
    push_record(loop, k_next, NAN, u_safe, u_safe, EHA_RT_LOG_SAFE + st, NAN, NAN, s->safe_us);
}

const char *eha_io_confirms_words(const char *confirms)
{
    static const char *const words[][2] = {
        { EHA_IO_CONFIRMS_ACK, "acknowledged by the HIL server" },
        { EHA_IO_CONFIRMS_HELD, "held by the HIL server's own watchdog" },
        { EHA_IO_CONFIRMS_PLANT, "taken by the in-process plant" },
        { EHA_IO_CONFIRMS_WRITE,
          "written to the DAQ card (its driver reported success; nothing reads the valve back)" },
    };
    for (size_t i = 0; confirms && i < sizeof(words) / sizeof(words[0]); ++i) {
        if (strcmp(confirms, words[i][0]) == 0) {
            return words[i][1];
        }
    }
    return "accepted by the driver (it says no more)";
}

/* Faults a reading or the command tripped, and an e-stop: no ramp, it would go on driving the
 * piston the way that tripped them. */
static int steps_straight(int cause)
{
    return cause == EHA_FAULT_STROKE || cause == EHA_FAULT_RANGE || cause == EHA_FAULT_RATE ||
           cause == EHA_FAULT_FROZEN || cause == EHA_FAULT_NONFINITE || cause == EHA_FAULT_ESTOP;
}

/* Touch the stack the loop will use, so that no sample pays a page fault for it (a locked
 * process has it resident from here on). */
#define STACK_PREFAULT (64 * 1024)
static void prefault_stack(void)
{
    volatile unsigned char buf[STACK_PREFAULT];
    for (size_t i = 0; i < sizeof(buf); i += 1024) {
        buf[i] = 0;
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
    prefault_stack();
    const int lat_fd = eha_rt_cpu_latency_hold();
    s->sched.cpu_latency = lat_fd >= 0;
    double y_rest = NAN;
    if (io.open(io.self, ref[0], &y_rest) != EHA_IO_OK) {
        copy_io_error(loop);
        io.close(io.self);
        eha_rt_cpu_latency_release(lat_fd);
        s->stop = EHA_STOP_OPEN;
        return s->stop;
    }
    if (!(fabs(y_rest - ref[0]) <= c->start_tolerance)) {
        snprintf(s->io_error, sizeof(s->io_error),
                 "the plant is at %.6g mm, the reference starts at %.6g mm (tolerance %g mm)",
                 y_rest, ref[0], c->start_tolerance);
        io.safe(io.self, c->u_safe);
        io.close(io.self);
        eha_rt_cpu_latency_release(lat_fd);
        s->stop = EHA_STOP_OPEN;
        return s->stop;
    }
    /* Reset as the batch runner does: at rest at the reference's start. */
    eha_controller_reset(ctl, ref[0], ref[0]);
    eha_plausibility_reset(&loop->plaus, ref[0]);
    eha_frozen_reset(&loop->frozen, ref[0]);

    const int64_t ts_ns = (int64_t)llround(c->ts * 1e9);
    const int64_t rt_ns = (int64_t)llround(c->read_timeout * 1e9);
    const int64_t stall_ns = (int64_t)llround(eha_rt_stall_limit(c) * 1e9);
    const double ramp_time = c->safe_ramp_time > 0.0 ? c->safe_ramp_time : EHA_RT_RAMP_TIME_MAX;
    const uint64_t ramp_max = (uint64_t)ceil(ramp_time / c->ts - 1e-9);
    const uint64_t preview = (uint64_t)ctl->ff.preview;
    const double y_min = ctl->safety.y_min, y_max = ctl->safety.y_max;
    int safe = 0;
    int ramping = 0, stops_at_safe = 0;
    double ramp_step = 0.0;
    uint64_t ramp_left = 0;
    int misses = 0;
    double u_last = ctl->u, y_last = ref[0];
    const int64_t t0 = eha_rt_now_ns();

    uint64_t k = 0;
    for (;; ++k) {
        if (!safe && k >= n) {
            s->stop = EHA_STOP_END;
            safe = 1;
            if (c->safe_ramp <= 0.0 || u_last == c->u_safe) {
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
        where_t at = { k, late_us, misses };
        int cut_signal = 0, cut_check = 0; /* the ramp steps straight to u_safe */
        if (!safe && LOAD(&loop->estop_request)) {
            latch(loop, EHA_FAULT_ESTOP, &at, NAN, &safe);
        } else if (!safe && LOAD(&loop->stop_request)) {
            s->stop = EHA_STOP_REQUEST;
            safe = 1;
        } else if (!safe && !io.paced && wake - deadline > stall_ns) {
            latch(loop, EHA_FAULT_STALL, &at, NAN, &safe); /* the loop itself, not the link */
        } else if (ramping &&
                   (LOAD(&loop->stop_request) > stops_at_safe || LOAD(&loop->estop_request))) {
            cut_signal = 1; /* a second signal: no more ramp */
            if (LOAD(&loop->estop_request)) {
                latch(loop, EHA_FAULT_ESTOP, &at, NAN, &safe);
            }
        }

        double y = NAN;
        int io_st = io.read(io.self, k, deadline + rt_ns, &y);
        if (io_st == EHA_IO_TIMEOUT && wake - deadline > rt_ns) {
            io_st = EHA_IO_SKIPPED; /* the loop woke after the read's deadline: its own lateness */
        }
        const int64_t t_read = eha_rt_now_ns();
        double y_use = y_last;
        const int was_safe = safe;
        if (io_st == EHA_IO_OK) {
            const int cause = eha_plausibility_step(&loop->plaus, y);
            if (cause == EHA_PLAUS_RANGE) {
                latch(loop, EHA_FAULT_RANGE, &at, y, &safe);
            } else if (cause == EHA_PLAUS_RATE) {
                latch(loop, EHA_FAULT_RATE, &at, y, &safe);
            } else if (was_safe && !(y >= y_min && y <= y_max)) {
                latch(loop, EHA_FAULT_STROKE, &at, y, &safe); /* the guard holds in the ramp */
            } else if (!was_safe && eha_frozen_step(&loop->frozen, y, u_last)) {
                latch(loop, EHA_FAULT_FROZEN, &at, y, &safe);
            } else {
                misses = 0;
                y_use = y_last = y;
            }
            cut_check = was_safe && (cause || !(y >= y_min && y <= y_max));
        } else if (io_st == EHA_IO_TIMEOUT || io_st == EHA_IO_STALE) {
            s->lost += io_st == EHA_IO_TIMEOUT;
            s->stale += io_st == EHA_IO_STALE;
            eha_plausibility_skip(&loop->plaus);
            at.misses = ++misses;
            if (misses > c->watchdog) {
                latch(loop, EHA_FAULT_WATCHDOG, &at, NAN, &safe);
                cut_check = was_safe;
            } else {
                y_use = predicted_output(ctl, y_last);
                s->predicted++;
            }
        } else if (io_st == EHA_IO_SKIPPED) {
            s->skipped++;
            eha_plausibility_skip(&loop->plaus);
            y_use = predicted_output(ctl, y_last);
            s->predicted++;
        } else if (io_st == EHA_IO_ESTOP) {
            latch(loop, EHA_FAULT_ESTOP, &at, NAN, &safe);
            cut_signal = was_safe;
        } else {
            copy_io_error(loop);
            latch(loop, EHA_FAULT_IO, &at, NAN, &safe);
            cut_check = was_safe;
        }

        double u = u_last, u_raw = u_last, compute_us = 0.0;
        if (!safe) {
            const uint64_t ka = k + preview < n ? k + preview : n - 1;
            const int64_t tc = eha_rt_now_ns();
            u = eha_controller_step(ctl, y_use, ref[ka]);
            compute_us = (double)(eha_rt_now_ns() - tc) / 1e3;
            u_raw = ctl->u_raw;
            if (ctl->safety.fault) {
                latch(loop, EHA_FAULT_STROKE, &at, y_use, &safe);
            } else if (!isfinite(u)) {
                latch(loop, EHA_FAULT_NONFINITE, &at, y_use, &safe);
            }
        }
        if (safe) {
            if (!ramping) {
                /* Entering the safe state: a ramp at its rate, but never longer than ramp_time. */
                ramping = 1;
                stops_at_safe = LOAD(&loop->stop_request);
                const double d = fabs(c->u_safe - u_last);
                ramp_step = c->safe_ramp * c->ts;
                if (ramp_step > 0.0 && d / ramp_step > (double)ramp_max) {
                    ramp_step = d / (double)ramp_max; /* sped up to arrive within ramp_time */
                    s->ramp_end = EHA_RAMP_TIME;
                }
                ramp_left = ramp_max;
                /* the checks of the ramp judge the readings from here on */
                eha_plausibility_reset(&loop->plaus, y_last);
                if (steps_straight(s->fault.cause) && ramp_step > 0.0 && d > 0.0) {
                    s->ramp_end = EHA_RAMP_FAULT;
                    ramp_step = 0.0; /* straight to u_safe, now */
                }
            }
            const double d = c->u_safe - u_last;
            if (cut_signal || cut_check) {
                s->ramp_end = cut_signal ? EHA_RAMP_SIGNAL : EHA_RAMP_CHECK;
                u = c->u_safe;
            } else if (ramp_step > 0.0 && fabs(d) > ramp_step && ramp_left > 1) {
                u = u_last + (d > 0 ? ramp_step : -ramp_step);
                ramp_left--;
            } else {
                u = c->u_safe;
            }
            u = isfinite(u) ? u : c->u_safe;
            s->ramp_samples += was_safe;
        }
        const int64_t tw = eha_rt_now_ns();
        if (io.write(io.self, k, u) != EHA_IO_OK && !safe) {
            copy_io_error(loop);
            latch(loop, EHA_FAULT_IO, &at, NAN, &safe);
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
        push_record(loop, k, y, u, safe ? u : u_raw, io_st, late_us, compute_us, io_us);
        STORE(&loop->progress, s->samples);
        if (safe && u == c->u_safe) {
            ++k;
            break;
        }
    }
    /* Every way out writes the safe command through the driver, confirms it, then closes. */
    final_safe(loop, k);
    io.close(io.self);
    eha_rt_cpu_latency_release(lat_fd);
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
