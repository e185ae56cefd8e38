#include "eha/run/batch.h"

#include <math.h>
#include <string.h>

#include "common/internal.h"
#include "control/kernels.h"
#include "plant/kernels.h"
#include "plant/twin_kernels.h"

#define BL EHA_BATCH_LANES

#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
#define HAVE_AVX2_PATH 1
#else
#define HAVE_AVX2_PATH 0
#endif

eha_status_t eha_batch_init(eha_batch_t *b, int plant_kind, int isa)
{
    if (!b || (plant_kind != EHA_BATCH_PLANT_LINEAR && plant_kind != EHA_BATCH_PLANT_TWIN)) {
        return EHA_ERR_ARG;
    }
    if (eha_batch_isa(isa) < 0) {
        return EHA_ERR_ARG;
    }
    memset(b, 0, sizeof(*b));
    b->plant_kind = plant_kind;
    b->isa = isa;
    return EHA_OK;
}

int eha_batch_isa(int isa)
{
    int avx2 = 0;
#if HAVE_AVX2_PATH
    avx2 = __builtin_cpu_supports("avx2") ? 1 : 0;
#endif
    switch (isa) {
    case EHA_BATCH_ISA_AUTO:
        return avx2 ? EHA_BATCH_ISA_AVX2 : EHA_BATCH_ISA_BASELINE;
    case EHA_BATCH_ISA_BASELINE:
        return EHA_BATCH_ISA_BASELINE;
    case EHA_BATCH_ISA_AVX2:
        return avx2 ? EHA_BATCH_ISA_AVX2 : -1;
    default:
        return -1;
    }
}

/* Lane l of a structure of arrays from a serial instance's array (count elements). */
static void to_lane(double *soa, const double *aos, int count, int l)
{
    for (int i = 0; i < count; ++i) {
        soa[i * BL + l] = aos[i];
    }
}

/* The same for the controller's run-time type. */
static void to_lane_r(eha_real_t *soa, const eha_real_t *aos, int count, int l)
{
    for (int i = 0; i < count; ++i) {
        soa[i * BL + l] = aos[i];
    }
}

/* The controller's arrays, field by field: the one list of what a lane holds.  A new block
 * adds its fields to eha_batch_ctl_t, to eha_ctl_lanes_t (control/kernels.h) and here. */
static void load_ctl(eha_batch_ctl_t *c, const eha_controller_t *s, int l)
{
    const int nn = EHA_MAX_ORDER * EHA_MAX_ORDER;
    to_lane_r(c->ff_b, s->ff.b, EHA_MAX_FF_COEFS, l);
    to_lane_r(c->ff_a, s->ff.a, EHA_MAX_FF_COEFS, l);
    to_lane_r(c->ff_inv_a0, &s->ff.inv_a0, 1, l);
    to_lane_r(c->ff_rbuf, s->ff.rbuf, 2 * EHA_FF_HIST, l);
    to_lane_r(c->ff_vbuf, s->ff.vbuf, 2 * EHA_MAX_FF_COEFS, l);
    to_lane_r(c->phi, s->obs.phi, nn, l);
    to_lane_r(c->gamma, s->obs.gamma, EHA_MAX_ORDER, l);
    to_lane_r(c->psi, s->obs.psi, EHA_MAX_ORDER, l);
    to_lane_r(c->m, s->obs.m, EHA_MAX_ORDER, l);
    to_lane_r(c->xhat, s->obs.xhat, EHA_MAX_ORDER, l);
    to_lane_r(c->u_prev, &s->obs.u_prev, 1, l);
    to_lane_r(c->innov, &s->obs.innovation, 1, l);
    to_lane_r(c->k, s->sfb.k, EHA_MAX_ORDER, l);
    to_lane_r(c->c, s->sfb.c, EHA_MAX_ORDER, l);
    to_lane_r(c->k_sw, &s->sfb.k_sw, 1, l);
    to_lane_r(c->phi_bl, &s->sfb.phi_bl, 1, l);
    to_lane_r(c->phi_cl, s->sfb.phi_cl, nn, l);
    to_lane_r(c->sfb_gamma, s->sfb.gamma, EHA_MAX_ORDER, l);
    to_lane_r(c->xd, s->sfb.xd, EHA_MAX_ORDER, l);
    to_lane_r(c->sfb_s, &s->sfb.s, 1, l);
    to_lane_r(c->kp, &s->pid.kp, 1, l);
    to_lane_r(c->ki, &s->pid.ki, 1, l);
    to_lane_r(c->kd, &s->pid.kd, 1, l);
    to_lane_r(c->alpha, &s->pid.alpha, 1, l);
    to_lane_r(c->pid_u_min, &s->pid.u_min, 1, l);
    to_lane_r(c->pid_u_max, &s->pid.u_max, 1, l);
    to_lane_r(c->integ, &s->pid.integ, 1, l);
    to_lane_r(c->e_prev, &s->pid.e_prev, 1, l);
    to_lane_r(c->d, &s->pid.d, 1, l);
    to_lane_r(c->u_min, &s->safety.u_min, 1, l);
    to_lane_r(c->u_max, &s->safety.u_max, 1, l);
    to_lane_r(c->du_max, &s->safety.du_max, 1, l);
    to_lane_r(c->y_min, &s->safety.y_min, 1, l);
    to_lane_r(c->y_max, &s->safety.y_max, 1, l);
    to_lane_r(c->u_fault, &s->safety.u_fault, 1, l);
    to_lane_r(c->safe_u_prev, &s->safety.u_prev, 1, l);
    c->fault[l] = s->safety.fault;
    to_lane_r(c->r, &s->r, 1, l);
    to_lane_r(c->v, &s->v, 1, l);
    to_lane_r(c->s, &s->s, 1, l);
    to_lane_r(c->u_raw, &s->u_raw, 1, l);
    to_lane_r(c->u, &s->u, 1, l);
}

static eha_ctl_lanes_t lanes_of(eha_batch_ctl_t *c)
{
    eha_ctl_lanes_t v;
    v.ff_b = c->ff_b;
    v.ff_a = c->ff_a;
    v.ff_inv_a0 = c->ff_inv_a0;
    v.ff_rbuf = c->ff_rbuf;
    v.ff_vbuf = c->ff_vbuf;
    v.phi = c->phi;
    v.gamma = c->gamma;
    v.psi = c->psi;
    v.m = c->m;
    v.xhat = c->xhat;
    v.u_prev = c->u_prev;
    v.innov = c->innov;
    v.k = c->k;
    v.c = c->c;
    v.k_sw = c->k_sw;
    v.phi_bl = c->phi_bl;
    v.phi_cl = c->phi_cl;
    v.sfb_gamma = c->sfb_gamma;
    v.xd = c->xd;
    v.sfb_s = c->sfb_s;
    v.kp = c->kp;
    v.ki = c->ki;
    v.kd = c->kd;
    v.alpha = c->alpha;
    v.pid_u_min = c->pid_u_min;
    v.pid_u_max = c->pid_u_max;
    v.integ = c->integ;
    v.e_prev = c->e_prev;
    v.d = c->d;
    v.u_min = c->u_min;
    v.u_max = c->u_max;
    v.du_max = c->du_max;
    v.y_min = c->y_min;
    v.y_max = c->y_max;
    v.u_fault = c->u_fault;
    v.safe_u_prev = c->safe_u_prev;
    v.fault = c->fault;
    v.r = c->r;
    v.v = c->v;
    v.s = c->s;
    v.u_raw = c->u_raw;
    v.u = c->u;
    return v;
}

/* The controller's shape must be the first lane's. */
static int same_shape(const eha_batch_ctl_t *c, const eha_controller_t *s)
{
    return c->kind == s->kind && c->n == s->obs.n && c->mode == (int)s->sfb.mode &&
           c->nb == s->ff.nb && c->na == s->ff.na && c->preview == s->ff.preview &&
           c->rlen == s->ff.rlen && c->vlen == s->ff.vlen && c->rpos == s->ff.rpos &&
           c->vpos == s->ff.vpos;
}

static eha_status_t load_controller(eha_batch_t *b, const eha_controller_t *s)
{
    eha_batch_ctl_t *c = &b->ctl;
    if (s->ilc_on || s->comp_on || s->ext_on) {
        return EHA_ERR_ARG; /* their state (learning, compensation, schedule, valve) is not laned */
    }
    if (b->lanes == 0) {
        c->kind = s->kind;
        c->n = s->obs.n;
        c->mode = (int)s->sfb.mode;
        c->nb = s->ff.nb;
        c->na = s->ff.na;
        c->preview = s->ff.preview;
        c->rlen = s->ff.rlen;
        c->vlen = s->ff.vlen;
        c->rpos = s->ff.rpos;
        c->vpos = s->ff.vpos;
    } else if (!same_shape(c, s)) {
        return EHA_ERR_ARG;
    }
    load_ctl(c, s, b->lanes);
    return EHA_OK;
}

eha_status_t eha_batch_load_linear(eha_batch_t *b, const eha_controller_t *ctl,
                                   const eha_plant_linear_t *p)
{
    if (!b || !ctl || !p || b->plant_kind != EHA_BATCH_PLANT_LINEAR || b->lanes >= BL) {
        return EHA_ERR_ARG;
    }
    if (b->lanes > 0 && p->n != b->lin.n) {
        return EHA_ERR_ARG;
    }
    const eha_status_t st = load_controller(b, ctl);
    if (st != EHA_OK) {
        return st;
    }
    eha_batch_linear_t *q = &b->lin;
    const int l = b->lanes;
    q->n = p->n;
    to_lane(q->phi, p->phi, EHA_MAX_ORDER * EHA_MAX_ORDER, l);
    to_lane(q->gamma, p->gamma, EHA_MAX_ORDER, l);
    to_lane(q->psi, p->psi, EHA_MAX_ORDER, l);
    to_lane(q->x, p->x, EHA_MAX_ORDER, l);
    to_lane(q->y, &p->y, 1, l);
    to_lane(q->u_min, &p->u_min, 1, l);
    to_lane(q->u_max, &p->u_max, 1, l);
    to_lane(q->deadband, &p->deadband, 1, l);
    to_lane(q->noise_std, &p->noise_std, 1, l);
    to_lane(q->quant, &p->quant, 1, l);
    q->rng[l] = p->rng;
    b->lanes = l + 1;
    return EHA_OK;
}

/* The twins' arrays as the kernel's lane view. */
static eha_twin_lanes_t twin_lanes(eha_batch_twin_t *w)
{
    eha_twin_lanes_t v;
    v.overlap = w->overlap;
    v.p_s = w->p_s;
    v.p_t = w->p_t;
    v.dp_tr = w->dp_tr;
    v.g_v = w->g_v;
    v.a_a = w->a_a;
    v.a_b = w->a_b;
    v.stroke = w->stroke;
    v.v0_a = w->v0_a;
    v.v0_b = w->v0_b;
    v.beta = w->beta;
    v.c_in = w->c_in;
    v.c_ex = w->c_ex;
    v.f_c = w->f_c;
    v.f_s = w->f_s;
    v.v_s = w->v_s;
    v.v_eps = w->v_eps;
    v.b_v = w->b_v;
    v.f_load = w->f_load;
    v.k_es = w->k_es;
    v.c_es = w->c_es;
    v.k_v = w->k_v;
    v.v_min_a = w->v_min_a;
    v.v_min_b = w->v_min_b;
    v.inv_open = w->inv_open;
    v.inv_mass = w->inv_mass;
    v.h = w->h;
    v.sp_e = w->sp_e;
    v.sp_g = w->sp_g;
    v.sp_gp = w->sp_gp;
    v.sp_gn = w->sp_gn;
    v.n_sub = w->n_sub;
    v.j_delay = w->j_delay;
    v.y = w->y;
    v.u_prev = w->u_prev;
    return v;
}

/* Lane l of the twins' arrays from a serial twin, field by field through its own lane view (the
 * one list of what the kernel reads is eha_twin_lanes_t). */
static void load_twin_lane(eha_batch_twin_t *w, const eha_twin_t *t, int l)
{
    const eha_twin_lanes_t s = eha_twin_lanes_of((eha_twin_t *)t);
    const eha_twin_lanes_t d = twin_lanes(w);
    const struct {
        const double *src;
        const double *dst;
        int count;
    } f[] = {
        { s.overlap, d.overlap, 1 },   { s.p_s, d.p_s, 1 },           { s.p_t, d.p_t, 1 },
        { s.dp_tr, d.dp_tr, 1 },       { s.g_v, d.g_v, 1 },           { s.a_a, d.a_a, 1 },
        { s.a_b, d.a_b, 1 },           { s.stroke, d.stroke, 1 },     { s.v0_a, d.v0_a, 1 },
        { s.v0_b, d.v0_b, 1 },         { s.beta, d.beta, 1 },         { s.c_in, d.c_in, 1 },
        { s.c_ex, d.c_ex, 1 },         { s.f_c, d.f_c, 1 },           { s.f_s, d.f_s, 1 },
        { s.v_s, d.v_s, 1 },           { s.v_eps, d.v_eps, 1 },       { s.b_v, d.b_v, 1 },
        { s.f_load, d.f_load, 1 },     { s.k_es, d.k_es, 1 },         { s.c_es, d.c_es, 1 },
        { s.k_v, d.k_v, 1 },           { s.v_min_a, d.v_min_a, 1 },   { s.v_min_b, d.v_min_b, 1 },
        { s.inv_open, d.inv_open, 1 }, { s.inv_mass, d.inv_mass, 1 }, { s.h, d.h, 1 },
        { s.sp_e, d.sp_e, 4 },         { s.sp_g, d.sp_g, 2 },         { s.sp_gp, d.sp_gp, 2 },
        { s.sp_gn, d.sp_gn, 2 },       { s.y, d.y, EHA_TWIN_NSTATE }, { s.u_prev, d.u_prev, 1 },
    };
    for (size_t i = 0; i < sizeof(f) / sizeof(f[0]); ++i) {
        to_lane((double *)f[i].dst, f[i].src, f[i].count, l);
    }
    w->n_sub[l] = *s.n_sub;
    w->j_delay[l] = *s.j_delay;
}

eha_status_t eha_batch_load_twin(eha_batch_t *b, const eha_controller_t *ctl, const eha_twin_t *t)
{
    if (!b || !ctl || !t || b->plant_kind != EHA_BATCH_PLANT_TWIN || b->lanes >= BL) {
        return EHA_ERR_ARG;
    }
    const eha_status_t st = load_controller(b, ctl);
    if (st != EHA_OK) {
        return st;
    }
    b->twin[b->lanes] = *t;
    load_twin_lane(&b->tw, t, b->lanes);
    b->lanes += 1;
    return EHA_OK;
}

/* Per lane: its reference, its length, its logs, where it stands. */
typedef struct {
    const double *const *ref;
    const size_t *n;
    eha_log_t *log;
    size_t *done;
    int *status;
    size_t n_max;
    int filler;      /* a lane with samples, whose reference the others read once theirs is done */
    int shared;      /* every lane runs the same reference over the same length */
    size_t next_end; /* the first sample at which a live lane has run its whole reference */
    int n_live;
    int live[BL];
} lanes_run_t;

/* The next sample at which a live lane ends. */
static size_t next_end(const eha_batch_t *b, const lanes_run_t *run)
{
    size_t e = (size_t)-1;
    for (int l = 0; l < b->lanes; ++l) {
        if (run->live[l] && run->n[l] < e) {
            e = run->n[l];
        }
    }
    return e;
}

static void end_lane(lanes_run_t *run, int l, int status)
{
    run->live[l] = 0;
    run->status[l] = status;
    run->n_live -= 1;
}

/* The sample-k reference of every lane (a broadcast where the lanes share one); lanes that
 * have run their whole reference stop. */
EHA_INLINE void gather_refs(const eha_batch_t *b, lanes_run_t *run, size_t k, eha_real_t *r_ahead)
{
    if (k >= run->next_end) {
        for (int l = 0; l < b->lanes; ++l) {
            if (run->live[l] && k >= run->n[l]) {
                end_lane(run, l, EHA_OK);
            }
        }
        run->next_end = next_end(b, run);
    }
    const size_t preview = (size_t)b->ctl.preview;
    if (run->shared) {
        const size_t n = run->n[0];
        const eha_real_t r = (eha_real_t)run->ref[0][(k + preview < n) ? k + preview : n - 1];
        for (int l = 0; l < BL; ++l) {
            r_ahead[l] = r;
        }
        return;
    }
    for (int l = 0; l < BL; ++l) {
        const int src = (l < b->lanes && run->n[l] > 0) ? l : run->filler;
        const size_t n = run->n[src];
        const size_t ka = (k + preview < n) ? k + preview : n - 1;
        r_ahead[l] = (eha_real_t)run->ref[src][ka];
    }
}

EHA_INLINE void log_lanes(const eha_batch_t *b, lanes_run_t *run, size_t k, const double *y,
                          const double *y_true)
{
    const eha_batch_ctl_t *c = &b->ctl;
    for (int l = 0; l < b->lanes; ++l) {
        if (!run->live[l]) {
            continue;
        }
        run->done[l] = k + 1;
        eha_log_t *lg = run->log ? &run->log[l] : NULL;
        if (!lg)
            continue;
        if (lg->y_meas)
            lg->y_meas[k] = y[l];
        if (lg->y_true)
            lg->y_true[k] = y_true[l];
        if (lg->u)
            lg->u[k] = (double)c->u[l];
        if (lg->u_raw)
            lg->u_raw[k] = (double)c->u_raw[l];
        if (lg->v)
            lg->v[k] = (double)c->v[l];
        if (lg->r)
            lg->r[k] = (double)c->r[l];
        if (lg->s)
            lg->s[k] = (double)c->s[l];
    }
}

/* A non-finite measurement ends its lane there (as eha_run_linear returns at it): one test
 * over the lanes, the lane-by-lane look only when it fires. */
EHA_INLINE void check_measurements(const eha_batch_t *b, lanes_run_t *run, const double *y)
{
    int bad = 0;
    EHA_LANES(l, BL)
    {
        bad |= !isfinite(y[l]);
    }
    if (!bad) {
        return;
    }
    for (int l = 0; l < b->lanes; ++l) {
        if (run->live[l] && !isfinite(y[l])) {
            end_lane(run, l, EHA_ERR_UNSTABLE);
        }
    }
    run->next_end = next_end(b, run);
}

/* The linear block with its shape as arguments: constants where the dispatch passes them. */
EHA_INLINE void linear_block(eha_batch_t *b, lanes_run_t *run, int kind, int order, int mode,
                             int plant_order, int has_noise, int has_quant, int ff_shape)
{
    eha_batch_ctl_t *cs = &b->ctl;
    eha_batch_linear_t *p = &b->lin;
    eha_ctl_shape_t sh = { cs->kind,    cs->n,    cs->mode, cs->nb,    cs->na,
                           cs->preview, cs->rlen, cs->vlen, &cs->rpos, &cs->vpos };
    eha_ff_shape_fix(&sh, ff_shape);
    const eha_ctl_lanes_t c = lanes_of(cs);
    double y_true[BL], y[BL], z[BL], u[BL];
    eha_real_t r_ahead[BL], yr[BL];
    for (size_t k = 0; k < run->n_max; ++k) {
        gather_refs(b, run, k, r_ahead);
        if (run->n_live == 0) {
            return;
        }
        if (has_noise) {
            for (int l = 0; l < BL; ++l) {
                z[l] = p->noise_std[l] > 0.0 ? eha_rng_normal(&p->rng[l]) : 0.0;
            }
        }
        EHA_LANES(l, BL)
        {
            y_true[l] = p->y[l];
        }
        eha_sensor_k(BL, has_noise, has_quant, p->noise_std, p->quant, y_true, z, y);
        check_measurements(b, run, y);
        EHA_LANES(l, BL)
        {
            yr[l] = (eha_real_t)y[l];
        }
        eha_controller_k(&sh, &c, BL, kind, order, mode, NULL, yr, r_ahead);
        EHA_LANES(l, BL)
        {
            u[l] = (double)cs->u[l];
        }
        eha_linear_k(BL, plant_order, p->phi, p->gamma, p->psi, p->u_min, p->u_max, p->deadband,
                     p->x, p->y, u);
        log_lanes(b, run, k, y, y_true);
    }
}

/* The twin lanes: the controller and the twins' step (eha_twin_step_k) vectorised over the
 * lanes; only the sensors' noise draws and the friction's exp/tanh are lane by lane. */
EHA_INLINE void twin_block(eha_batch_t *b, lanes_run_t *run, int kind, int order, int mode)
{
    eha_batch_ctl_t *cs = &b->ctl;
    eha_batch_twin_t *w = &b->tw;
    eha_ctl_shape_t sh = { cs->kind,    cs->n,    cs->mode, cs->nb,    cs->na,
                           cs->preview, cs->rlen, cs->vlen, &cs->rpos, &cs->vpos };
    const eha_ctl_lanes_t c = lanes_of(cs);
    const eha_twin_lanes_t tl = twin_lanes(w);
    /* lanes past the loaded ones step copies of the first (finite numbers, never read) */
    for (int l = b->lanes; l < BL; ++l) {
        load_twin_lane(w, &b->twin[0], l);
    }
    double y[BL], y_true[BL], u[BL];
    eha_real_t r_ahead[BL], yr[BL];
    for (size_t k = 0; k < run->n_max; ++k) {
        gather_refs(b, run, k, r_ahead);
        if (run->n_live == 0) {
            return;
        }
        EHA_LANES(l, BL)
        {
            y_true[l] = 1000.0 * w->y[EHA_TW_XP * BL + l]; /* eha_twin_position */
        }
        for (int l = 0; l < BL; ++l) {
            const eha_twin_t *t = &b->twin[l];
            y[l] = l < b->lanes
                       ? eha_twin_sense(y_true[l], t->p.noise_std, t->p.quant, &b->twin[l].rng)
                       : y[0];
        }
        check_measurements(b, run, y);
        EHA_LANES(l, BL)
        {
            yr[l] = (eha_real_t)y[l];
        }
        eha_controller_k(&sh, &c, BL, kind, order, mode, NULL, yr, r_ahead);
        EHA_LANES(l, BL)
        {
            u[l] = (double)cs->u[l];
        }
        eha_twin_step_k(BL, &tl, u);
        log_lanes(b, run, k, y, y_true);
    }
}

/* Every block shape the runner knows as constants, then the general one; ISA is the target of
 * the function this is inlined into. */
EHA_INLINE void run_block(eha_batch_t *b, lanes_run_t *run)
{
    const eha_batch_ctl_t *c = &b->ctl;
    if (b->plant_kind == EHA_BATCH_PLANT_TWIN) {
        if (c->kind == EHA_CTRL_STATE && c->n == 3) {
            switch (c->mode) {
            case EHA_SWITCH_SIGN:
                twin_block(b, run, EHA_CTRL_STATE, 3, EHA_SWITCH_SIGN);
                return;
            case EHA_SWITCH_BOUNDARY:
                twin_block(b, run, EHA_CTRL_STATE, 3, EHA_SWITCH_BOUNDARY);
                return;
            case EHA_SWITCH_NONE:
                twin_block(b, run, EHA_CTRL_STATE, 3, EHA_SWITCH_NONE);
                return;
            default:
                break;
            }
        }
        twin_block(b, run, c->kind, c->n, c->mode);
        return;
    }
    int has_noise = 0, has_quant = 0;
    for (int l = 0; l < b->lanes; ++l) {
        has_noise |= b->lin.noise_std[l] > 0.0;
        has_quant |= b->lin.quant[l] > 0.0;
    }
    const eha_ctl_shape_t sh = { c->kind,    c->n,    c->mode, c->nb, c->na,
                                 c->preview, c->rlen, c->vlen, NULL,  NULL };
    if (c->kind == EHA_CTRL_STATE && c->n == 3 && b->lin.n == 3 && !has_quant &&
        eha_ff_shape_of(&sh) == EHA_FF_SHAPE_ZPETC) {
        const int zp = EHA_FF_SHAPE_ZPETC;
        switch (c->mode * 2 + has_noise) {
        case EHA_SWITCH_SIGN * 2 + 1:
            linear_block(b, run, EHA_CTRL_STATE, 3, EHA_SWITCH_SIGN, 3, 1, 0, zp);
            return;
        case EHA_SWITCH_SIGN * 2:
            linear_block(b, run, EHA_CTRL_STATE, 3, EHA_SWITCH_SIGN, 3, 0, 0, zp);
            return;
        case EHA_SWITCH_BOUNDARY * 2 + 1:
            linear_block(b, run, EHA_CTRL_STATE, 3, EHA_SWITCH_BOUNDARY, 3, 1, 0, zp);
            return;
        case EHA_SWITCH_NONE * 2 + 1:
            linear_block(b, run, EHA_CTRL_STATE, 3, EHA_SWITCH_NONE, 3, 1, 0, zp);
            return;
        case EHA_SWITCH_NONE * 2:
            linear_block(b, run, EHA_CTRL_STATE, 3, EHA_SWITCH_NONE, 3, 0, 0, zp);
            return;
        default:
            break;
        }
    }
    linear_block(b, run, c->kind, c->n, c->mode, b->lin.n, has_noise, has_quant,
                 EHA_FF_SHAPE_RUNTIME);
}

static void run_baseline(eha_batch_t *b, lanes_run_t *run)
{
    run_block(b, run);
}

#if HAVE_AVX2_PATH
__attribute__((target("avx2"))) static void run_avx2(eha_batch_t *b, lanes_run_t *run)
{
    run_block(b, run);
}
#endif

eha_status_t eha_batch_run(eha_batch_t *b, const double *const *ref, const size_t *n,
                           eha_log_t *log, size_t *done, int *status)
{
    if (!b || !ref || !n || !done || !status || b->lanes < 1) {
        return EHA_ERR_ARG;
    }
    lanes_run_t run = { ref, n, log, done, status, 0, -1, 1, 0, 0, { 0 } };
    for (int l = 0; l < b->lanes; ++l) {
        if (!ref[l] && n[l] > 0) {
            return EHA_ERR_ARG;
        }
        done[l] = 0;
        status[l] = EHA_OK;
        run.live[l] = n[l] > 0;
        run.n_live += run.live[l];
        run.shared &= ref[l] == ref[0] && n[l] == n[0];
        run.n_max = n[l] > run.n_max ? n[l] : run.n_max;
        if (run.filler < 0 && n[l] > 0) {
            run.filler = l;
        }
    }
    if (run.filler < 0) {
        return EHA_OK; /* no lane has a sample to run */
    }
    run.next_end = next_end(b, &run);
    const int isa = eha_batch_isa(b->isa);
#if HAVE_AVX2_PATH
    if (isa == EHA_BATCH_ISA_AVX2) {
        run_avx2(b, &run);
        return EHA_OK;
    }
#endif
    (void)isa;
    run_baseline(b, &run);
    return EHA_OK;
}

size_t eha_sizeof_batch(void)
{
    return sizeof(eha_batch_t);
}

int eha_batch_lanes(void)
{
    return BL;
}
