/**
 * @file common.h
 * @brief Shared definitions of the ehatrack run-time library.
 *
 * All blocks are instance structs with init / reset / step, in the style of
 * CMSIS-DSP.  Storage is fixed-size inside each struct: no heap, no globals.
 * Signals: position mm, command V, time s.
 */
#ifndef EHA_COMMON_H
#define EHA_COMMON_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/**
 * The arithmetic type of the controller chain's run-time state and step (observer, feedforward,
 * state feedback, PID, safety): double, or float where the runtime is built with EHA_REAL_FLOAT
 * defined, for a target whose FPU is single precision only (Cortex-M4F), on which every double
 * operation is a library routine of tens of instructions.  Configurations, init and reset stay
 * double: init checks the numbers as designed and rounds them once to eha_real_t.
 */
#ifdef EHA_REAL_FLOAT
typedef float eha_real_t;
#else
typedef double eha_real_t;
#endif
/** A constant of the run-time type (no double arithmetic where eha_real_t is float). */
#define EHA_REAL(x) ((eha_real_t)(x))

/** The version of ehatrack: the one place it is written (CMake's project version, the Python
 * package's version and eha_version() are read from this line). */
#define EHA_VERSION "0.1.0"

/** Largest plant / observer state order a block accepts. */
#define EHA_MAX_ORDER 8
/**
 * For a target that runs one spec (the firmware export sets it): the state order n the
 * controller's step is compiled for, alone (1 to EHA_MAX_ORDER), init refusing any other order
 * with EHA_ERR_ARG; 0 for a PID spec, the state-feedback path left out and refused.  Undefined
 * (-1): every order, each of 2, 3 and 4 unrolled (the host's build).  The arithmetic is the
 * same either way, bit for bit.
 */
#ifndef EHA_FIXED_ORDER
#define EHA_FIXED_ORDER (-1)
#elif EHA_FIXED_ORDER < 0 || EHA_FIXED_ORDER > EHA_MAX_ORDER
#error "EHA_FIXED_ORDER must be 0 (PID) or a state order from 1 to EHA_MAX_ORDER"
#endif
/**
 * Blocks a target's build can leave out when its spec does not use them (the firmware export
 * sets them from the spec): 1 (the default) compiles the block into the controller; 0 leaves
 * its code out, and init refuses a configuration that asks for it with EHA_ERR_ARG.
 * EHA_WITH_ILC: the iterative learning (ilc.h); EHA_WITH_COMPENSATION: the valve overlap and
 * friction compensation (compensation.h); EHA_WITH_SCHEDULE: the reference-scheduled gains and
 * the valve's learned inverse (schedule.h, valve.h).
 */
#ifndef EHA_WITH_ILC
#define EHA_WITH_ILC 1
#endif
#ifndef EHA_WITH_COMPENSATION
#define EHA_WITH_COMPENSATION 1
#endif
#ifndef EHA_WITH_SCHEDULE
#define EHA_WITH_SCHEDULE 1
#endif
/** Largest number of coefficients of a feedforward numerator or denominator. */
#define EHA_MAX_FF_COEFS 24
/** Largest feedforward preview, in samples. */
#define EHA_MAX_PREVIEW 16

/** Status codes returned by every init function. */
typedef enum {
    EHA_OK = 0,
    EHA_ERR_ARG = -1,     /**< a NULL pointer or an out-of-range size */
    EHA_ERR_VALUE = -2,   /**< a non-finite or inconsistent parameter */
    EHA_ERR_UNSTABLE = -3 /**< numerical instability detected */
} eha_status_t;

/** Dead zone of half-width db: 0 inside, u - sign(u) db outside. */
double eha_deadzone(double u, double db);
/** Clamp u to [lo, hi]. */
double eha_clamp(double u, double lo, double hi);

/** Bytes of eha_real_t (8, or 4 in an EHA_REAL_FLOAT build), for bindings that check it. */
int eha_real_bytes(void);

/** Library version, "major.minor.patch" (EHA_VERSION above). */
const char *eha_version(void);

/** The size limits above, for bindings that check they agree. */
int eha_max_order(void);
int eha_max_ff_coefs(void);
int eha_max_preview(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_COMMON_H */
