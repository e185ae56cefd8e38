/* The firmware's default board hooks (firmware/board_weak.c) on the emulated target, with
 * board.h's default scaling: a 12-bit ADC over 300 mm, a 12-bit DAC whose 0..4095 is -10..+10 V.
 * Prints each failed check and ends the emulation with the number of failures (0: all hold).
 * Built and run by tests/test_firmware_export.py, in float and in double. */
#include <math.h>

#include "board.h"
#include "semihost.h"
#include "startup.h"

static int failures;

static void check(int ok, const char *what)
{
    if (!ok) {
        semihost_puts("board_weak_check: FAILED ");
        semihost_puts(what);
        semihost_puts("\n");
        ++failures;
    }
}

static double read_at(uint32_t counts)
{
    board_adc_counts = counts;
    return (double)board_read_position_mm();
}

static uint32_t write_at(double u)
{
    board_dac_counts = 12345u; /* so that a hook that writes nothing is seen */
    board_write_command_v((eha_real_t)u);
    return board_dac_counts;
}

void eha_target_exit(int code)
{
    semihost_exit(code);
}

int main(void)
{
    board_init();
    check(read_at(0u) == 0.0, "0 counts read as 0 mm");
    check(fabs(read_at(4095u) - 300.0) < 1e-4, "4095 counts read as 300 mm");
    check(fabs(read_at(1365u) - 100.0) < 1e-4, "1365 counts read as 100 mm");
    check(write_at(-10.0) == 0u, "-10 V written as count 0");
    check(write_at(10.0) == 4095u, "+10 V written as count 4095");
    check(write_at(5.0) == 3071u, "+5 V written as count 3071 (3071.25 rounded)");
    check(write_at(-5.0) == 1024u, "-5 V written as count 1024 (1023.75 rounded)");
    const uint32_t zero = write_at(0.0);
    check(zero == 2047u || zero == 2048u, "0 V written as count 2047 or 2048 (2047.5)");
    check(write_at(-12.0) == 0u, "-12 V clamped to count 0");
    check(write_at(12.0) == 4095u, "+12 V clamped to count 4095");
    check(write_at(1e30) == 4095u, "1e30 V clamped to count 4095");
    check(write_at((double)NAN) == zero, "NaN written as 0 V");
    check((double)board_reference_mm(7u, (eha_real_t)42.5) == 42.5, "the reference holds y_start");
    semihost_puts(failures ? "board_weak_check: failed\n" : "board_weak_check: all hold\n");
    return failures;
}
