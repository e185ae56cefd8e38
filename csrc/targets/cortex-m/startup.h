/**
 * @file startup.h
 * @brief What the Cortex-M start-up code (startup.c) offers a program.
 */
#ifndef EHA_TARGET_STARTUP_H
#define EHA_TARGET_STARTUP_H

#include <stddef.h>

/** Exit status of a program stopped by a fault (HardFault, MemManage, BusFault, UsageFault). */
#define EHA_EXIT_FAULT 99

/** Deepest stack use since reset, bytes (the painted stack's high-water mark). */
size_t eha_stack_used(void);

/** End the program: with semihosting the emulator exits with `code`; without, the core sleeps. */
void eha_target_exit(int code) __attribute__((noreturn));

#endif
