/* The nonlinear twin (plant/twin.h) as an FMI 2.0 co-simulation model.
 *
 * Parameters are the twin file's keys in its units (supply_bar, mass_kg, ...); the generated
 * table FMU_TWIN_FIELDS says which field of eha_twin_params_t each one sets and its factor to SI
 * (from ehatrack.twin.params.SCHEMA).  Bore and rod give the two areas as in
 * TwinParams.area_a_m2 / area_b_m2.  The twin is sampled: a communication step is a whole
 * number of its samples, each the same eha_twin_step(u) the runtime's runner takes, with the
 * sensor read once per sample after it, as eha_run() does. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "eha/plant/twin.h"
#include "fmu_generated.h"
#include "fmu_model.h"

struct fmu_model {
    eha_twin_t twin;
};

size_t fmu_model_size(void)
{
    return sizeof(struct fmu_model);
}

static void outputs(fmu_model_t *m, double *v, double y)
{
    double x[EHA_TWIN_NSTATE + 1];
    eha_twin_get_state(&m->twin, x);
    v[VR_y] = y;
    v[VR_position] = 1000.0 * x[2];
    v[VR_velocity] = 1000.0 * x[3];
    v[VR_p_a] = x[4] * 1e-5;
    v[VR_p_b] = x[5] * 1e-5;
    v[VR_spool] = x[0];
}

const char *fmu_model_init(fmu_model_t *m, double *v)
{
    eha_twin_params_t p;
    memset(&p, 0, sizeof p);
    for (size_t i = 0; i < sizeof FMU_TWIN_FIELDS / sizeof FMU_TWIN_FIELDS[0]; ++i) {
        const fmu_twin_field_t *f = &FMU_TWIN_FIELDS[i];
        char *at = (char *)&p + f->offset;
        const double x = v[f->vr];
        if (f->kind == FIELD_INT) {
            *(int *)(void *)at = (int)x;
        } else if (f->kind == FIELD_U64) {
            *(uint64_t *)(void *)at = (uint64_t)x;
        } else {
            *(double *)(void *)at = x * f->to_si;
        }
    }
    const double pi = 3.141592653589793;
    const double bore = v[VR_bore_mm] * 1e-3, rod = v[VR_rod_mm] * 1e-3;
    p.a_a = pi / 4.0 * (bore * bore);
    p.a_b = p.a_a - pi / 4.0 * (rod * rod);
    if (!(v[VR_rod_mm] < v[VR_bore_mm])) {
        return "rod_mm must be smaller than bore_mm";
    }
    if (!(v[VR_delay_s] <= v[VR_sample_time_s])) {
        return "delay_s must be at most sample_time_s";
    }
    if (!(v[VR_static_n] >= v[VR_coulomb_n])) {
        return "static_n (Stribeck peak) must be at least coulomb_n";
    }
    if (!(v[VR_y_start] >= 0.0 && v[VR_y_start] <= v[VR_stroke_mm])) {
        return "y_start must lie within the stroke [0, stroke_mm]";
    }
    if (eha_twin_init(&m->twin, &p) != EHA_OK) {
        return "eha_twin_init: an inconsistent or extreme combination of parameters";
    }
    eha_twin_reset(&m->twin, v[VR_y_start]);
    outputs(m, v, eha_twin_measure(&m->twin));
    return NULL;
}

const char *fmu_model_step(fmu_model_t *m, double *v, double t, double h)
{
    (void)t;
    const double ts = m->twin.p.ts;
    const double n = floor(h / ts + 0.5);
    if (n < 1.0 || fabs(n * ts - h) > 1e-9 * ts || n > 1e9) {
        return "the twin steps in whole samples of sample_time_s: h must be a multiple of it";
    }
    double y = v[VR_y];
    for (long k = 0; k < (long)n; ++k) {
        eha_twin_step(&m->twin, v[VR_u]);
        y = eha_twin_measure(&m->twin);
    }
    outputs(m, v, y);
    return NULL;
}
