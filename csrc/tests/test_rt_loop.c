/* The real-time executor with the in-process driver: same numbers as the batch
 * runner, and every fault path ends in the safe command.  Short runs at 1 ms:
 * timing is never asserted, only behaviour. */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "check.h"
#include "eha/plant/linear.h"
#include "eha/rt/io_sim.h"
#include "eha/rt/loop.h"
#include "eha/run/runner.h"

#define N 300

static const double PHI[9] = { 1.887, -1.056, 0.1695, 1, 0, 0, 0, 1, 0 };
static const double GAM[3] = { 1, 0, 0 };
static const double PSI[3] = { -0.03093, 0.3836, -0.2738 };

static void pid_config(eha_controller_config_t *c)
{
    memset(c, 0, sizeof(*c));
    c->kind = EHA_CTRL_PID;
    c->kp = 1.8;
    c->ki = 0.03;
    c->kd = 0.16;
    c->ff_nb = c->ff_na = 1;
    c->ff_b[0] = c->ff_a[0] = 1.0;
    c->u_min = -10;
    c->u_max = 10;
    c->y_min = -INFINITY;
    c->y_max = INFINITY;
}

static void rt_config(eha_rt_config_t *c)
{
    eha_rt_config_default(c); /* then what these tests need: no frozen check, normal scheduling */
    c->frozen_time = 0.0;
    c->priority = 0;
    c->lock_memory = 0;
    c->ts = 0.001;
    c->read_timeout = 0.0005;
    c->watchdog = 3;
    c->y_lo = -10;
    c->y_hi = 310;
    c->rate_max = 1e4; /* mm/s: 10 mm per 1 ms sample */
    c->u_safe = 0.0;
    c->start_tolerance = 1.0;
    c->stall_limit = 1.0; /* the in-process plant waits for the loop: a loaded machine's stall is
                             not what these tests are about (test_stall_is_the_loops_fault) */
}

static void plant_reset(void *self, double y0)
{
    /* At rest at y0 on eq. (10): x = x_eq y0 with x_eq = 1/psi_sum (canonical form). */
    eha_plant_linear_t *p = self;
    const double g = y0 / (PSI[0] + PSI[1] + PSI[2]);
    const double x0[3] = { g, g, g };
    eha_plant_linear_reset(p, x0);
}

static void make_ref(double *ref, double from, double to)
{
    for (int k = 0; k < N; ++k) {
        ref[k] = k < 20 ? from : to;
    }
}

typedef struct {
    long k;
    double y, u;
    int fault, io;
} row_t;

static int read_log(const char *path, row_t *rows, int max)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        return -1;
    }
    char line[512];
    int n = 0;
    if (!fgets(line, sizeof(line), f)) {
        fclose(f);
        return -1;
    }
    while (n < max && fgets(line, sizeof(line), f)) {
        double t, r, y, u, uraw;
        long k;
        int fault, io;
        if (sscanf(line, "%ld,%lf,%lf,%lf,%lf,%lf,%d,%d", &k, &t, &r, &y, &u, &uraw, &fault, &io) ==
            8) {
            rows[n].k = k;
            rows[n].y = y;
            rows[n].u = u;
            rows[n].fault = fault;
            rows[n].io = io;
            ++n;
        }
    }
    fclose(f);
    return n;
}

typedef struct {
    eha_plant_linear_t plant;
    eha_controller_t ctl;
    eha_io_sim_t sim;
    eha_io_inject_t inj;
    eha_rt_log_t log;
    eha_rt_loop_t loop;
    double ref[N];
    row_t rows[N + 400];
    int nrows;
} rig_t;

static int run_rig(rig_t *g, const eha_controller_config_t *cc, const eha_rt_config_t *rc,
                   int64_t freeze_at, int64_t glitch_at, double glitch)
{
    CHECK(eha_plant_linear_init(&g->plant, 3, PHI, GAM, PSI, -10, 10, 0, 0.02, 0, 7) == EHA_OK);
    CHECK(eha_controller_init(&g->ctl, cc) == EHA_OK);
    CHECK(eha_io_sim_init(&g->sim, eha_plant_linear_interface(&g->plant), plant_reset) == EHA_OK);
    eha_io_inject_init(&g->inj, eha_io_sim_interface(&g->sim), freeze_at, glitch_at, glitch);
    const char *path = "test_rt_loop_log.csv";
    CHECK(eha_rt_log_open(&g->log, path, 1024, 0.05) == EHA_OK);
    CHECK(eha_rt_init(&g->loop, rc, &g->ctl, eha_io_inject_interface(&g->inj), g->ref, N,
                      &g->log) == EHA_OK);
    const int stop = eha_rt_run(&g->loop);
    CHECK(eha_rt_log_close(&g->log) == 0);
    g->nrows = read_log(path, g->rows, N + 400);
    remove(path);
    return stop;
}

static rig_t G; /* large */

static void test_equals_batch(void)
{
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc);
    make_ref(G.ref, 40, 45);
    CHECK(run_rig(&G, &cc, &rc, -1, -1, 0) == EHA_STOP_END);
    CHECK(G.loop.stats.fault.cause == EHA_FAULT_NONE);
    if (G.loop.stats.fault.cause) {
        fprintf(stderr, "fault %s at %llu y %g\n", eha_rt_fault_name(G.loop.stats.fault.cause),
                (unsigned long long)G.loop.stats.fault.sample, G.loop.stats.fault.y);
    }
    /* a ring of 1 s and a writer every 50 ms: nothing dropped; the last row is the safe write */
    CHECK(G.nrows == N + 1);
    if (G.nrows == N + 1) {
        CHECK(G.rows[N].k == N && isnan(G.rows[N].y) && G.rows[N].u == 0.0);
        CHECK(G.rows[N].io == EHA_RT_LOG_SAFE + EHA_IO_OK);
    }
    CHECK(G.loop.stats.safe_confirmed == 1);
    CHECK(strcmp(G.loop.stats.confirmed_by, EHA_IO_CONFIRMS_PLANT) == 0); /* what it means */
    CHECK(G.loop.stats.log_dropped == 0);
    /* The batch runner on fresh instances: the same numbers, bit for bit. */
    eha_plant_linear_t p;
    eha_controller_t c;
    CHECK(eha_plant_linear_init(&p, 3, PHI, GAM, PSI, -10, 10, 0, 0.02, 0, 7) == EHA_OK);
    plant_reset(&p, G.ref[0]);
    CHECK(eha_controller_init(&c, &cc) == EHA_OK);
    eha_controller_reset(&c, G.ref[0], G.ref[0]);
    static double y[N], u[N];
    eha_log_t lg = { y, NULL, u, NULL, NULL, NULL, NULL };
    const eha_plant_t pi = eha_plant_linear_interface(&p);
    CHECK(eha_run(&c, &pi, G.ref, N, &lg) == EHA_OK);
    int same = 1;
    for (int k = 0; k < N && k < G.nrows; ++k) {
        same &= G.rows[k].k == k && G.rows[k].y == y[k] && G.rows[k].u == u[k];
    }
    CHECK(same);
    CHECK(G.loop.stats.samples == N);
    CHECK(eha_rt_lateness_percentile(&G.loop, 50) >= 0.0);
    CHECK(eha_rt_lateness_percentile(&G.loop, 99) >= eha_rt_lateness_percentile(&G.loop, 50));
}

static void expect_fault(int freeze_at, int glitch_at, double glitch, int cause, int at)
{
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc);
    rc.frozen_time = 0.05;
    rc.frozen_tol = 0.001;
    rc.frozen_u = 0.5;
    make_ref(G.ref, 40, 45);
    CHECK(run_rig(&G, &cc, &rc, freeze_at, glitch_at, glitch) == EHA_STOP_FAULT);
    CHECK(G.loop.stats.fault.cause == cause);
    if (at >= 0) {
        CHECK((int)G.loop.stats.fault.sample == at);
    }
    /* Everything up to the fault is in the log; the fault sample already has the safe command. */
    const int kf = (int)G.loop.stats.fault.sample;
    CHECK(G.nrows == kf + 2);
    if (G.nrows == kf + 2) {
        CHECK(G.rows[kf].fault == cause && G.rows[kf].u == 0.0);
        CHECK(kf == 0 || G.rows[kf - 1].fault == 0);
        CHECK(G.rows[kf + 1].io == EHA_RT_LOG_SAFE && G.rows[kf + 1].u == 0.0);
    }
    CHECK(G.loop.stats.u_last == 0.0);
    CHECK(G.sim.u_held == 0.0); /* safe() reached the plant */
}

static void test_faults(void)
{
    expect_fault(-1, 100, 1e300, EHA_FAULT_RANGE, 100); /* the glitch of the issue */
    expect_fault(-1, 100, 50.0, EHA_FAULT_RATE, 100);   /* 50 mm in 1 ms: 50 m/s */
    expect_fault(-1, 100, NAN, EHA_FAULT_RANGE, 100);
    expect_fault(10, -1, 0.0, EHA_FAULT_FROZEN, -1); /* stuck at 40 mm, reference at 45 */
    CHECK(G.loop.stats.fault.sample >= 10 + 50 && G.loop.stats.fault.sample <= 10 + 60);

    /* Stroke guard of the controller's safety block: y_max 42 mm, reference to 45. */
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    cc.y_min = 5;
    cc.y_max = 42;
    rt_config(&rc);
    make_ref(G.ref, 40, 45);
    CHECK(run_rig(&G, &cc, &rc, -1, -1, 0) == EHA_STOP_FAULT);
    CHECK(G.loop.stats.fault.cause == EHA_FAULT_STROKE);
    CHECK(G.nrows > 1 && G.rows[G.nrows - 2].u == 0.0 && G.rows[G.nrows - 2].y > 42.0);
}

/* A slow ramp is for the ways out the loop can trust.  A stroke guard or a reading that
 * tripped steps straight to null at that very sample: a ramp from the last command would go
 * on driving the piston the way that tripped it (and undo the guard's own null). */
static void test_tripped_faults_step_straight(void)
{
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    cc.y_min = 5;
    cc.y_max = 42;
    rt_config(&rc);
    rc.safe_ramp = 1e-3; /* the 2 s limit: 2000 samples */
    make_ref(G.ref, 40, 45);
    CHECK(run_rig(&G, &cc, &rc, -1, -1, 0) == EHA_STOP_FAULT);
    CHECK(G.loop.stats.fault.cause == EHA_FAULT_STROKE);
    int kf = (int)G.loop.stats.fault.sample;
    CHECK(G.nrows == kf + 2 && G.rows[kf].u == 0.0 && G.rows[kf - 1].u != 0.0);
    CHECK(G.loop.stats.ramp_end == EHA_RAMP_FAULT && G.loop.stats.ramp_samples == 0);

    pid_config(&cc);
    rt_config(&rc);
    rc.safe_ramp = 1e-3;
    CHECK(run_rig(&G, &cc, &rc, -1, 100, 1e300) == EHA_STOP_FAULT);
    kf = (int)G.loop.stats.fault.sample;
    CHECK(G.loop.stats.fault.cause == EHA_FAULT_RANGE && kf == 100);
    CHECK(G.nrows == kf + 2 && G.rows[kf].u == 0.0 && G.rows[kf - 1].u != 0.0);
    CHECK(G.loop.stats.ramp_end == EHA_RAMP_FAULT);
}

static void test_safe_ramp(void)
{
    /* A reference still moving at 1 mm per sample when it ends: the command is far
     * from null.  A 250 V/s ramp steps 0.25 V per 1 ms sample down to u_safe. */
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc);
    rc.safe_ramp = 250.0;
    rc.rate_max = 1e4;
    for (int k = 0; k < N; ++k) {
        G.ref[k] = 10.0 + 0.8 * k;
    }
    CHECK(run_rig(&G, &cc, &rc, -1, -1, 0) == EHA_STOP_END);
    CHECK(G.nrows > N + 1);
    double u_end = G.rows[N - 1].u;
    CHECK(fabs(u_end) > 1.0);
    int ramp_ok = 1;
    for (int k = N; k < G.nrows; ++k) {
        ramp_ok &= fabs(G.rows[k].u - G.rows[k - 1].u) <= 0.25 + 1e-12;
    }
    CHECK(ramp_ok);
    CHECK(G.rows[G.nrows - 1].u == 0.0);
    CHECK(G.nrows - 1 - N == (int)ceil(fabs(u_end) / 0.25 - 1e-9));
    CHECK(G.loop.stats.ramp_end == EHA_RAMP_NONE);
}

/* A ramp too slow to arrive within its time limit is sped up to arrive on time. */
static void test_safe_ramp_is_bounded(void)
{
    const double rates[] = { 1e-3, 1e-300 };
    for (int i = 0; i < 2; ++i) {
        eha_controller_config_t cc;
        eha_rt_config_t rc;
        pid_config(&cc);
        rt_config(&rc);
        rc.safe_ramp = rates[i];
        rc.safe_ramp_time = 0.05; /* 50 samples of 1 ms */
        for (int k = 0; k < N; ++k) {
            G.ref[k] = 10.0 + 0.8 * k;
        }
        CHECK(run_rig(&G, &cc, &rc, -1, -1, 0) == EHA_STOP_END);
        CHECK(fabs(G.rows[N - 1].u) > 1.0);
        CHECK(G.nrows - 1 - N <= 50);
        CHECK(G.rows[G.nrows - 1].u == 0.0 && G.rows[G.nrows - 2].u == 0.0);
        CHECK(G.loop.stats.ramp_end == EHA_RAMP_TIME);
        CHECK(G.loop.stats.ramp_samples <= 50);
    }
    eha_rt_config_t rc;
    rt_config(&rc);
    rc.safe_ramp = 1.0;
    rc.safe_ramp_time = 2.5; /* beyond EHA_RT_RAMP_TIME_MAX */
    eha_controller_config_t cc;
    pid_config(&cc);
    CHECK(eha_controller_init(&G.ctl, &cc) == EHA_OK);
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, eha_io_sim_interface(&G.sim), G.ref, N, NULL) ==
          EHA_ERR_VALUE);
}

/* The checks go on during the ramp: a reading out of range steps straight to null. */
static void test_checks_during_the_ramp(void)
{
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc);
    rc.safe_ramp = 1e-3; /* the 2 s limit: 2000 samples */
    for (int k = 0; k < N; ++k) {
        G.ref[k] = 10.0 + 0.8 * k;
    }
    CHECK(run_rig(&G, &cc, &rc, -1, N + 20, 1e300) == EHA_STOP_FAULT);
    CHECK(G.loop.stats.fault.cause == EHA_FAULT_RANGE && G.loop.stats.fault.sample == N + 20);
    CHECK(G.loop.stats.ramp_end == EHA_RAMP_CHECK);
    CHECK(G.nrows == N + 22 && G.rows[N + 20].u == 0.0);
    CHECK(G.rows[N + 19].u != 0.0); /* it was still ramping */
}

static void *second_signal(void *arg)
{
    eha_rt_loop_t *loop = arg;
    for (int i = 0; i < 100000 && eha_rt_progress(loop) < 50; ++i) {
        struct timespec ts = { 0, 200000 };
        nanosleep(&ts, NULL);
    }
    eha_rt_request_stop(loop); /* the first: the ramp starts */
    for (int i = 0; i < 100000 && eha_rt_progress(loop) < 70; ++i) {
        struct timespec ts = { 0, 200000 };
        nanosleep(&ts, NULL);
    }
    eha_rt_request_stop(loop); /* the second: straight to null */
    return NULL;
}

static void test_second_signal_goes_to_null(void)
{
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc);
    rc.safe_ramp = 1e-3;
    for (int k = 0; k < N; ++k) {
        G.ref[k] = 10.0 + 0.8 * k;
    }
    CHECK(eha_plant_linear_init(&G.plant, 3, PHI, GAM, PSI, -10, 10, 0, 0.0, 0, 7) == EHA_OK);
    CHECK(eha_controller_init(&G.ctl, &cc) == EHA_OK);
    CHECK(eha_io_sim_init(&G.sim, eha_plant_linear_interface(&G.plant), plant_reset) == EHA_OK);
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, eha_io_sim_interface(&G.sim), G.ref, N, NULL) ==
          EHA_OK);
    pthread_t th;
    CHECK(pthread_create(&th, NULL, second_signal, &G.loop) == 0);
    CHECK(eha_rt_run(&G.loop) == EHA_STOP_REQUEST);
    pthread_join(th, NULL);
    CHECK(G.loop.stats.ramp_end == EHA_RAMP_SIGNAL);
    CHECK(G.loop.stats.ramp_samples >= 1 && G.loop.stats.ramp_samples < 1000);
    CHECK(G.sim.u_held == 0.0 && G.loop.stats.safe_confirmed);
}

static void *stopper(void *arg)
{
    eha_rt_loop_t *loop = arg;
    for (int i = 0; i < 100000 && eha_rt_progress(loop) < 50; ++i) {
        struct timespec ts = { 0, 200000 };
        nanosleep(&ts, NULL);
    }
    eha_rt_request_stop(loop);
    return NULL;
}

static void test_stop_request(void)
{
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc);
    make_ref(G.ref, 40, 41);
    CHECK(eha_plant_linear_init(&G.plant, 3, PHI, GAM, PSI, -10, 10, 0, 0.0, 0, 7) == EHA_OK);
    CHECK(eha_controller_init(&G.ctl, &cc) == EHA_OK);
    CHECK(eha_io_sim_init(&G.sim, eha_plant_linear_interface(&G.plant), plant_reset) == EHA_OK);
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, eha_io_sim_interface(&G.sim), G.ref, N, NULL) ==
          EHA_OK);
    pthread_t th;
    CHECK(pthread_create(&th, NULL, stopper, &G.loop) == 0);
    CHECK(eha_rt_run(&G.loop) == EHA_STOP_REQUEST);
    pthread_join(th, NULL);
    CHECK(G.loop.stats.fault.cause == EHA_FAULT_NONE);
    CHECK(G.loop.stats.samples >= 50 && G.loop.stats.samples < N);
    CHECK(G.sim.u_held == 0.0);
}

/* A driver that stalls once in write: the loop must count the samples it then starts late. */
typedef struct {
    eha_io_t inner;
    uint64_t stall_at;
} stall_io_t;

static int stall_open(void *self, double y0, double *y)
{
    stall_io_t *s = self;
    return s->inner.open(s->inner.self, y0, y);
}
static int stall_read(void *self, uint64_t k, int64_t deadline_ns, double *y)
{
    stall_io_t *s = self;
    return s->inner.read(s->inner.self, k, deadline_ns, y);
}
static int stall_write(void *self, uint64_t k, double u)
{
    stall_io_t *s = self;
    if (k == s->stall_at) {
        struct timespec ts = { 0, 3500000 }; /* 3.5 periods */
        nanosleep(&ts, NULL);
    }
    return s->inner.write(s->inner.self, k, u);
}
static int stall_safe(void *self, double u)
{
    stall_io_t *s = self;
    return s->inner.safe(s->inner.self, u);
}
static void stall_close(void *self)
{
    stall_io_t *s = self;
    s->inner.close(s->inner.self);
}
static const char *stall_error(void *self)
{
    stall_io_t *s = self;
    return s->inner.error(s->inner.self);
}

static void test_overruns_are_counted_live(void)
{
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc);
    rc.watchdog = 10;
    make_ref(G.ref, 40, 45);
    CHECK(eha_plant_linear_init(&G.plant, 3, PHI, GAM, PSI, -10, 10, 0, 0.02, 0, 7) == EHA_OK);
    CHECK(eha_controller_init(&G.ctl, &cc) == EHA_OK);
    CHECK(eha_io_sim_init(&G.sim, eha_plant_linear_interface(&G.plant), plant_reset) == EHA_OK);
    stall_io_t st = { eha_io_sim_interface(&G.sim), 20 };
    /* not paced: it stands for a real plant, whose valve holds its command while the loop stalls */
    const eha_io_t io = { &st,        stall_open,  stall_read,  stall_write,
                          stall_safe, stall_close, stall_error, EHA_IO_CONFIRMS_PLANT,
                          0 };
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, io, G.ref, 60, NULL) == EHA_OK);
    CHECK(eha_rt_overruns(&G.loop) == 0);
    eha_rt_run(&G.loop);
    /* woken 2.5 and 1.5 periods late after the stall: at least two overruns, and the live
     * counter ends equal to the statistics */
    CHECK(G.loop.stats.overruns >= 2);
    CHECK(eha_rt_overruns(&G.loop) == G.loop.stats.overruns);
    CHECK(eha_rt_progress(&G.loop) == G.loop.stats.samples);
}

/* A wake-up later than stall_limit is the loop's own fault, with its lateness; not the link's. */
/* A run's lateness against the probe's before it: flagged beyond 1.5x, never below the floor,
 * not judged without both figures. */
static void test_latency_check(void)
{
    char msg[400];
    CHECK(eha_rt_latency_check(200.0, 300.0, msg, sizeof(msg)) == 0 && msg[0] == '\0');
    CHECK(eha_rt_latency_check(200.0, 301.0, msg, sizeof(msg)) == 1);
    CHECK(strstr(msg, "p99 was 301 us, 1.5x the 200 us measured before the start") != NULL);
    /* 20 us before, 140 us during: within 1.5x the 100 us floor (timer jitter) */
    CHECK(eha_rt_latency_check(20.0, 140.0, msg, sizeof(msg)) == 0);
    CHECK(eha_rt_latency_check(20.0, 600.0, msg, sizeof(msg)) == 1);
    CHECK(strstr(msg, "6.0x the 100 us floor (measured before the start: 20 us)") != NULL);
    CHECK(eha_rt_latency_check(NAN, 600.0, msg, sizeof(msg)) == -1 && strstr(msg, "probe") != NULL);
    CHECK(eha_rt_latency_check(100.0, -1.0, msg, sizeof(msg)) == -1 &&
          strstr(msg, "run's") != NULL);
    CHECK(eha_rt_latency_check(100.0, INFINITY, NULL, 0) == -1);
}

/* What each driver's confirmation is evidence of, in words: a card's write is not the valve. */
static void test_confirmation_words(void)
{
    CHECK(strcmp(eha_io_confirms_words(EHA_IO_CONFIRMS_ACK), "acknowledged by the HIL server") ==
          0);
    CHECK(strstr(eha_io_confirms_words(EHA_IO_CONFIRMS_WRITE), "nothing reads the valve back"));
    CHECK(strstr(eha_io_confirms_words(EHA_IO_CONFIRMS_WRITE), "confirm") == NULL);
    CHECK(strstr(eha_io_confirms_words(EHA_IO_CONFIRMS_HELD), "watchdog") != NULL);
    CHECK(strstr(eha_io_confirms_words(EHA_IO_CONFIRMS_PLANT), "in-process plant") != NULL);
    CHECK(strstr(eha_io_confirms_words(NULL), "driver") != NULL);
    CHECK(strstr(eha_io_confirms_words("unknown"), "driver") != NULL);
}

static void test_stall_is_the_loops_fault(void)
{
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc);
    rc.stall_limit = 0.002; /* the write of sample 20 stalls 3.5 ms: sample 21 wakes 2.5 ms late */
    make_ref(G.ref, 40, 45);
    CHECK(eha_plant_linear_init(&G.plant, 3, PHI, GAM, PSI, -10, 10, 0, 0.02, 0, 7) == EHA_OK);
    CHECK(eha_controller_init(&G.ctl, &cc) == EHA_OK);
    CHECK(eha_io_sim_init(&G.sim, eha_plant_linear_interface(&G.plant), plant_reset) == EHA_OK);
    stall_io_t st = { eha_io_sim_interface(&G.sim), 20 };
    /* not paced: it stands for a real plant, whose valve holds its command while the loop stalls */
    const eha_io_t io = { &st,        stall_open,  stall_read,  stall_write,
                          stall_safe, stall_close, stall_error, EHA_IO_CONFIRMS_PLANT,
                          0 };
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, io, G.ref, 60, NULL) == EHA_OK);
    CHECK(eha_rt_run(&G.loop) == EHA_STOP_FAULT);
    CHECK(G.loop.stats.fault.cause == EHA_FAULT_STALL);
    /* at sample 21 at the latest (a loaded machine may stall the loop even earlier) */
    CHECK(G.loop.stats.fault.sample <= 22 && G.loop.stats.fault.lateness_us > 2000.0);
    CHECK(G.loop.stats.fault.misses == 0);
    CHECK(strcmp(eha_rt_fault_name(EHA_FAULT_STALL), "stall") == 0);
    /* a plant that waits for the loop (paced, as the in-process one): the same stall is no fault */
    const eha_io_t paced = { &st,        stall_open,  stall_read,  stall_write,
                             stall_safe, stall_close, stall_error, EHA_IO_CONFIRMS_PLANT,
                             1 };
    st.stall_at = 20;
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, paced, G.ref, 60, NULL) == EHA_OK);
    CHECK(eha_rt_run(&G.loop) == EHA_STOP_END && G.loop.stats.fault.cause == EHA_FAULT_NONE);
}

static void test_bad_settings(void)
{
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    CHECK(eha_controller_init(&G.ctl, &cc) == EHA_OK);
    CHECK(eha_plant_linear_init(&G.plant, 3, PHI, GAM, PSI, -10, 10, 0, 0.0, 0, 7) == EHA_OK);
    CHECK(eha_io_sim_init(&G.sim, eha_plant_linear_interface(&G.plant), plant_reset) == EHA_OK);
    const eha_io_t io = eha_io_sim_interface(&G.sim);
    make_ref(G.ref, 40, 41);
    rt_config(&rc);
    rc.read_timeout = rc.ts; /* the read must be due inside the sample */
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, io, G.ref, N, NULL) == EHA_ERR_VALUE);
    rt_config(&rc);
    rc.u_safe = 11; /* outside the command range */
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, io, G.ref, N, NULL) == EHA_ERR_VALUE);
    rt_config(&rc);
    rc.y_lo = NAN;
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, io, G.ref, N, NULL) == EHA_ERR_VALUE);
    rt_config(&rc);
    G.ref[3] = INFINITY;
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, io, G.ref, N, NULL) == EHA_ERR_VALUE);
    make_ref(G.ref, 40, 41);
    /* A plant that is not where the reference starts is refused before the first sample. */
    rc.start_tolerance = 0.5;
    CHECK(eha_rt_init(&G.loop, &rc, &G.ctl, io, G.ref, N, NULL) == EHA_OK);
    G.sim.reset = NULL;
    plant_reset(&G.plant, 100.0);
    CHECK(eha_rt_run(&G.loop) == EHA_STOP_OPEN);
    CHECK(strstr(G.loop.stats.io_error, "reference starts") != NULL);
    CHECK(G.loop.stats.samples == 0);
}

static void test_blocks(void)
{
    eha_plausibility_t pl;
    CHECK(eha_plausibility_init(&pl, 0, 300, 1000, 0.005) == EHA_OK); /* 5 mm per sample */
    eha_plausibility_reset(&pl, 50);
    CHECK(eha_plausibility_step(&pl, 54.9) == 0);
    eha_plausibility_skip(&pl); /* two samples since the last reading: 10 mm allowed */
    CHECK(eha_plausibility_step(&pl, 64.0) == 0);
    CHECK(eha_plausibility_step(&pl, 70.0) == EHA_PLAUS_RATE);
    CHECK(eha_plausibility_step(&pl, 64.0) == EHA_PLAUS_RATE); /* latched */
    eha_plausibility_reset(&pl, 50);
    CHECK(eha_plausibility_step(&pl, 301) == EHA_PLAUS_RANGE);
    eha_plausibility_reset(&pl, 50);
    CHECK(eha_plausibility_step(&pl, NAN) == EHA_PLAUS_RANGE);
    CHECK(eha_plausibility_init(&pl, 1, 0, 1000, 0.005) == EHA_ERR_VALUE);
    CHECK(eha_plausibility_init(&pl, 0, 1, 0, 0.005) == EHA_ERR_VALUE);
    CHECK(eha_plausibility_init(&pl, 0, 1, INFINITY, 0.005) == EHA_OK);

    eha_frozen_t fz;
    CHECK(eha_frozen_init(&fz, 4, 0.01, 1.0) == EHA_OK);
    eha_frozen_reset(&fz, 10);
    /* valve open (2 V) but the reading stays: fault after 4 samples */
    CHECK(eha_frozen_step(&fz, 10, 2) == 0);
    CHECK(eha_frozen_step(&fz, 10, 2) == 0);
    CHECK(eha_frozen_step(&fz, 10, 2) == 0);
    CHECK(eha_frozen_step(&fz, 10, 2) == 1);
    eha_frozen_reset(&fz, 10);
    /* at rest with switching +-1.5 V about null: mean 0, no fault */
    int any = 0;
    for (int k = 0; k < 40; ++k) {
        any |= eha_frozen_step(&fz, 10, k % 2 ? 1.5 : -1.5);
    }
    CHECK(!any);
    /* moving: no fault */
    eha_frozen_reset(&fz, 10);
    for (int k = 0; k < 40; ++k) {
        any |= eha_frozen_step(&fz, 10 + 0.1 * k, 2);
    }
    CHECK(!any);
    CHECK(eha_frozen_init(&fz, -1, 0.01, 1.0) == EHA_ERR_VALUE);
    CHECK(strcmp(eha_rt_fault_name(EHA_FAULT_WATCHDOG), "watchdog") == 0);
    CHECK(strcmp(eha_rt_fault_name(EHA_FAULT_FROZEN), "frozen") == 0);
    CHECK(strcmp(eha_rt_stop_name(EHA_STOP_REQUEST), "request") == 0);
}

static void test_log_ring(void)
{
    /* A full ring never blocks the producer: records beyond it are counted, the rest written. */
    eha_rt_log_t log;
    const char *path = "test_rt_ring.csv";
    CHECK(eha_rt_log_open(&log, path, 4, 1.0) == EHA_OK); /* the writer sleeps 1 s first */
    eha_rt_record_t rec;
    memset(&rec, 0, sizeof(rec));
    int full = 0;
    for (int k = 0; k < 10; ++k) {
        rec.k = (uint64_t)k;
        full += eha_rt_log_push(&log, &rec) != 0;
    }
    CHECK(full == 6 && log.dropped == 6);
    CHECK(eha_rt_log_close(&log) == 0);
    row_t rows[8];
    CHECK(read_log(path, rows, 8) == 4);
    CHECK(rows[0].k == 0 && rows[3].k == 3);
    remove(path);
    CHECK(eha_rt_log_open(&log, "no_such_dir/x.csv", 4, 0.1) == EHA_ERR_VALUE);
    CHECK(eha_rt_log_open(&log, path, 4, 2.0) == EHA_ERR_ARG); /* flushes at least once a second */
}

int main(void)
{
    test_log_ring();
    test_blocks();
    test_equals_batch();
    test_faults();
    test_tripped_faults_step_straight();
    test_safe_ramp();
    test_safe_ramp_is_bounded();
    test_checks_during_the_ramp();
    test_second_signal_goes_to_null();
    test_stop_request();
    test_overruns_are_counted_live();
    test_stall_is_the_loops_fault();
    test_bad_settings();
    test_latency_check();
    test_confirmation_words();
    return check_report("test_rt_loop");
}
