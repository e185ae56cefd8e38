#include "eha/control/valve.h"

#include <string.h>

#include "common/internal.h"

eha_status_t eha_valve_init(eha_valve_t *v, double edge0, double edge_max, int ramp,
                            double rate_edge, double rate_gain, double margin, int tail)
{
    if (!v) {
        return EHA_ERR_ARG;
    }
    if (!isfinite(edge0) || !isfinite(edge_max) || !(edge0 >= 0.0) || !(edge_max >= edge0) ||
        ramp < 1 || tail < 1 || !(rate_edge >= 0.0 && rate_edge <= 1.0) ||
        !(rate_gain >= 0.0 && rate_gain <= 1.0) || !(margin >= 0.0 && isfinite(margin))) {
        return EHA_ERR_VALUE;
    }
    memset(v, 0, sizeof(*v));
    const double cfg[7] = { edge0,     edge_max, 1.0 / (double)ramp, rate_edge,
                            rate_gain, margin,   1.0 / (double)tail };
    eha_real_t r[7];
    if (!eha_to_real(r, cfg, 7)) {
        return EHA_ERR_VALUE;
    }
    v->edge0 = r[0];
    v->edge_max = r[1];
    v->inv_ramp = r[2];
    v->rate_e = r[3];
    v->rate_g = r[4];
    v->margin = r[5];
    v->alpha = r[6];
    v->tail = tail;
    eha_valve_forget(v);
    return EHA_OK;
}

void eha_valve_reset(eha_valve_t *v)
{
    v->phase = 0;
    v->len = 0;
    v->c = v->edge * (eha_real_t)v->side;
    v->g_now = 0;
    v->fb_avg = v->u_avg = v->fb_hold = 0;
    v->have_hold = 0;
    v->n = v->su = v->suu = v->sf = v->sfu = 0;
}

void eha_valve_forget(eha_valve_t *v)
{
    v->edge = v->edge0;
    v->side = 0;
    v->gain[0] = v->gain[1] = 0;
    v->updates = v->crossings = 0;
    eha_valve_reset(v);
}

static eha_real_t clamp_r(eha_real_t x, eha_real_t lo, eha_real_t hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* What the phase that ends taught: the hold's side and residual, a crossing's edge, a move's gain. */
static void end_phase(eha_valve_t *v)
{
    const eha_real_t half = EHA_REAL(0.5);
    if (v->len < v->tail) {
        return; /* too short for its tail mean to say anything */
    }
    if (v->phase == 0) {
        v->fb_hold = v->fb_avg;
        v->have_hold = 1;
        if (v->edge > 0 && eha_fabs_r(v->u_avg) > half * v->edge) {
            v->side = v->u_avg > 0 ? 1 : -1;
        }
        return;
    }
    const eha_real_t d = (eha_real_t)v->phase;
    if (v->have_hold && v->side != 0 && v->phase != v->side) {
        const eha_real_t short_by = (v->fb_avg - v->fb_hold) / (EHA_REAL(2.0) * d);
        v->edge = clamp_r(v->edge + v->rate_e * (short_by - v->margin), 0, v->edge_max);
        ++v->updates;
        ++v->crossings;
    }
    const eha_real_t var = v->n * v->suu - v->su * v->su;
    if (v->n >= 2 && var > 0) {
        const eha_real_t beta = (v->n * v->sfu - v->sf * v->su) / var;
        eha_real_t *g = &v->gain[v->phase > 0 ? 0 : 1];
        const eha_real_t one = 1;
        *g = clamp_r((one + *g) * (one + v->rate_g * beta) - one, EHA_REAL(EHA_VALVE_G_MIN),
                     EHA_REAL(EHA_VALVE_G_MAX));
        ++v->updates;
    }
}

eha_real_t eha_valve_step(eha_valve_t *v, int dir, eha_real_t u_ff, eha_real_t fb)
{
    if (dir != v->phase) {
        end_phase(v);
        v->phase = dir;
        v->len = 0;
        v->fb_avg = fb;
        v->n = v->su = v->suu = v->sf = v->sfu = 0;
    }
    if (v->len < v->tail) {
        ++v->len;
    }
    const int side = dir != 0 ? dir : v->side;
    const eha_real_t target = v->edge * (eha_real_t)side;
    const eha_real_t rate = EHA_REAL(2.0) * v->edge * v->inv_ramp;
    v->c += clamp_r(target - v->c, -rate, rate);
    v->g_now = dir > 0 ? v->gain[0] : (dir < 0 ? v->gain[1] : 0);
    v->fb_avg += v->alpha * (fb - v->fb_avg);
    if (dir != 0) {
        v->n += 1;
        v->su += u_ff;
        v->suu += u_ff * u_ff;
        v->sf += fb;
        v->sfu += fb * u_ff;
    }
    return v->c + (EHA_REAL(1.0) + v->g_now) * (u_ff + fb);
}

eha_real_t eha_valve_opening(eha_valve_t *v, eha_real_t u_applied)
{
    v->u_avg += v->alpha * (u_applied - v->u_avg);
    if (v->phase == 0 && v->side == 0) {
        /* a hold on a side not yet known: the offset heads for 0 and the loop finds the edge by
         * itself, as a loop without compensation; the model's input is the law's command */
        return u_applied - v->c;
    }
    const eha_real_t e = v->edge;
    const eha_real_t op = u_applied > e ? u_applied - e : (u_applied < -e ? u_applied + e : 0);
    return op / (EHA_REAL(1.0) + v->g_now);
}
