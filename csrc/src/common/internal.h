/* Small helpers shared by the blocks; not part of the public API. */
#ifndef EHA_INTERNAL_H
#define EHA_INTERNAL_H

#include <math.h>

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

static inline int eha_all_finite(const double *v, int n)
{
    for (int i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/* Kernels with the order as a compile-time constant, so the compiler unrolls
 * them; the dispatch on n is perfectly predictable inside a run, and folds away
 * where the caller's n is itself a constant.  The generic case stays rolled. */
#define EHA_MATVEC_N(N, UNROLL)                                                                    \
    UNROLL for (int i = 0; i < (N); ++i)                                                           \
    {                                                                                              \
        double acc = 0.0;                                                                          \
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

/* y = M x for a row-major n x n matrix. */
EHA_INLINE void eha_matvec(int n, const double *m, const double *x, double *y)
{
    switch (n) {
    case 2:
        EHA_MATVEC_N(2, EHA_UNROLL) break;
    case 3:
        EHA_MATVEC_N(3, EHA_UNROLL) break;
    case 4:
        EHA_MATVEC_N(4, EHA_UNROLL) break;
    default:
        EHA_MATVEC_N(n, ) break;
    }
}

EHA_INLINE double eha_dot(int n, const double *a, const double *b)
{
    double acc = 0.0;
    switch (n) {
    case 2:
        EHA_DOT_N(2, EHA_UNROLL) break;
    case 3:
        EHA_DOT_N(3, EHA_UNROLL) break;
    case 4:
        EHA_DOT_N(4, EHA_UNROLL) break;
    default:
        EHA_DOT_N(n, ) break;
    }
    return acc;
}

#endif
