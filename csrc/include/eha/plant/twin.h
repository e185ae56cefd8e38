/**
 * @file twin.h
 * @brief Nonlinear digital twin of the bench: proportional valve, single-rod
 *        cylinder 63/30/300 mm, friction, end stops, sensor, DAQ timing.
 *
 * Equations (DESIGN.md section 5; Merritt, Jelali & Kroll).  SI inside, the
 * plant interface speaks mm and V.  State y = [x_s, v_s, x, v, p_A, p_B]:
 *
 *   spool (normalised, |x_s| <= 1 in the flow map; position-controlled spool):
 *     x_s' = v_s
 *     v_s' = w_v^2 (u_c/10 - x_s) - 2 zeta_v w_v v_s,  u_c = clamp(u, +-10 V)
 *   opening with overlap e (dead band) and saturation:
 *     o = sign(x_s) max(0, min(|x_s|,1) - e) / (1 - e)
 *   flow per control edge, turbulent with a smooth laminar core:
 *     phi(dp) = dp / (dp^2 + dp_tr^2)^(1/4)       (-> sign(dp) sqrt|dp|)
 *     K_v = Q_N / phi(dp_N)                          (rated flow per edge)
 *     Q_A = K_v [o+ phi(p_S - p_A) - o- phi(p_A - p_T)] + G_v (p_S + p_T - 2 p_A)
 *     Q_B = K_v [o- phi(p_S - p_B) - o+ phi(p_B - p_T)] + G_v (p_S + p_T - 2 p_B)
 *     (o+ = max(o,0), o- = max(-o,0); G_v: laminar null leakage per edge)
 *   chambers, position-dependent volumes, internal and external leakage:
 *     V_A = V_0A + A_A x,      V_B = V_0B + A_B (L - x)      (>= V_min)
 *     p_A' = beta / V_A (Q_A - C_in (p_A - p_B) - C_ex (p_A - p_T) - A_A v)
 *     p_B' = beta / V_B (Q_B + C_in (p_A - p_B) - C_ex (p_B - p_T) + A_B v)
 *   piston with Coulomb + viscous + Stribeck friction, load, end stops:
 *     x' = v
 *     m v' = p_A A_A - p_B A_B - F_f(v) - F_L + F_es(x, v)
 *     F_f(v) = [F_c + (F_s - F_c) exp(-(v/v_s)^2)] tanh(v/v_eps) + b v
 *     F_es = max(0, k_es (-x) - c_es v)   for x < 0
 *          = min(0, -k_es (x - L) - c_es v) for x > L,  else 0
 *   sensor:  y_meas = 1000 x + N(0, sigma^2), quantised to q (mm)
 *   DAQ:     u(k) is applied from t_k + tau_d to t_(k+1) + tau_d
 *            (0 <= tau_d <= Ts), held constant in between (zero-order hold).
 *
 * Integration (the choice and its measured error: tests/test_twin_integration.py).  Each 5 ms
 * sample is cut into n_sub equal sub-steps of h = Ts / n_sub.
 *   - The spool is linear and driven only by the held command, so it is stepped exactly:
 *     z(t + h) = exp(S h) z(t) + G u, with the maps precomputed by init.  The command changes
 *     at tau_d inside one sub-step; that sub-step's map applies the previous command over
 *     [0, tau_d) and the new one after (exact zero-order hold with delay), so the delay costs
 *     no extra integrator step.
 *   - The rest, q = [x, v, p_A, p_B], sees the spool position as a known function of time and
 *     is stepped by the L-stable linearly implicit Rosenbrock method ROS2 (Verwer et al. 1999,
 *     gamma = 1 + 1/sqrt 2, order 2) in its non-autonomous form (ROS2 on the system with
 *     t' = 1), with the exact Jacobian J of q and f_t = df/dx_s * v_s:
 *         (I - gamma h J) k1 = f(t, q) + gamma h f_t
 *         (I - gamma h J) k2 = f(t + h, q + h k1) - 2 k1 - gamma h f_t
 *         q+ = q + h (3/2 k1 + 1/2 k2)
 *     The Jacobian's one-sided derivatives of the flow map are taken on the branch x_s is on
 *     at the middle of the sub-step.
 *   - I - gamma h J is factorised by its sparsity: x' = v eliminates one unknown, the 2 x 2
 *     pressure block (diagonally dominant: flow and leakage only drain a chamber) is inverted,
 *     and the velocity row keeps one scalar pivot: about 30 flops and 3 divisions instead of a
 *     dense 6 x 6 LU with pivoting.  At that price the exact Jacobian is refreshed every
 *     sub-step: reusing it across sub-steps (a W-method) would save about a sixth of the work,
 *     and the stiffest entry, the friction slope (1e6 1/s at rest, ~1e2 when sliding), changes
 *     by four orders within a velocity reversal, which a frozen Jacobian does not follow.
 * Measured against Radau (rtol 1e-9) on the same equations, 5 sub-steps: 10-12 um of position
 * over 23 mm of a brisk command (the ROS2 scheme with a dense Jacobian and a split step at
 * tau_d had 47-49 um), 11 um over 0.6 s of the DSMC closed loop on the paper's trajectory
 * (it had 795 um: the chattering command drives the spool, and the spool was not exact).  The
 * floor of ~8 um that finer sub-steps do not lower comes from the friction core at velocity
 * reversals (v_eps = 0.01 mm/s), which no fixed step of ~1 ms resolves.
 * The pressure modes (~1200 rad/s), the end-stop springs and the friction core
 * (F_c/v_eps / m ~ 1e6 1/s) are stiff; an explicit method would need sub-steps of ~1 us near
 * zero velocity, ROS2 stays stable at any step.
 */
#ifndef EHA_PLANT_TWIN_H
#define EHA_PLANT_TWIN_H

#include "eha/common.h"
#include "eha/plant/plant.h"
#include "eha/rng.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Number of continuous states. */
#define EHA_TWIN_NSTATE 6
/** Largest number of sub-steps per sample. */
#define EHA_TWIN_MAX_SUB 1000

/** Parameters, SI units (position m, pressure Pa, flow m^3/s). */
typedef struct {
    double ts;    /**< sample time, s */
    double tau_d; /**< command delay inside the DAQ, s, in [0, ts] */
    int n_sub;    /**< sub-steps per sample, >= 1 */
    /* valve */
    double w_v;     /**< spool natural frequency, rad/s */
    double zeta_v;  /**< spool damping ratio */
    double overlap; /**< overlap dead band, fraction of spool stroke, [0, 1) */
    double q_n;     /**< rated flow per edge at dp_n, m^3/s */
    double dp_n;    /**< rated pressure drop per edge, Pa */
    double dp_tr;   /**< laminar transition pressure, Pa */
    double g_v;     /**< laminar null leakage per edge, m^3/(s Pa) */
    /* supply */
    double p_s, p_t; /**< supply and tank pressure, Pa */
    /* cylinder */
    double a_a, a_b;   /**< piston and annulus area, m^2 */
    double stroke;     /**< L, m */
    double v0_a, v0_b; /**< dead volumes (incl. lines), m^3 */
    double beta;       /**< effective bulk modulus, Pa */
    double c_in;       /**< internal leakage, m^3/(s Pa) */
    double c_ex;       /**< external leakage per chamber, m^3/(s Pa) */
    /* load */
    double mass;       /**< moving mass, kg */
    double f_c, f_s;   /**< Coulomb and static (Stribeck peak) friction, N */
    double v_s;        /**< Stribeck velocity, m/s */
    double v_eps;      /**< velocity of the smooth sign tanh(v/v_eps), m/s */
    double b_v;        /**< viscous friction, N s/m */
    double f_load;     /**< external load force opposing extension, N */
    double k_es, c_es; /**< end-stop stiffness N/m and damping N s/m */
    /* sensor */
    double noise_std; /**< sensor noise, mm rms */
    double quant;     /**< quantisation step, mm (0: none) */
    uint64_t seed;    /**< noise seed */
} eha_twin_params_t;

typedef struct {
    eha_twin_params_t p;
    double k_v;                /**< Q_N / phi(dp_N) */
    double v_min_a, v_min_b;   /**< volume floors, m^3 */
    double y[EHA_TWIN_NSTATE]; /**< continuous state */
    double u_prev;             /**< command of the previous sample, V */
    eha_rng_t rng;
    /* integrator, precomputed by init */
    double inv_open, inv_mass; /**< 1/(1 - e), 1/m */
    double h;                  /**< sub-step, s */
    int j_delay;               /**< sub-step in which the command changes (tau_d) */
    double sp_e[4], sp_g[2];   /**< spool over h: z+ = E z + G u, row-major */
    double sp_gp[2], sp_gn[2]; /**< that sub-step: G of the previous and of the new command */
} eha_twin_t;

/** Check the parameters (EHA_ERR_VALUE for any inconsistent one, or for values so
 *  extreme that the flow gain or the rest state at mid-stroke overflow) and precompute. */
eha_status_t eha_twin_init(eha_twin_t *t, const eha_twin_params_t *p);

/** Piston at rest at y0 (mm), spool centred, pressures at force equilibrium
 *  with p_A + p_B = p_S + p_T, command history 0 V; reseeds the sensor noise. */
void eha_twin_reset(eha_twin_t *t, double y0_mm);

/** Sensor reading of the present sample, mm (call once per sample). */
double eha_twin_measure(eha_twin_t *t);
/** True piston position, mm. */
double eha_twin_position(const eha_twin_t *t);
/** Hold the command u (V) of this sample and advance one sample. */
void eha_twin_step(eha_twin_t *t, double u);

/** State [x_s, v_s, x, v, p_A, p_B, u_prev] (SI, V). */
void eha_twin_get_state(const eha_twin_t *t, double *x);
/** Overwrite the state (same layout); EHA_ERR_VALUE if not finite. */
eha_status_t eha_twin_set_state(eha_twin_t *t, const double *x);

/** Right-hand side f(y, u_c) and, if jac is not NULL, its Jacobian
 *  (row-major 6 x 6) at state y with applied command u_c (V). */
void eha_twin_rhs(const eha_twin_t *t, const double *y, double u_c, double *dy, double *jac);

/** The interface view of a twin. */
eha_plant_t eha_twin_interface(eha_twin_t *t);

size_t eha_sizeof_twin(void);
size_t eha_sizeof_twin_params(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_PLANT_TWIN_H */
