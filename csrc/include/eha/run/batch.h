/**
 * @file batch.h
 * @brief The batched runner: up to EHA_BATCH_LANES independent closed loops in lock-step.
 *
 * A block holds the lanes' controllers and plants as structure of arrays (element i of lane l
 * next to element i of lane l + 1), so that each step kernel's loop over the lanes vectorises
 * (AVX2 where the CPU has it, chosen at run time; the baseline instruction set otherwise).  The
 * kernels are the serial blocks' own (control/kernels.h, plant/kernels.h): each lane's results
 * are bit for bit those of eha_run_linear on the same controller and plant.
 *
 *     eha_batch_t *b;                        (eha_sizeof_batch() bytes, 64-byte aligned)
 *     eha_batch_init(b, EHA_BATCH_PLANT_LINEAR, EHA_BATCH_ISA_AUTO);
 *     for each lane: eha_batch_load_linear(b, lane, &ctl, &plant);   (initialised and reset)
 *     eha_batch_run(b, refs, lengths, logs, done, status);
 *
 * The lanes share the controller's shape (kind, order, switching, filter lengths and preview)
 * and the plant kind and order, and use neither iterative learning nor the overlap/friction
 * compensation (their state lives outside the lanes: such controllers run serially); every number may differ (gains, plants, noise, limits, seeds).
 * Each lane runs its own reference and length; a lane whose measurement turns non-finite stops
 * there with EHA_ERR_UNSTABLE, as eha_run_linear would, and the others go on.
 */
#ifndef EHA_RUN_BATCH_H
#define EHA_RUN_BATCH_H

#include "eha/control/controller.h"
#include "eha/plant/linear.h"
#include "eha/plant/twin.h"
#include "eha/run/runner.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Runs per block: two AVX2 vectors of doubles. */
#define EHA_BATCH_LANES 8

typedef enum { EHA_BATCH_PLANT_LINEAR = 0, EHA_BATCH_PLANT_TWIN = 1 } eha_batch_plant_t;

typedef enum {
    EHA_BATCH_ISA_AUTO = 0,     /**< AVX2 if the CPU has it, else the baseline */
    EHA_BATCH_ISA_BASELINE = 1, /**< the compiler's baseline (SSE2 on x86-64) */
    EHA_BATCH_ISA_AVX2 = 2      /**< AVX2 (EHA_ERR_ARG where the CPU or build has none) */
} eha_batch_isa_t;

#define EHA_BL EHA_BATCH_LANES
#define EHA_MO EHA_MAX_ORDER

/** The lanes' controllers, structure of arrays ([element][lane]). */
typedef struct {
    int kind, n, mode, nb, na, preview, rlen, vlen, rpos, vpos;
    eha_real_t ff_b[EHA_MAX_FF_COEFS * EHA_BL], ff_a[EHA_MAX_FF_COEFS * EHA_BL], ff_inv_a0[EHA_BL];
    eha_real_t ff_rbuf[2 * EHA_FF_HIST * EHA_BL], ff_vbuf[2 * EHA_MAX_FF_COEFS * EHA_BL];
    eha_real_t phi[EHA_MO * EHA_MO * EHA_BL], gamma[EHA_MO * EHA_BL], psi[EHA_MO * EHA_BL];
    eha_real_t m[EHA_MO * EHA_BL], xhat[EHA_MO * EHA_BL], u_prev[EHA_BL], innov[EHA_BL];
    eha_real_t k[EHA_MO * EHA_BL], c[EHA_MO * EHA_BL], k_sw[EHA_BL], phi_bl[EHA_BL];
    eha_real_t phi_cl[EHA_MO * EHA_MO * EHA_BL], sfb_gamma[EHA_MO * EHA_BL], xd[EHA_MO * EHA_BL];
    eha_real_t sfb_s[EHA_BL];
    eha_real_t kp[EHA_BL], ki[EHA_BL], kd[EHA_BL], alpha[EHA_BL], pid_u_min[EHA_BL],
        pid_u_max[EHA_BL];
    eha_real_t integ[EHA_BL], e_prev[EHA_BL], d[EHA_BL];
    eha_real_t u_min[EHA_BL], u_max[EHA_BL], du_max[EHA_BL], y_min[EHA_BL], y_max[EHA_BL];
    eha_real_t u_fault[EHA_BL], safe_u_prev[EHA_BL];
    int fault[EHA_BL];
    eha_real_t r[EHA_BL], v[EHA_BL], s[EHA_BL], u_raw[EHA_BL], u[EHA_BL];
} eha_batch_ctl_t;

/** The lanes' linear plants. */
typedef struct {
    int n;
    double phi[EHA_MO * EHA_MO * EHA_BL], gamma[EHA_MO * EHA_BL], psi[EHA_MO * EHA_BL];
    double x[EHA_MO * EHA_BL], y[EHA_BL];
    double u_min[EHA_BL], u_max[EHA_BL], deadband[EHA_BL], noise_std[EHA_BL], quant[EHA_BL];
    eha_rng_t rng[EHA_BL];
} eha_batch_linear_t;

/** The lanes' twins as structure of arrays (what the twin's lane kernel reads and steps; the
 *  sensor's noise generators stay in eha_batch_t.twin). */
typedef struct {
    double overlap[EHA_BL], p_s[EHA_BL], p_t[EHA_BL], dp_tr[EHA_BL], g_v[EHA_BL];
    double a_a[EHA_BL], a_b[EHA_BL], stroke[EHA_BL], v0_a[EHA_BL], v0_b[EHA_BL], beta[EHA_BL];
    double c_in[EHA_BL], c_ex[EHA_BL], f_c[EHA_BL], f_s[EHA_BL], v_s[EHA_BL], v_eps[EHA_BL];
    double b_v[EHA_BL], f_load[EHA_BL], k_es[EHA_BL], c_es[EHA_BL];
    double k_v[EHA_BL], v_min_a[EHA_BL], v_min_b[EHA_BL], inv_open[EHA_BL], inv_mass[EHA_BL];
    double h[EHA_BL], sp_e[4 * EHA_BL], sp_g[2 * EHA_BL], sp_gp[2 * EHA_BL], sp_gn[2 * EHA_BL];
    int n_sub[EHA_BL], j_delay[EHA_BL];
    double y[EHA_TWIN_NSTATE * EHA_BL], u_prev[EHA_BL];
} eha_batch_twin_t;

/** A block of lanes. */
typedef struct {
    int plant_kind; /**< eha_batch_plant_t */
    int isa;        /**< eha_batch_isa_t asked for */
    int lanes;      /**< lanes loaded (1 .. EHA_BATCH_LANES), the first ones */
    eha_batch_ctl_t ctl;
    eha_batch_linear_t lin;
    eha_twin_t twin[EHA_BL]; /**< the twin lanes as loaded (their sensors' noise generators) */
    eha_batch_twin_t tw;     /**< the twin lanes' arrays, stepped together */
} eha_batch_t;

#undef EHA_BL
#undef EHA_MO

/** Empty block for plant_kind with the instruction set isa. */
eha_status_t eha_batch_init(eha_batch_t *b, int plant_kind, int isa);

/** Copy an initialised, reset controller and linear plant into the next lane (EHA_ERR_ARG if
 *  the block is full, of another plant kind, or their shape differs from the first lane's). */
eha_status_t eha_batch_load_linear(eha_batch_t *b, const eha_controller_t *ctl,
                                   const eha_plant_linear_t *plant);
/** The same with a twin. */
eha_status_t eha_batch_load_twin(eha_batch_t *b, const eha_controller_t *ctl,
                                 const eha_twin_t *plant);

/**
 * Run every loaded lane: lane l over ref[l][0 .. n[l]-1], logging into log[l] (NULL: none;
 * each pointer inside may be NULL).  done[l] receives the samples run, status[l] EHA_OK or
 * EHA_ERR_UNSTABLE.  Returns EHA_ERR_ARG for bad arguments, else EHA_OK.
 */
eha_status_t eha_batch_run(eha_batch_t *b, const double *const *ref, const size_t *n,
                           eha_log_t *log, size_t *done, int *status);

/** The instruction set eha_batch_run uses for isa on this CPU (EHA_BATCH_ISA_BASELINE or
 *  EHA_BATCH_ISA_AVX2), or -1 where isa cannot be had. */
int eha_batch_isa(int isa);

size_t eha_sizeof_batch(void);
int eha_batch_lanes(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RUN_BATCH_H */
