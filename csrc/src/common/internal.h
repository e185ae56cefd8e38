/* Small helpers shared by the blocks; not part of the public API. */
#ifndef EHA_INTERNAL_H
#define EHA_INTERNAL_H

#include <math.h>

#include "eha/common.h"

/* Kernels that must be inlined where they are called, so that a compile-time order reaches
 * their loops (a hint only for compilers without the attribute). */
#if defined(__GNUC__) || defined(__clang__)
#define EHA_INLINE static inline __attribute__((always_inline))
#else
#define EHA_INLINE static inline
#endif
/* Unroll the loop that follows completely where its trip count is a constant (gcc and clang
 * leave such loops rolled at -O2 when unrolling grows the code). */
#if defined(__GNUC__) || defined(__clang__)
#define EHA_UNROLL _Pragma("GCC unroll 8")
#else
#define EHA_UNROLL
#endif

/* Lane loops of the step kernels.  A kernel steps L independent runs side by side, with
 * element i of lane l of a per-run array at p[i * L + l] (structure of arrays); the serial
 * blocks call it with L = 1 (p[i], the instance struct's own arrays), the batched runner with
 * its block of lanes, where the loop over l vectorises.  The lanes never interact. */
#if defined(__GNUC__) && !defined(__clang__)
#define EHA_LANES(l, L) _Pragma("GCC ivdep") for (int l = 0; l < (L); ++l)
#else
#define EHA_LANES(l, L) for (int l = 0; l < (L); ++l)
#endif

/* Largest number of lanes a kernel is called with (the batched runner's block). */
#define EHA_MAX_LANES 8

/* Clamp and dead zone as selects, so that gcc/clang emit min/max instructions (the public
 * eha_clamp / eha_deadzone are these). */
EHA_INLINE double eha_clamp_k(double u, double lo, double hi)
{
    const double a = u < hi ? u : hi;
    return a > lo ? a : lo;
}

EHA_INLINE double eha_deadzone_k(double u, double db)
{
    const double above = u - db, below = u + db;
    const double a = above > 0.0 ? above : 0.0;
    const double b = below < 0.0 ? below : 0.0;
    return a + b; /* at most one is non-zero for db >= 0 */
}

static inline int eha_all_finite(const double *v, int n)
{
    for (int i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/* dst = src rounded to the run-time type (a copy where eha_real_t is double); 0 if a number is
 * not finite there (a double beyond float's range rounds to infinity). */
static inline int eha_to_real(eha_real_t *dst, const double *src, int n)
{
    int ok = 1;
    for (int i = 0; i < n; ++i) {
        dst[i] = (eha_real_t)src[i];
        ok &= isfinite(dst[i]) != 0;
    }
    return ok;
}

/* The run-time type's own clamp, |x| and power (float functions in an EHA_REAL_FLOAT build). */
EHA_INLINE eha_real_t eha_clamp_r(eha_real_t u, eha_real_t lo, eha_real_t hi)
{
    const eha_real_t a = u < hi ? u : hi;
    return a > lo ? a : lo;
}
#ifdef EHA_REAL_FLOAT
#define eha_fabs_r fabsf
#define eha_pow_r  powf
#else
#define eha_fabs_r fabs
#define eha_pow_r  pow
#endif

/* Kernels with the order as a compile-time constant, so the compiler unrolls
 * them; the dispatch on n is perfectly predictable inside a run, and folds away
 * where the caller's n is itself a constant.  The generic case stays rolled.
 * T is the element type: double (plants) or eha_real_t (the controller chain). */
#define EHA_MATVEC_N(T, N, UNROLL)                                                                 \
    UNROLL for (int i = 0; i < (N); ++i)                                                           \
    {                                                                                              \
        T acc = 0;                                                                                 \
        UNROLL for (int j = 0; j < (N); ++j)                                                       \
        {                                                                                          \
            acc += m[i * (N) + j] * x[j];                                                          \
        }                                                                                          \
        y[i] = acc;                                                                                \
    }
#define EHA_DOT_N(N, UNROLL)                                                                       \
    UNROLL for (int i = 0; i < (N); ++i)                                                           \
    {                                                                                              \
        acc += a[i] * b[i];                                                                        \
    }
#define EHA_MATVEC_SWITCH(T)                                                                       \
    switch (n) {                                                                                   \
    case 2:                                                                                        \
        EHA_MATVEC_N(T, 2, EHA_UNROLL) break;                                                      \
    case 3:                                                                                        \
        EHA_MATVEC_N(T, 3, EHA_UNROLL) break;                                                      \
    case 4:                                                                                        \
        EHA_MATVEC_N(T, 4, EHA_UNROLL) break;                                                      \
    default:                                                                                       \
        EHA_MATVEC_N(T, n, ) break;                                                                \
    }
#define EHA_DOT_SWITCH                                                                             \
    switch (n) {                                                                                   \
    case 2:                                                                                        \
        EHA_DOT_N(2, EHA_UNROLL) break;                                                            \
    case 3:                                                                                        \
        EHA_DOT_N(3, EHA_UNROLL) break;                                                            \
    case 4:                                                                                        \
        EHA_DOT_N(4, EHA_UNROLL) break;                                                            \
    default:                                                                                       \
        EHA_DOT_N(n, ) break;                                                                      \
    }

/* y = M x for a row-major n x n matrix. */
EHA_INLINE void eha_matvec(int n, const double *m, const double *x,
                           double *y){ EHA_MATVEC_SWITCH(double) }

EHA_INLINE double eha_dot(int n, const double *a, const double *b)
{
    double acc = 0.0;
    EHA_DOT_SWITCH
    return acc;
}

/* The same kernels in the run-time type (the very same functions where it is double). */
EHA_INLINE void eha_matvec_r(int n, const eha_real_t *m, const eha_real_t *x,
                             eha_real_t *y){ EHA_MATVEC_SWITCH(eha_real_t) }

EHA_INLINE eha_real_t eha_dot_r(int n, const eha_real_t *a, const eha_real_t *b)
{
    eha_real_t acc = 0;
    EHA_DOT_SWITCH
    return acc;
}

#endif
