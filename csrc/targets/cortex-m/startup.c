/* Reset and exception vectors of a Cortex-M4F on Arm's MPS2 (AN386) board.
 *
 * The reset handler turns the FPU on (CP10/CP11 full access), copies .data from its load address,
 * clears .bss, paints the stack with a pattern (so its high-water mark can be read after a run,
 * eha_stack_used()) and calls main().  A fault ends the program through eha_target_exit with a
 * distinct status instead of hanging (the emulated tests exit; firmware puts its output in a safe
 * state).  The core's SysTick is routed to eha_systick_isr (every Cortex-M has it: the firmware
 * export's sample clock) and timer 0 of the CMSDK (IRQ 8) to eha_timer0_isr, both weak so that a
 * program without a timer needs none. */
#include <stddef.h>
#include <stdint.h>

#include "startup.h"

extern uint32_t __data_load, __data_start, __data_end, __bss_start, __bss_end;
extern uint32_t __stack_bottom, __stack_top;
int main(void);
void eha_reset_handler(void);
void eha_fault_handler(void);
void eha_default_handler(void);
void eha_systick_isr(void) __attribute__((weak, alias("eha_default_handler")));
void eha_timer0_isr(void) __attribute__((weak, alias("eha_default_handler")));
void eha_target_exit(int code) __attribute__((weak, noreturn));

#define STACK_PAINT 0xC5AC5AC5u
#define CPACR       (*(volatile uint32_t *)0xE000ED88u)

typedef void (*vector_t)(void);

/* 16 system exceptions, then the board's interrupts (IRQ 8: CMSDK timer 0). */
__attribute__((section(".vectors"), used)) static const vector_t vectors[16 + 32] = {
    (vector_t)(uintptr_t)&__stack_top,
    eha_reset_handler,
    eha_fault_handler, /* NMI */
    eha_fault_handler, /* HardFault */
    eha_fault_handler, /* MemManage */
    eha_fault_handler, /* BusFault */
    eha_fault_handler, /* UsageFault */
    0,
    0,
    0,
    0,
    eha_default_handler, /* SVCall */
    eha_default_handler, /* DebugMon */
    0,
    eha_default_handler, /* PendSV */
    eha_systick_isr,     /* SysTick */
    [16 + 8] = eha_timer0_isr,
};

void eha_default_handler(void) {}

void eha_fault_handler(void)
{
    eha_target_exit(EHA_EXIT_FAULT);
}

/* Without semihosting (real firmware) an exit parks the core. */
void eha_target_exit(int code)
{
    (void)code;
    for (;;) {
        __asm__ volatile("wfi");
    }
}

size_t eha_stack_used(void)
{
    const uint32_t *p = &__stack_bottom;
    while (p < &__stack_top && *p == STACK_PAINT) {
        ++p;
    }
    return (size_t)((const char *)&__stack_top - (const char *)p);
}

__attribute__((noreturn)) void eha_reset_handler(void)
{
    CPACR |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    for (uint32_t *s = &__data_load, *d = &__data_start; d < &__data_end;) {
        *d++ = *s++;
    }
    for (uint32_t *d = &__bss_start; d < &__bss_end;) {
        *d++ = 0;
    }
    /* Paint up to 64 bytes below the present stack pointer (this frame lives above it). */
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    for (uint32_t *d = &__stack_bottom; d < sp - 16;) {
        *d++ = STACK_PAINT;
    }
    eha_target_exit(main());
}
