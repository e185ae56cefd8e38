/**
 * @file board.h
 * @brief The firmware's hooks to its board: the position in, the valve command out, the
 *        reference, and what main.c shows a debugger.
 *
 * main.c calls the five hooks below; board_weak.c defines each of them weak, so a file of yours
 * that defines the same function replaces it (name the file in board.mk:
 * `BOARD_SRCS += my_board.c`).  Units are the controller's: position mm, command V, both in
 * eha_real_t (float in the default build, the Cortex-M4F's FPU; double with `make REAL=double`).
 *
 * The weak defaults read one memory-mapped register and write another, with linear scaling set
 * by the macros below (override them in board.mk: `BOARD_CFLAGS += -DBOARD_ADC_MM_PER_COUNT=...`):
 *
 *     position (mm)   = BOARD_ADC_OFFSET_MM + BOARD_ADC_MM_PER_COUNT * BOARD_ADC_REG
 *     BOARD_DAC_REG   = round((u - BOARD_DAC_V_AT_ZERO) / BOARD_DAC_V_PER_COUNT), within 0..BOARD_DAC_MAX
 *
 * As shipped: a 12-bit ADC over a 300 mm stroke (0.0733 mm per count, 0 at the retracted end),
 * a 12-bit DAC whose 0..4095 an amplifier turns into -10..+10 V (4.88 mV per count), and as the
 * "registers" two words of memory (board_adc_counts, board_dac_counts) that a debugger can
 * watch, for a board without converters such as QEMU's mps2-an386.  On an STM32F4 with ADC1 in
 * continuous conversion and DAC channel 1, for instance:
 *
 *     BOARD_CFLAGS += '-DBOARD_ADC_REG=(*(volatile uint32_t *)0x4001204Cu)'   (ADC1->DR)
 *     BOARD_CFLAGS += '-DBOARD_DAC_REG=(*(volatile uint32_t *)0x40007408u)'   (DAC->DHR12R1)
 *     BOARD_CFLAGS += -DBOARD_CORE_CLOCK_HZ=168000000u
 *
 * with the clocks, pins and converters set up in your board_init().
 */
#ifndef FIRMWARE_BOARD_H
#define FIRMWARE_BOARD_H

#include <stdint.h>

#include "eha/common.h"

/** Core clock, Hz: SysTick counts it, one interrupt every Ts (MPS2 AN386 and QEMU: 25 MHz). */
#ifndef BOARD_CORE_CLOCK_HZ
#define BOARD_CORE_CLOCK_HZ 25000000u
#endif
#ifndef BOARD_ADC_REG
#define BOARD_ADC_REG board_adc_counts
#endif
/** Millimetres per ADC count, and the position at count 0. */
#ifndef BOARD_ADC_MM_PER_COUNT
#define BOARD_ADC_MM_PER_COUNT (300.0 / 4095.0)
#endif
#ifndef BOARD_ADC_OFFSET_MM
#define BOARD_ADC_OFFSET_MM 0.0
#endif
#ifndef BOARD_DAC_REG
#define BOARD_DAC_REG board_dac_counts
#endif
/** Volts per DAC count after the amplifier, the voltage at count 0, and the largest count. */
#ifndef BOARD_DAC_V_PER_COUNT
#define BOARD_DAC_V_PER_COUNT (20.0 / 4095.0)
#endif
#ifndef BOARD_DAC_V_AT_ZERO
#define BOARD_DAC_V_AT_ZERO (-10.0)
#endif
#ifndef BOARD_DAC_MAX
#define BOARD_DAC_MAX 4095u
#endif

/** The default "registers": memory words, for a board without converters. */
extern volatile uint32_t board_adc_counts, board_dac_counts;

/** Clocks, pins, ADC and DAC; called once, first thing in main().  Default: nothing. */
void board_init(void);
/** The measured position, mm.  Called once at start (the rest position the controller starts
 *  from) and then at the start of every sample, in the SysTick interrupt. */
eha_real_t board_read_position_mm(void);
/**
 * The reference r(k), mm, at sample k (0 at start; k counts samples and does not wrap).  The
 * controller asks for r(k + P) at sample k, P = CONTROLLER_CONFIG_PREVIEW samples ahead, so a
 * trajectory must be known that far ahead.  y_start is the position read at start.  Default:
 * y_start, i.e. hold the position the actuator was in.
 */
eha_real_t board_reference_mm(uint64_t k, eha_real_t y_start);
/** Write the valve command u, V (already limited by the chain's safety block). */
void board_write_command_v(eha_real_t u);
/** Stop for good, after main.c has written the safe command; code says why (below).
 *  Default: interrupts off, the core asleep. */
void board_halt(int code) __attribute__((noreturn));

/** Why board_halt was called: the configuration was refused, the sample time does not fit
 *  SysTick at BOARD_CORE_CLOCK_HZ, or a fault exception (EHA_EXIT_FAULT, startup.h). */
enum { FIRMWARE_HALT_INIT = 1, FIRMWARE_HALT_CLOCK = 2 };

/** What the firmware shows a debugger (main.c updates it). */
typedef struct {
    uint64_t samples;  /**< samples run */
    uint32_t overruns; /**< samples whose work outlasted Ts (the next one started late) */
    int init_status;   /**< eha_controller_init's status (EHA_OK, or why it refused) */
    int fault;         /**< the stroke guard tripped: the command is the safe one */
} firmware_status_t;
extern volatile firmware_status_t firmware_status;

#endif
