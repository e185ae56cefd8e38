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

/* y = M x for a row-major n x n matrix. */
static inline void eha_matvec(int n, const double *m, const double *x,
                              double *y)
{
    for (int i = 0; i < n; ++i) {
        double acc = 0.0;
        for (int j = 0; j < n; ++j) {
            acc += m[i * n + j] * x[j];
        }
        y[i] = acc;
    }
}

static inline double eha_dot(int n, const double *a, const double *b)
{
    double acc = 0.0;
    for (int i = 0; i < n; ++i) {
        acc += a[i] * b[i];
    }
    return acc;
}

#endif
