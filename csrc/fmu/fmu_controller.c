/* A controller spec (control/controller.h) as an FMI 2.0 co-simulation model.
 *
 * The design (model, gains, feedforward filter) is the spec's, compiled in from its exported
 * header (config.h, the same text `ehatrack export SPEC -o FILE.h` writes); the parameters of
 * the model description (limits, switching gain, PID gains, start position) override its
 * fields, listed in the generated table FMU_CONFIG_FIELDS.  A communication step is one
 * sample Ts: at its start the controller reads y(k) and r(k + P) and computes u(k), which it
 * holds over the step (the output after fmi2DoStep).  A master that steps the controller
 * before the plant (Gauss-Seidel) reproduces the runtime's sampled loop, eha_run(). */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "eha/control/controller.h"
#include "fmu_generated.h"
#include "fmu_model.h"

struct fmu_model {
    eha_controller_t ctl;
};

size_t fmu_model_size(void)
{
    return sizeof(struct fmu_model);
}

static void outputs(const fmu_model_t *m, double *v)
{
    v[VR_u] = m->ctl.u;
    v[VR_u_raw] = m->ctl.u_raw;
    v[VR_v] = m->ctl.v;
    v[VR_r] = m->ctl.r;
    v[VR_s] = m->ctl.s;
    v[VR_fault] = m->ctl.safety.fault;
}

const char *fmu_model_init(fmu_model_t *m, double *v)
{
    eha_controller_config_t cfg = FMU_CONFIG;
    for (size_t i = 0; i < sizeof FMU_CONFIG_FIELDS / sizeof FMU_CONFIG_FIELDS[0]; ++i) {
        *(double *)(void *)((char *)&cfg + FMU_CONFIG_FIELDS[i].offset) =
            v[FMU_CONFIG_FIELDS[i].vr];
    }
    if (!(cfg.u_min < cfg.u_max)) {
        return "u_min must be below u_max";
    }
    if (!(cfg.u_fault >= cfg.u_min && cfg.u_fault <= cfg.u_max)) {
        return "u_fault must lie within [u_min, u_max]";
    }
    if (!(cfg.y_min < cfg.y_max)) {
        return "y_min must be below y_max";
    }
    const eha_status_t st = eha_controller_init(&m->ctl, &cfg);
    if (st != EHA_OK) {
        return st == EHA_ERR_ARG ? "eha_controller_init: a size or kind out of range"
                                 : "eha_controller_init: an invalid or inconsistent value";
    }
    eha_controller_reset(&m->ctl, v[VR_y_start], v[VR_r_start]);
    outputs(m, v);
    return NULL;
}

const char *fmu_model_step(fmu_model_t *m, double *v, double t, double h)
{
    (void)t;
    if (fabs(h - FMU_TS) > 1e-9 * FMU_TS) {
        return "the controller samples at Ts: the communication step must be Ts";
    }
    (void)eha_controller_step(&m->ctl, v[VR_y], v[VR_r_preview]);
    outputs(m, v);
    return NULL;
}
