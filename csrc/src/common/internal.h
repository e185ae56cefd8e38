/* Small helpers shared by the blocks; not part of the public API. */
#ifndef EHA_INTERNAL_H
#define EHA_INTERNAL_H

#include <math.h>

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
 * them; the dispatch on n is perfectly predictable inside a run. */
#define EHA_MATVEC_N(N)                                                                            \
    for (int i = 0; i < (N); ++i) {                                                                \
        double acc = 0.0;                                                                          \
        for (int j = 0; j < (N); ++j) {                                                            \
            acc += m[i * (N) + j] * x[j];                                                          \
        }                                                                                          \
        y[i] = acc;                                                                                \
    }
#define EHA_DOT_N(N)                                                                               \
    for (int i = 0; i < (N); ++i) {                                                                \
        acc += a[i] * b[i];                                                                        \
    }

/* y = M x for a row-major n x n matrix. */
static inline void eha_matvec(int n, const double *m, const double *x, double *y)
{
    switch (n) {
    case 2:
        EHA_MATVEC_N(2) break;
    case 3:
        EHA_MATVEC_N(3) break;
    case 4:
        EHA_MATVEC_N(4) break;
    default:
        EHA_MATVEC_N(n) break;
    }
}

static inline double eha_dot(int n, const double *a, const double *b)
{
    double acc = 0.0;
    switch (n) {
    case 2:
        EHA_DOT_N(2) break;
    case 3:
        EHA_DOT_N(3) break;
    case 4:
        EHA_DOT_N(4) break;
    default:
        EHA_DOT_N(n) break;
    }
    return acc;
}

#endif
