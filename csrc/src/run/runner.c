#include "eha/run/runner.h"

#include <math.h>

#include "common/internal.h"
#include "control/kernels.h"
#include "plant/kernels.h"

/* The log stores of one sample (each signal only if asked for). */
EHA_INLINE void log_sample(eha_log_t *log, size_t k, double y, double y_true,
                           const eha_controller_t *ctl)
{
    if (!log) {
        return;
    }
    if (log->y_meas)
        log->y_meas[k] = y;
    if (log->y_true)
        log->y_true[k] = y_true;
    if (log->u)
        log->u[k] = ctl->u;
    if (log->u_raw)
        log->u_raw[k] = ctl->u_raw;
    if (log->v)
        log->v[k] = ctl->v;
    if (log->r)
        log->r[k] = ctl->r;
    if (log->s)
        log->s[k] = ctl->s;
}

EHA_INLINE size_t ahead(size_t k, size_t preview, size_t n)
{
    return (k + preview < n) ? k + preview : n - 1;
}

eha_status_t eha_run(eha_controller_t *ctl, const eha_plant_t *plant, const double *ref, size_t n,
                     eha_log_t *log)
{
    if (!ctl || !plant || !plant->measure || !plant->position || !plant->step || (!ref && n > 0)) {
        return EHA_ERR_ARG;
    }
    const size_t preview = (size_t)ctl->ff.preview;
    for (size_t k = 0; k < n; ++k) {
        const double y_true = plant->position(plant->self);
        const double y = plant->measure(plant->self);
        if (!isfinite(y)) {
            return EHA_ERR_UNSTABLE;
        }
        const double u =
            (double)eha_controller_step(ctl, (eha_real_t)y, (eha_real_t)ref[ahead(k, preview, n)]);
        plant->step(plant->self, u);
        log_sample(log, k, y, y_true, ctl);
    }
    return EHA_OK;
}

/* The linear loop with its shape as arguments: constants where the dispatch below passes them. */
EHA_INLINE eha_status_t linear_loop(eha_controller_t *ctl, eha_plant_linear_t *p, const double *ref,
                                    size_t n, eha_log_t *log, int kind, int order, int mode,
                                    int plant_order, int has_noise, int has_quant, int ff_shape,
                                    int extras)
{
    /* the learned correction and the compensation are out-of-line calls: where the controller
     * has neither, they are left out of the loop (one = NULL), so that no call's possible
     * clobber makes the loop reload the parameters every sample */
    eha_controller_t *one = extras ? ctl : NULL;
    eha_ctl_shape_t sh = eha_ctl_shape_of(ctl);
    eha_ff_shape_fix(&sh, ff_shape);
    const eha_ctl_lanes_t c = eha_ctl_lanes_of(ctl);
    const size_t preview = (size_t)sh.preview;
    for (size_t k = 0; k < n; ++k) {
        const double y_true = p->y;
        const double z = has_noise ? eha_rng_normal(&p->rng) : 0.0;
        double y;
        eha_sensor_k(1, has_noise, has_quant, &p->noise_std, &p->quant, &y_true, &z, &y);
        if (!isfinite(y)) {
            return EHA_ERR_UNSTABLE;
        }
        const eha_real_t yr = (eha_real_t)y, ra = (eha_real_t)ref[ahead(k, preview, n)];
        eha_controller_k(&sh, &c, 1, kind, order, mode, one, &yr, &ra);
        const double u = (double)ctl->u;
        eha_linear_k(1, plant_order, p->phi, p->gamma, p->psi, &p->u_min, &p->u_max, &p->deadband,
                     p->x, &p->y, &u);
        log_sample(log, k, y, y_true, ctl);
    }
    return EHA_OK;
}

#define LINEAR_FF(KIND, ORDER, MODE, PORDER, NOISE, QUANT)                                         \
    (ff_shape == EHA_FF_SHAPE_ZPETC ? linear_loop(ctl, p, ref, n, log, KIND, ORDER, MODE, PORDER,  \
                                                  NOISE, QUANT, EHA_FF_SHAPE_ZPETC, 0)             \
                                    : linear_loop(ctl, p, ref, n, log, KIND, ORDER, MODE, PORDER,  \
                                                  NOISE, QUANT, EHA_FF_SHAPE_RUNTIME, 0))

#define LINEAR_SENSOR(KIND, ORDER, MODE, PORDER)                                                   \
    (p->noise_std > 0.0 ? (p->quant > 0.0 ? LINEAR_FF(KIND, ORDER, MODE, PORDER, 1, 1)             \
                                          : LINEAR_FF(KIND, ORDER, MODE, PORDER, 1, 0))            \
                        : (p->quant > 0.0 ? LINEAR_FF(KIND, ORDER, MODE, PORDER, 0, 1)             \
                                          : LINEAR_FF(KIND, ORDER, MODE, PORDER, 0, 0)))

eha_status_t eha_run_linear(eha_controller_t *ctl, eha_plant_linear_t *p, const double *ref,
                            size_t n, eha_log_t *log)
{
    if (!ctl || !p || (!ref && n > 0)) {
        return EHA_ERR_ARG;
    }
    if (ctl->ext_on) {
        /* the scheduled chain steps outside the lane kernels (eha_controller_step) */
        const eha_plant_t plant = eha_plant_linear_interface(p);
        return eha_run(ctl, &plant, ref, n, log);
    }
    const int mode = (int)ctl->sfb.mode;
    const eha_ctl_shape_t sh = eha_ctl_shape_of(ctl);
    const int ff_shape = eha_ff_shape_of(&sh);
    /* The paper's cases as constants (third-order model and plant; DSMC, LQR, boundary layer;
     * the ZPETC feedforward); anything else through the same loop with its shape read at run
     * time. */
    if (ctl->kind == EHA_CTRL_STATE && ctl->obs.n == 3 && p->n == 3 && !ctl->ilc_on &&
        !ctl->comp_on) {
        switch (mode) {
        case EHA_SWITCH_SIGN:
            return LINEAR_SENSOR(EHA_CTRL_STATE, 3, EHA_SWITCH_SIGN, 3);
        case EHA_SWITCH_NONE:
            return LINEAR_SENSOR(EHA_CTRL_STATE, 3, EHA_SWITCH_NONE, 3);
        case EHA_SWITCH_BOUNDARY:
            return LINEAR_SENSOR(EHA_CTRL_STATE, 3, EHA_SWITCH_BOUNDARY, 3);
        default:
            break;
        }
    }
    return linear_loop(ctl, p, ref, n, log, ctl->kind, ctl->obs.n, mode, p->n, p->noise_std > 0.0,
                       p->quant > 0.0, EHA_FF_SHAPE_RUNTIME, 1);
}

eha_status_t eha_run_twin(eha_controller_t *ctl, eha_twin_t *t, const double *ref, size_t n,
                          eha_log_t *log)
{
    if (!ctl || !t || (!ref && n > 0)) {
        return EHA_ERR_ARG;
    }
    const size_t preview = (size_t)ctl->ff.preview;
    for (size_t k = 0; k < n; ++k) {
        const double y_true = eha_twin_position(t);
        const double y = eha_twin_measure(t);
        if (!isfinite(y)) {
            return EHA_ERR_UNSTABLE;
        }
        const double u =
            (double)eha_controller_step(ctl, (eha_real_t)y, (eha_real_t)ref[ahead(k, preview, n)]);
        eha_twin_step(t, u);
        log_sample(log, k, y, y_true, ctl);
    }
    return EHA_OK;
}
