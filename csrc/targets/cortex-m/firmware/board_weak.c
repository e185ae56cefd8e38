/* The default board hooks (board.h): weak, so that a board file defining the same function
 * replaces each one.  They read and write the registers board.h names, with its scaling. */
#include "board.h"

volatile uint32_t board_adc_counts, board_dac_counts;

__attribute__((weak)) void board_init(void) {}

__attribute__((weak)) eha_real_t board_read_position_mm(void)
{
    const uint32_t counts = BOARD_ADC_REG;
    return EHA_REAL(BOARD_ADC_OFFSET_MM) + EHA_REAL(BOARD_ADC_MM_PER_COUNT) * (eha_real_t)counts;
}

__attribute__((weak)) eha_real_t board_reference_mm(uint64_t k, eha_real_t y_start)
{
    (void)k;
    return y_start;
}

__attribute__((weak)) void board_write_command_v(eha_real_t u)
{
    const eha_real_t zero_v = -EHA_REAL(BOARD_DAC_V_AT_ZERO) / EHA_REAL(BOARD_DAC_V_PER_COUNT);
    eha_real_t c = (u - EHA_REAL(BOARD_DAC_V_AT_ZERO)) / EHA_REAL(BOARD_DAC_V_PER_COUNT);
    if (c != c) {
        c = zero_v; /* not a number (the chain never gives one): 0 V */
    }
    c += EHA_REAL(0.5);
    BOARD_DAC_REG = c < EHA_REAL(1)                  ? 0u
                    : c >= (eha_real_t)BOARD_DAC_MAX ? BOARD_DAC_MAX
                                                     : (uint32_t)c;
}

__attribute__((weak)) void board_halt(int code)
{
    (void)code;
    __asm__ volatile("cpsid i" ::: "memory");
    for (;;) {
        __asm__ volatile("wfi");
    }
}
