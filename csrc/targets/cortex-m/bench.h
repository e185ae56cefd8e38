/**
 * @file bench.h
 * @brief The closed-loop bench that runs the controller chain on the target (and, built with the
 *        host's compiler, on the host) for the emulated tests.
 *
 * The I/O it needs is this small interface: semihosting on the target (bench_io_semihost.c),
 * stdio on the host (bench_io_stdio.c).  The controllers and the plant come from a generated
 * header, bench_setup.h (ehatrack.deploy.bench writes it), which defines
 *
 *     static const bench_controller_t BENCH_CONTROLLERS[];  BENCH_N_CONTROLLERS
 *     static const bench_plant_t BENCH_PLANT;
 */
#ifndef EHA_TARGET_BENCH_H
#define EHA_TARGET_BENCH_H

#include <stddef.h>
#include <stdint.h>

#include "eha/control/controller.h"

typedef struct {
    const char *name; /**< output file stem */
    const eha_controller_config_t *config;
} bench_controller_t;

typedef struct {
    int n;
    double phi[EHA_MAX_ORDER * EHA_MAX_ORDER], gamma[EHA_MAX_ORDER], psi[EHA_MAX_ORDER];
    double x_eq[EHA_MAX_ORDER]; /**< rest state per mm */
    double u_min, u_max, deadband, noise_std, quant;
    uint64_t seed;
} bench_plant_t;

/** Read the whole file at path into buf (at most cap bytes); its length, or -1. */
long bench_read_file(const char *path, void *buf, size_t cap);
/** Write n bytes to the file at path; 0 or -1. */
int bench_write_file(const char *path, const void *buf, size_t n);
/** A line of text on the host's stdout. */
void bench_print(const char *s);
/** Markers around each timed controller step: the instruction-counting plugin of the emulator
 *  watches these two addresses.  They must stay real calls (never inlined). */
void bench_mark_begin(void);
void bench_mark_end(void);
/** Fill the unused stack below the caller with a pattern; returns the caller's stack pointer. */
uintptr_t bench_stack_paint(void);
/** Lowest address written on the stack since the last paint (0 where it cannot be known). */
uintptr_t bench_stack_low(void);

#endif
