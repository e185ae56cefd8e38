/**
 * @file sfb.h
 * @brief State feedback with sliding-mode switching (DSMC, LQR).
 *
 * State feedback in the 2-DOF structure (DSMC eq. 19, LQR with K_sw = 0):
 *   x_d(k+1) = Phi_cl x_d(k) + Gamma v(k)       nominal desired state
 *   s(k)     = C (xhat(k) - x_d(k))              sliding variable
 *   u(k)     = v(k) - K xhat(k) - K_sw sw(s(k))
 * with sw = sign (sign(0) = 0), the boundary layer sat(s / phi), or the
 * power-rate law |s|^alpha sign(s) (0 < alpha < 1), which shrinks the
 * switching as s approaches zero.
 * On the nominal plant with xhat = x_d the feedback part is exactly zero.
 */
#ifndef EHA_CONTROL_SFB_H
#define EHA_CONTROL_SFB_H

#include "eha/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    EHA_SWITCH_NONE = 0,     /**< plain state feedback (LQR) */
    EHA_SWITCH_SIGN = 1,     /**< sign(s), sign(0) = 0 */
    EHA_SWITCH_BOUNDARY = 2, /**< sat(s / phi) */
    EHA_SWITCH_POWER = 3     /**< |s|^alpha sign(s), alpha = phi in (0, 1) */
} eha_switch_t;

typedef struct {
    int n;
    eha_real_t k[EHA_MAX_ORDER]; /**< state gain K, V per state unit */
    eha_real_t c[EHA_MAX_ORDER]; /**< sliding surface C */
    eha_real_t k_sw;             /**< switching gain, V */
    eha_real_t phi_bl;           /**< boundary width, or power-law exponent */
    eha_switch_t mode;
    eha_real_t phi_cl[EHA_MAX_ORDER * EHA_MAX_ORDER]; /**< Phi - Gamma K, row-major */
    eha_real_t gamma[EHA_MAX_ORDER];
    eha_real_t xd[EHA_MAX_ORDER]; /**< x_d(k) */
    eha_real_t s;                 /**< last sliding variable */
} eha_sfb_t;

eha_status_t eha_sfb_init(eha_sfb_t *law, int n, const double *k, const double *c, double k_sw,
                          eha_switch_t mode, double phi_bl, const double *phi_cl,
                          const double *gamma);

/** Desired state to xd0 (NULL: zero). */
void eha_sfb_reset(eha_sfb_t *law, const double *xd0);

/** u(k) from xhat(k) and v(k); advances x_d. */
eha_real_t eha_sfb_step(eha_sfb_t *law, const eha_real_t *xhat, eha_real_t v);

#ifdef __cplusplus
}
#endif

#endif /* EHA_CONTROL_SFB_H */
