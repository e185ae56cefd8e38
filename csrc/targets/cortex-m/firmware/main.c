/* Firmware of one controller spec on a Cortex-M4F (`ehatrack export SPEC --target cortex-m4`):
 * the loop of a position controller on a microcontroller.
 *
 *   main():            board_init(); the chain's init with controller_config.h (refused: the
 *                      safe command, then board_halt); reset at rest at the position read now
 *                      and r(0); SysTick every Ts; the core sleeps between samples.
 *   SysTick, every Ts: y = board_read_position_mm();  r = board_reference_mm(k + P, y_start);
 *                      u = eha_controller_step(&ctl, y, r);  board_write_command_v(u);  k += 1
 *
 * u has been through the chain's safety block (command and rate limits, stroke guard) before it
 * is written.  A fault exception, a refused configuration or a sample time SysTick cannot count
 * writes the safe command (the spec's u_fault) and halts: eha_target_exit below. */
#include <stdint.h>

#include "board.h"
#include "controller_config.h"
#include "eha/control/controller.h"
#include "startup.h"

#define SYST_CSR       (*(volatile uint32_t *)0xE000E010u) /* SysTick control and status */
#define SYST_RVR       (*(volatile uint32_t *)0xE000E014u) /* reload value */
#define SYST_CVR       (*(volatile uint32_t *)0xE000E018u) /* current value */
#define SCB_ICSR       (*(volatile uint32_t *)0xE000ED04u) /* interrupt control and state */
#define SYST_RUN       0x7u       /* counter on, interrupt on, counting the core clock */
#define ICSR_PENDSTSET (1u << 26) /* a SysTick is pending */
#define SYST_MAX_TICKS 0x1000000u /* the 24-bit reload register counts at most 2^24 ticks */

/* Core clock ticks per sample (constants: the compiler folds them, no double arithmetic runs). */
#define TICKS_EXACT      (CONTROLLER_CONFIG_TS * (double)BOARD_CORE_CLOCK_HZ)
#define TICKS_PER_SAMPLE ((uint32_t)(TICKS_EXACT + 0.5))

static eha_controller_t ctl;
static eha_real_t y_start;
volatile firmware_status_t firmware_status;

void eha_systick_isr(void)
{
    const uint64_t k = firmware_status.samples;
    const eha_real_t y = board_read_position_mm();
    const eha_real_t r = board_reference_mm(k + CONTROLLER_CONFIG_PREVIEW, y_start);
    board_write_command_v(eha_controller_step(&ctl, y, r));
    firmware_status.samples = k + 1;
    firmware_status.fault = ctl.safety.fault;
    if (SCB_ICSR & ICSR_PENDSTSET) {
        firmware_status.overruns = firmware_status.overruns + 1; /* the next sample is late */
    }
}

/* Every way out ends here: no more samples, the safe command, the board's halt. */
void eha_target_exit(int code)
{
    SYST_CSR = 0;
    board_write_command_v((eha_real_t)CONTROLLER_CONFIG.u_fault);
    board_halt(code);
}

int main(void)
{
    board_init();
    firmware_status.init_status = eha_controller_init(&ctl, &CONTROLLER_CONFIG);
    if (firmware_status.init_status != EHA_OK) {
        eha_target_exit(FIRMWARE_HALT_INIT);
    }
    if (!(TICKS_EXACT >= 1.5 && TICKS_EXACT < (double)SYST_MAX_TICKS + 0.5)) {
        eha_target_exit(FIRMWARE_HALT_CLOCK);
    }
    y_start = board_read_position_mm();
    eha_controller_reset(&ctl, (double)y_start, (double)board_reference_mm(0, y_start));
    SYST_RVR = TICKS_PER_SAMPLE - 1u;
    SYST_CVR = 0;
    SYST_CSR = SYST_RUN;
    for (;;) {
        __asm__ volatile("wfi");
    }
}
