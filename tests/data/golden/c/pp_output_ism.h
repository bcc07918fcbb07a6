/* pp_output_ism.h: C API of the helicopter flight controller "pp_output_ism".
 *
 * Do not edit: change the design or the airframe file and regenerate.
 *
 *   design        pp_output_ism: PP + output ISM, G = C (A+BK)^-1 (Eq. 27), second-order law alpha = beta = 2 (Sec. 4.1.3)
 *   design file   pp_output_ism.yaml (sha256 420adf3f41bff036bbed8b6e5587b649c5b15215ea2488da73c5cbd265fe1d11)
 *   airframe      jiang2019 (content hash 4dec41d6e7fdeea536e388d5685402d7ffbd4ef9cf13340f535417c497c96af2)
 *   sample time   0.001 s
 *   precision     double (every real of the API and of the law is a double)
 *
 * Usage (see README.md):
 *
 *     pp_output_ism_state s;  pp_output_ism_meas m;  pp_output_ism_ref r;  pp_output_ism_out o;
 *     pp_output_ism_init(&s);
 *     every 0.001 s: fill m and r, then
 *         if (pp_output_ism_step(&s, &m, &r, &o) == PP_OUTPUT_ISM_STATUS_OK) apply o.u_c;
 *         else: s and o were not written; keep the last command or switch to a backup law.
 *
 * Re-entrant: the controller state lives in the caller's pp_output_ism_state, there is no
 * global mutable data, no dynamic allocation and no recursion; any number of instances
 * may run at once (one pp_output_ism_state each). Gains and airframe parameters are
 * compiled-in constants.
 */
#ifndef PP_OUTPUT_ISM_H
#define PP_OUTPUT_ISM_H

#ifdef __cplusplus
extern "C" {
#endif

/* ---- sizes ------------------------------------------------------------------- */
#define PP_OUTPUT_ISM_N_STATE 15
#define PP_OUTPUT_ISM_N_MEAS 12
#define PP_OUTPUT_ISM_N_REF 18
#define PP_OUTPUT_ISM_N_U 4
#define PP_OUTPUT_ISM_N_AUX 22

/* ---- constants baked into this build ----------------------------------------- */
#define PP_OUTPUT_ISM_SAMPLE_TIME 0.001 /* s (a double constant: the caller's clock) */
#define PP_OUTPUT_ISM_SINGLE_PRECISION 0 /* 1: every real below is a float */
#define PP_OUTPUT_ISM_THRUST_MIN 4.018 /* N: 0.05 m g; the law divides by T_m */
#define PP_OUTPUT_ISM_COS_MIN 0.001 /* the law divides by cos(phi) and cos(theta) */
#define PP_OUTPUT_ISM_DESIGN "pp_output_ism"
#define PP_OUTPUT_ISM_AIRFRAME "jiang2019"
#define PP_OUTPUT_ISM_AIRFRAME_HASH "4dec41d6e7fdeea536e388d5685402d7ffbd4ef9cf13340f535417c497c96af2"

/* ---- return codes of pp_output_ism_step (0..2 are the CasADi Function's status output) */
#define PP_OUTPUT_ISM_STATUS_OK 0        /* commands valid, state advanced */
#define PP_OUTPUT_ISM_STATUS_THRUST 1    /* T_m <= PP_OUTPUT_ISM_THRUST_MIN: thrust guard */
#define PP_OUTPUT_ISM_STATUS_ATTITUDE 2  /* |cos phi| or |cos theta| <= PP_OUTPUT_ISM_COS_MIN: attitude guard */
#define PP_OUTPUT_ISM_STATUS_NONFINITE 3 /* a NaN/inf input, or the law produced a NaN/inf */
#define PP_OUTPUT_ISM_STATUS_BAD_ARGUMENT (-1) /* a NULL pointer argument */

/* ---- index of each controller state in pp_output_ism_state.x ------------------------ */
#define PP_OUTPUT_ISM_STATE_T_M 0 /* T_m */
#define PP_OUTPUT_ISM_STATE_T_M_DOT 1 /* T_m_dot */
#define PP_OUTPUT_ISM_STATE_STARTED 2 /* started */
#define PP_OUTPUT_ISM_STATE_P_SIGMA_0 3 /* P_sigma[0] */
#define PP_OUTPUT_ISM_STATE_P_SIGMA_1 4 /* P_sigma[1] */
#define PP_OUTPUT_ISM_STATE_P_SIGMA_2 5 /* P_sigma[2] */
#define PP_OUTPUT_ISM_STATE_P_W_0 6 /* P_w[0] */
#define PP_OUTPUT_ISM_STATE_P_W_1 7 /* P_w[1] */
#define PP_OUTPUT_ISM_STATE_P_W_2 8 /* P_w[2] */
#define PP_OUTPUT_ISM_STATE_P_S_PREV_0 9 /* P_s_prev[0] */
#define PP_OUTPUT_ISM_STATE_P_S_PREV_1 10 /* P_s_prev[1] */
#define PP_OUTPUT_ISM_STATE_P_S_PREV_2 11 /* P_s_prev[2] */
#define PP_OUTPUT_ISM_STATE_PSI_SIGMA_0 12 /* psi_sigma[0] */
#define PP_OUTPUT_ISM_STATE_PSI_W_0 13 /* psi_w[0] */
#define PP_OUTPUT_ISM_STATE_PSI_S_PREV_0 14 /* psi_s_prev[0] */

/* ---- index of each command in pp_output_ism_out.u_c (rad) ---------------------------- */
#define PP_OUTPUT_ISM_U_COL 0 /* col */
#define PP_OUTPUT_ISM_U_LON 1 /* lon */
#define PP_OUTPUT_ISM_U_LAT 2 /* lat */
#define PP_OUTPUT_ISM_U_PED 3 /* ped */

/* ---- index of each diagnostic in pp_output_ism_out.aux -------------------------------- */
#define PP_OUTPUT_ISM_AUX_E_P1X 0 /* e_P1x */
#define PP_OUTPUT_ISM_AUX_E_P1Y 1 /* e_P1y */
#define PP_OUTPUT_ISM_AUX_E_P1Z 2 /* e_P1z */
#define PP_OUTPUT_ISM_AUX_E_P2X 3 /* e_P2x */
#define PP_OUTPUT_ISM_AUX_E_P2Y 4 /* e_P2y */
#define PP_OUTPUT_ISM_AUX_E_P2Z 5 /* e_P2z */
#define PP_OUTPUT_ISM_AUX_E_P3X 6 /* e_P3x */
#define PP_OUTPUT_ISM_AUX_E_P3Y 7 /* e_P3y */
#define PP_OUTPUT_ISM_AUX_E_P3Z 8 /* e_P3z */
#define PP_OUTPUT_ISM_AUX_E_P4X 9 /* e_P4x */
#define PP_OUTPUT_ISM_AUX_E_P4Y 10 /* e_P4y */
#define PP_OUTPUT_ISM_AUX_E_P4Z 11 /* e_P4z */
#define PP_OUTPUT_ISM_AUX_E_PSI1 12 /* e_psi1 */
#define PP_OUTPUT_ISM_AUX_E_PSI2 13 /* e_psi2 */
#define PP_OUTPUT_ISM_AUX_S_P_0 14 /* s_P[0] */
#define PP_OUTPUT_ISM_AUX_S_P_1 15 /* s_P[1] */
#define PP_OUTPUT_ISM_AUX_S_P_2 16 /* s_P[2] */
#define PP_OUTPUT_ISM_AUX_S_PSI_0 17 /* s_psi[0] */
#define PP_OUTPUT_ISM_AUX_U_P_X 18 /* u_P[x] */
#define PP_OUTPUT_ISM_AUX_U_P_Y 19 /* u_P[y] */
#define PP_OUTPUT_ISM_AUX_U_P_Z 20 /* u_P[z] */
#define PP_OUTPUT_ISM_AUX_U_PSI 21 /* u_psi */

/* The controller's own state (dynamic extension T_m, T_m', the started flag, the
 * sliding-mode / observer states). Owned by the caller; set by pp_output_ism_init. */
typedef struct {
    double x[PP_OUTPUT_ISM_N_STATE];
} pp_output_ism_state;

/* The measured rigid-body state, 12 doubles. */
typedef struct {
    double P[3]; /* position [x, y, z], m, earth frame (z down) */
    double V[3]; /* velocity [u, v, w], m/s, earth frame (w down) */
    double Theta[3]; /* Euler angles [phi, theta, psi], rad (Z-Y-X, body to earth) */
    double omega[3]; /* body rates [p, q, r], rad/s */
} pp_output_ism_meas;

/* The reference and its derivatives, 18 doubles. */
typedef struct {
    double P_d[5][3]; /* P_d[k][axis]: k-th time derivative of the position reference, m/s^k, k = 0..4 */
    double psi_d[3]; /* psi_d, psi_d', psi_d'': yaw reference and its derivatives, rad/s^k */
} pp_output_ism_ref;

/* What one step produces. */
typedef struct {
    double u_c[PP_OUTPUT_ISM_N_U];     /* commands [col, lon, lat, ped], rad */
    double aux[PP_OUTPUT_ISM_N_AUX];   /* diagnostics: e_P, e_psi, s, u_P, u_psi (PP_OUTPUT_ISM_AUX_*) */
} pp_output_ism_out;

/* Set *state to the initial controller state (hover: T_m = m g, T_m' = 0, not started,
 * law states zero). Returns PP_OUTPUT_ISM_STATUS_OK, or PP_OUTPUT_ISM_STATUS_BAD_ARGUMENT if state is NULL. */
int pp_output_ism_init(pp_output_ism_state *state);

/* One sample of the control law. On PP_OUTPUT_ISM_STATUS_OK writes out->u_c, out->aux and
 * advances *state. On any other status neither *state nor *out is written.
 * Inputs are checked before the law runs (non-finite input, then the thrust guard, then
 * the attitude guard), the law's outputs after it (non-finite output). */
int pp_output_ism_step(pp_output_ism_state *state, const pp_output_ism_meas *meas,
    const pp_output_ism_ref *ref, pp_output_ism_out *out);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* PP_OUTPUT_ISM_H */
