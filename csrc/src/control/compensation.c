#include "eha/control/compensation.h"

#include <math.h>
#include <string.h>

static double ramp(double x)
{
    return x > 1.0 ? 1.0 : (x < -1.0 ? -1.0 : x);
}

eha_status_t eha_comp_init(eha_comp_t *cp, double d_db, double w_db, double f_c, double w_v)
{
    if (!cp) {
        return EHA_ERR_ARG;
    }
    /* a width must be positive where its amplitude is (an unused one: finite, >= 0) */
    if (!isfinite(d_db) || !isfinite(w_db) || !isfinite(f_c) || !isfinite(w_v) || d_db < 0.0 ||
        f_c < 0.0 || w_db < 0.0 || w_v < 0.0 || (d_db > 0.0 && w_db == 0.0) ||
        (f_c > 0.0 && w_v == 0.0)) {
        return EHA_ERR_VALUE;
    }
    memset(cp, 0, sizeof(*cp));
    cp->d_db = d_db;
    cp->w_db = w_db;
    cp->f_c = f_c;
    cp->w_v = w_v;
    return EHA_OK;
}

void eha_comp_reset(eha_comp_t *cp, double r0)
{
    cp->r_prev = r0;
    cp->out = 0.0;
}

double eha_comp_step(eha_comp_t *cp, double u_nom, double r_ahead)
{
    const double dr = r_ahead - cp->r_prev;
    cp->r_prev = r_ahead;
    double c = 0.0;
    if (cp->d_db > 0.0) {
        c += cp->d_db * ramp(u_nom / cp->w_db);
    }
    if (cp->f_c > 0.0) {
        c += cp->f_c * ramp(dr / cp->w_v);
    }
    cp->out = c;
    return cp->out;
}

int eha_comp_active(const eha_comp_t *cp)
{
    return cp->d_db > 0.0 || cp->f_c > 0.0;
}
