/* The emulated test's program: every controller of bench_setup.h in closed loop with the linear
 * plant over the reference in ref.bin, the loop of eha_run() (runner.c) written out, as firmware
 * would write it.  For each controller NAME it writes NAME.bin: N applied commands u (V), then N
 * measured positions y (mm), then N true positions, all as IEEE doubles; then it replays the
 * controller alone on the recorded y between the two instruction-count markers, on a painted
 * stack, and checks the replay gives the same u bit for bit. */
#include <stdio.h>
#include <string.h>

#include "bench.h"
#include "bench_setup.h"
#include "eha/plant/linear.h"

/* Empty marker pairs before each controller's timed steps. */
#define BENCH_EMPTY_PAIRS 16

#ifndef BENCH_MAX_SAMPLES
#define BENCH_MAX_SAMPLES 40000
#endif

static double ref[BENCH_MAX_SAMPLES];
static double out[3 * BENCH_MAX_SAMPLES];

static int run_one(const bench_controller_t *bc, const eha_plant_linear_t *plant0, size_t n)
{
    static eha_controller_t ctl;
    static eha_plant_linear_t plant;
    char line[160];
    if (eha_controller_init(&ctl, bc->config) != EHA_OK) {
        snprintf(line, sizeof line, "%s: eha_controller_init failed", bc->name);
        bench_print(line);
        return 1;
    }
    double *u_log = out, *y_log = out + n, *yt_log = out + 2 * n;
    const double y0 = ref[0];
    double x0[EHA_MAX_ORDER];
    for (int i = 0; i < BENCH_PLANT.n; ++i) {
        x0[i] = BENCH_PLANT.x_eq[i] * y0;
    }
    plant = *plant0;
    eha_plant_linear_reset(&plant, x0);
    eha_controller_reset(&ctl, y0, ref[0]);
    const size_t preview = (size_t)ctl.ff.preview;
    for (size_t k = 0; k < n; ++k) {
        const double y_true = eha_plant_linear_position(&plant);
        const double y = eha_plant_linear_measure(&plant);
        const size_t ka = (k + preview < n) ? k + preview : n - 1;
        const eha_real_t u = eha_controller_step(&ctl, (eha_real_t)y, (eha_real_t)ref[ka]);
        eha_plant_linear_step(&plant, (double)u);
        u_log[k] = (double)u;
        y_log[k] = y;
        yt_log[k] = y_true;
    }
    char path[64];
    snprintf(path, sizeof path, "%s.bin", bc->name);
    if (bench_write_file(path, out, sizeof(double) * 3 * n) != 0) {
        snprintf(line, sizeof line, "%s: cannot write %s", bc->name, path);
        bench_print(line);
        return 1;
    }

    /* Replay: the controller alone, each step between the markers, on a painted stack, after
     * BENCH_EMPTY_PAIRS empty marker pairs that measure the markers' own cost. */
    for (int i = 0; i < BENCH_EMPTY_PAIRS; ++i) {
        bench_mark_begin();
        bench_mark_end();
    }
    eha_controller_reset(&ctl, y0, ref[0]);
    size_t mismatches = 0;
    const uintptr_t sp = bench_stack_paint();
    for (size_t k = 0; k < n; ++k) {
        const size_t ka = (k + preview < n) ? k + preview : n - 1;
        const eha_real_t y = (eha_real_t)y_log[k], r = (eha_real_t)ref[ka];
        bench_mark_begin();
        const eha_real_t u = eha_controller_step(&ctl, y, r);
        bench_mark_end();
        mismatches += memcmp(&(double){ (double)u }, &u_log[k], sizeof(double)) != 0;
    }
    const uintptr_t low = bench_stack_low();
    snprintf(line, sizeof line, "%s samples=%lu replay_mismatches=%lu step_stack_bytes=%ld",
             bc->name, (unsigned long)n, (unsigned long)mismatches, low ? (long)(sp - low) : -1L);
    bench_print(line);
    return mismatches != 0;
}

int main(void)
{
    char line[160];
    const long bytes = bench_read_file("ref.bin", ref, sizeof ref);
    if (bytes <= 0 || bytes % (long)sizeof(double) != 0) {
        bench_print("cannot read ref.bin (doubles, at most BENCH_MAX_SAMPLES)");
        return 2;
    }
    const size_t n = (size_t)bytes / sizeof(double);
    static eha_plant_linear_t plant;
    const bench_plant_t *p = &BENCH_PLANT;
    if (eha_plant_linear_init(&plant, p->n, p->phi, p->gamma, p->psi, p->u_min, p->u_max,
                              p->deadband, p->noise_std, p->quant, p->seed) != EHA_OK) {
        bench_print("eha_plant_linear_init failed");
        return 2;
    }
    snprintf(line, sizeof line, "bench real=%s bytes controllers=%d samples=%lu",
             sizeof(eha_real_t) == 4 ? "4" : "8", BENCH_N_CONTROLLERS, (unsigned long)n);
    bench_print(line);
    int failed = 0;
    for (int i = 0; i < BENCH_N_CONTROLLERS; ++i) {
        failed |= run_one(&BENCH_CONTROLLERS[i], &plant, n);
    }
    bench_print(failed ? "bench failed" : "bench done");
    return failed;
}
