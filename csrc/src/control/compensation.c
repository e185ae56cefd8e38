#include "eha/control/compensation.h"

#include <math.h>
#include <string.h>

#include "common/internal.h"

static eha_real_t ramp(eha_real_t x)
{
    const eha_real_t one = 1;
    return x > one ? one : (x < -one ? -one : x);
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
    const double cfg[4] = { d_db, w_db, f_c, w_v };
    eha_real_t r[4];
    if (!eha_to_real(r, cfg, 4) || (r[0] > 0 && !(r[1] > 0)) || (r[2] > 0 && !(r[3] > 0))) {
        return EHA_ERR_VALUE; /* a width that rounds to 0 where its amplitude is used */
    }
    cp->d_db = r[0];
    cp->w_db = r[1];
    cp->f_c = r[2];
    cp->w_v = r[3];
    return EHA_OK;
}

void eha_comp_reset(eha_comp_t *cp, double r0)
{
    cp->r_prev = (eha_real_t)r0;
    cp->out = 0;
}

eha_real_t eha_comp_step(eha_comp_t *cp, eha_real_t u_nom, eha_real_t r_ahead)
{
    const eha_real_t dr = r_ahead - cp->r_prev;
    cp->r_prev = r_ahead;
    eha_real_t c = 0;
    if (cp->d_db > 0) {
        c += cp->d_db * ramp(u_nom / cp->w_db);
    }
    if (cp->f_c > 0) {
        c += cp->f_c * ramp(dr / cp->w_v);
    }
    cp->out = c;
    return cp->out;
}

int eha_comp_active(const eha_comp_t *cp)
{
    return cp->d_db > 0 || cp->f_c > 0;
}
