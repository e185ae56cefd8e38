/*
 * track: a controller exported by `ehatrack export` run against its own design model.
 *
 *   track REFERENCE > log.txt
 *
 * REFERENCE is a text file with one reference position (mm) per line, one per sample.  The
 * controller (the header given as EHA_SPEC_HEADER, its config EHA_SPEC_SYMBOL) runs in closed
 * loop with the linear plant of its design model (the model the header's observer holds: eq.
 * (10) for the paper's designs) through the library's batch runner, starting at rest at the
 * first reference; one line per sample: "k y u" (mm, V).  It is what
 * ehatrack.runtime.simulate(spec, LinearPlant(spec.model), r) computes.
 *
 * Built against an installed ehatrack: see CMakeLists.txt beside it (find_package), or
 *   cc -DEHA_SPEC_HEADER='"dsmc_config.h"' -DEHA_SPEC_SYMBOL=EHA_CONFIG_DSMC track.c \
 *      $(pkg-config --cflags --libs eharuntime)
 */
#include <stdio.h>
#include <stdlib.h>

#include "eha/control/controller.h"
#include "eha/plant/linear.h"
#include "eha/run/runner.h"

#include EHA_SPEC_HEADER

static double *read_reference(const char *path, size_t *n)
{
    FILE *f = fopen(path, "r");
    size_t cap = 1024, k = 0;
    double *r = malloc(cap * sizeof(double));
    if (!f || !r) {
        free(r);
        if (f) {
            fclose(f);
        }
        return NULL;
    }
    while (fscanf(f, "%lf", &r[k]) == 1) {
        if (++k == cap) {
            double *more = realloc(r, 2 * cap * sizeof(double));
            if (!more) {
                break;
            }
            r = more;
            cap *= 2;
        }
    }
    fclose(f);
    *n = k;
    return r;
}

int main(int argc, char **argv)
{
    const eha_controller_config_t *cfg = &EHA_SPEC_SYMBOL;
    size_t n = 0;
    double *ref = argc == 2 ? read_reference(argv[1], &n) : NULL;
    if (!ref || n == 0) {
        fprintf(stderr, "usage: track REFERENCE (one position per line, mm)\n");
        return 2;
    }
    static eha_controller_t ctl;
    static eha_plant_linear_t plant;
    if (eha_controller_init(&ctl, cfg) != EHA_OK ||
        eha_plant_linear_init(&plant, cfg->n, cfg->phi, cfg->gamma, cfg->psi, -10.0, 10.0, 0.0, 0.0,
                              0.0, 0) != EHA_OK) {
        fprintf(stderr, "track: the exported configuration is refused by the library\n");
        return 2;
    }
    double x0[EHA_MAX_ORDER];
    for (int i = 0; i < cfg->n; ++i) {
        x0[i] = cfg->x_eq[i] * ref[0]; /* at rest at the first reference */
    }
    eha_plant_linear_reset(&plant, x0);
    eha_controller_reset(&ctl, ref[0], ref[0]);
    double *y = malloc(n * sizeof(double)), *u = malloc(n * sizeof(double));
    eha_log_t log = {y, NULL, u, NULL, NULL, NULL, NULL};
    const eha_plant_t iface = eha_plant_linear_interface(&plant);
    const int status = y && u ? eha_run(&ctl, &iface, ref, n, &log) : EHA_ERR_ARG;
    for (size_t k = 0; status == EHA_OK && k < n; ++k) {
        printf("%zu %.17g %.17g\n", k, y[k], u[k]);
    }
    free(y);
    free(u);
    free(ref);
    return status == EHA_OK ? 0 : 1;
}
