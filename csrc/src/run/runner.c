#include "eha/run/runner.h"

#include <math.h>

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
        const size_t ka = (k + preview < n) ? k + preview : n - 1;
        const double u = eha_controller_step(ctl, y, ref[ka]);
        plant->step(plant->self, u);
        if (log) {
            if (log->y_meas)
                log->y_meas[k] = y;
            if (log->y_true)
                log->y_true[k] = y_true;
            if (log->u)
                log->u[k] = u;
            if (log->u_raw)
                log->u_raw[k] = ctl->u_raw;
            if (log->v)
                log->v[k] = ctl->v;
            if (log->r)
                log->r[k] = ctl->r;
            if (log->s)
                log->s[k] = ctl->s;
        }
    }
    return EHA_OK;
}
