/**
 * @file feedforward.h
 * @brief Feedforward filter with reference preview (ZPETC and friends).
 *
 * v(k) = [b(z^-1) / a(z^-1)] r(k + P)
 *      = (sum_i b_i r(k+P-i) - sum_{j>=1} a_j v(k-j)) / a_0
 *
 * The caller hands in the previewed sample r(k+P) at every step; the block
 * keeps the last P+1 references so that r(k), the reference of the current
 * sample, is available to the feedback law.  P = 0 with b = a = {1} is a
 * pass-through (no feedforward).
 */
#ifndef EHA_CONTROL_FEEDFORWARD_H
#define EHA_CONTROL_FEEDFORWARD_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

#define EHA_FF_HIST (EHA_MAX_FF_COEFS + EHA_MAX_PREVIEW)

typedef struct {
    int nb, na;                     /**< coefficient counts */
    int preview;                    /**< P, samples */
    eha_real_t b[EHA_MAX_FF_COEFS]; /**< numerator, z^-1 powers */
    eha_real_t a[EHA_MAX_FF_COEFS]; /**< denominator, a[0] != 0 */
    double dc_gain;                 /**< b(1)/a(1), for reset */
    eha_real_t inv_a0;              /**< 1 / a[0] */
    /* Histories as rings stored twice over (slot i and i + len hold the same value), so that
     * the newest-first window starting at pos is contiguous and a step writes two slots
     * instead of shifting the whole history. */
    int rlen, rpos;                        /**< max(nb, P + 1); r(k+P-i) is rbuf[rpos + i] */
    int vlen, vpos;                        /**< max(na - 1, 1); v(k-1-j) is vbuf[vpos + j] */
    eha_real_t rbuf[2 * EHA_FF_HIST];      /**< reference history */
    eha_real_t vbuf[2 * EHA_MAX_FF_COEFS]; /**< output history */
} eha_ff_t;

/** Check and copy the filter; the filter must have a(1) != 0. */
eha_status_t eha_ff_init(eha_ff_t *ff, int nb, const double *b, int na, const double *a,
                         int preview);

/** Fill the history as if r had been r0 forever (v at its steady state). */
void eha_ff_reset(eha_ff_t *ff, double r0);

/**
 * Take r(k+P), return v(k).  If r_now is not NULL it receives r(k).
 */
eha_real_t eha_ff_step(eha_ff_t *ff, eha_real_t r_ahead, eha_real_t *r_now);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_FEEDFORWARD_H */
