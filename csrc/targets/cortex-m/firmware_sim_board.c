/* Board hooks of the emulated firmware test, linked in place of board_weak.c's (the test names
 * this file in the exported project's board.mk, as a user names their own): the position comes
 * from eq. (10) as the linear plant of the bench (linear.c: dead band, sensor noise and seed from
 * the generated sim_plant.h), driven by the commands written; the reference is the trajectory in
 * ref.bin.
 *
 * It checks the loop's shape while it runs: the start-up read and r(0) from main (thread mode),
 * then per sample the position read, r(k + P) asked and the command written, in that order,
 * inside the SysTick exception, with SysTick reloading every Ts at the board's clock.  A
 * violation ends the emulation with status 3.  The first read, at start, gives the rest
 * position exactly (ref.bin's first sample), as the host's simulate() starts from it.  After the
 * last sample it writes run.bin (N commands u, V; N measured positions; N true positions, mm;
 * IEEE doubles, the bench's layout) and ends the emulation with status 0.  A command written
 * outside a sample (main's way out: before start, or from a fault handler) is reported, and
 * board_halt ends the emulation with status 10 + its code.
 *
 * Two variants the test selects in BOARD_CFLAGS: SIM_SLOW_SAMPLE=k makes sample k's position read
 * wait for the next SysTick (the sample's work outlasts Ts: one overrun); SIM_FAULT_SAMPLE=k
 * executes an undefined instruction in sample k's read (a fault exception inside the loop).
 * Semihosting halts a core without a debugger: this file is never part of firmware that ships. */
#include <stdio.h>

#include "bench.h"
#include "board.h"
#include "controller_config.h"
#include "eha/plant/linear.h"
#include "semihost.h"
#include "sim_plant.h"

#define SIM_MAX_SAMPLES       40000
#define SIM_SYSTICK_EXCEPTION 15u
#define SYST_RVR              (*(volatile uint32_t *)0xE000E014u)
#define SCB_ICSR              (*(volatile uint32_t *)0xE000ED04u)
#define ICSR_PENDSTSET        (1u << 26)

static double ref[SIM_MAX_SAMPLES];
static double out[3 * SIM_MAX_SAMPLES];
static eha_plant_linear_t plant;
static size_t n_samples, k_now;
static enum { EXPECT_READ, EXPECT_REFERENCE, EXPECT_WRITE } phase;
static int started;

static uint32_t exception_number(void)
{
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    return ipsr & 0x1FFu;
}

static void sim_fail(const char *what)
{
    char line[160];
    snprintf(line, sizeof line, "firmware sim: %s at sample %lu\n", what, (unsigned long)k_now);
    semihost_puts(line);
    semihost_exit(3);
}

/* In the SysTick exception (or, before the first sample, in main), in the expected phase. */
static void sim_expect(int phase_wanted, const char *hook)
{
    const uint32_t exc = exception_number();
    if (started ? exc != SIM_SYSTICK_EXCEPTION : exc != 0u) {
        sim_fail(started ? "a hook called outside the SysTick interrupt"
                         : "a hook called from an exception before start");
    }
    if (started && (int)phase != phase_wanted) {
        sim_fail(hook);
    }
}

void board_init(void)
{
    const int fd = semihost_open("ref.bin", "rb");
    const long len = fd < 0 ? -1 : semihost_flen(fd);
    if (len <= 0 || len % (long)sizeof(double) != 0 || (size_t)len > sizeof ref ||
        semihost_read(fd, ref, (size_t)len) != 0) {
        sim_fail("cannot read ref.bin (doubles, at most SIM_MAX_SAMPLES)");
    }
    semihost_close(fd);
    n_samples = (size_t)len / sizeof(double);
    const bench_plant_t *p = &BENCH_PLANT;
    if (eha_plant_linear_init(&plant, p->n, p->phi, p->gamma, p->psi, p->u_min, p->u_max,
                              p->deadband, p->noise_std, p->quant, p->seed) != EHA_OK) {
        sim_fail("eha_plant_linear_init failed");
    }
    double x0[EHA_MAX_ORDER];
    for (int i = 0; i < p->n; ++i) {
        x0[i] = p->x_eq[i] * ref[0];
    }
    eha_plant_linear_reset(&plant, x0);
}

eha_real_t board_read_position_mm(void)
{
    if (!started) {
        sim_expect(EXPECT_READ, "the start-up read");
        return (eha_real_t)ref[0];
    }
    sim_expect(EXPECT_READ, "a position read while the last sample's command was not written");
    if (k_now == 0 &&
        SYST_RVR + 1u != (uint32_t)(CONTROLLER_CONFIG_TS * (double)BOARD_CORE_CLOCK_HZ + 0.5)) {
        sim_fail("SysTick does not reload every Ts");
    }
#ifdef SIM_SLOW_SAMPLE
    if (k_now == SIM_SLOW_SAMPLE) {
        while (!(SCB_ICSR & ICSR_PENDSTSET)) { /* until the next sample is due */
        }
    }
#endif
#ifdef SIM_FAULT_SAMPLE
    if (k_now == SIM_FAULT_SAMPLE) {
        __asm__ volatile("udf #0"); /* UsageFault, escalated to HardFault */
    }
#endif
    out[2 * n_samples + k_now] = eha_plant_linear_position(&plant);
    const double y = eha_plant_linear_measure(&plant);
    out[n_samples + k_now] = y;
    phase = EXPECT_REFERENCE;
    return (eha_real_t)y;
}

eha_real_t board_reference_mm(uint64_t k, eha_real_t y_start)
{
    (void)y_start;
    if (!started) {
        if (k != 0) {
            sim_fail("the reset asked for a reference other than r(0)");
        }
        started = 1; /* main starts SysTick next */
        return (eha_real_t)ref[0];
    }
    sim_expect(EXPECT_REFERENCE, "a reference asked before the position was read");
    if (k != (uint64_t)k_now + CONTROLLER_CONFIG_PREVIEW) {
        sim_fail("the reference asked is not r(k + P)");
    }
    phase = EXPECT_WRITE;
    return (eha_real_t)ref[k < n_samples ? k : n_samples - 1];
}

void board_write_command_v(eha_real_t u)
{
    char line[160];
    const uint32_t exc = exception_number();
    if (!started || exc != SIM_SYSTICK_EXCEPTION) { /* main's way out: a command, then a halt */
        /* newlib-nano's printf has no %g: the command in microvolts */
        snprintf(line, sizeof line, "firmware sim: command %ld uV written %s (exception %lu)\n",
                 (long)((double)u * 1e6), started ? "during the run" : "before start",
                 (unsigned long)exc);
        semihost_puts(line);
        return;
    }
    sim_expect(EXPECT_WRITE, "a command written before the reference was asked");
    out[k_now] = (double)u;
    eha_plant_linear_step(&plant, (double)u);
    phase = EXPECT_READ;
    if (++k_now < n_samples) {
        return;
    }
    const int fd = semihost_open("run.bin", "wb");
    if (fd < 0 || semihost_write(fd, out, sizeof(double) * 3 * n_samples) != 0 ||
        semihost_close(fd) != 0) {
        sim_fail("cannot write run.bin");
    }
    snprintf(line, sizeof line, "firmware sim: samples=%lu overruns=%lu fault=%d\n",
             (unsigned long)n_samples, (unsigned long)firmware_status.overruns,
             firmware_status.fault);
    semihost_puts(line);
    semihost_exit(0);
}

void board_halt(int code)
{
    char line[96];
    snprintf(line, sizeof line,
             "firmware sim: halted with code %d (init status %d) after %lu samples\n", code,
             firmware_status.init_status, (unsigned long)k_now);
    semihost_puts(line);
    semihost_exit(10 + code);
}
