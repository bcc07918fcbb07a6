/* pp_output_ism.c: the guarded, re-entrant API around the CasADi-generated law.
 *
 * The math is in pp_output_ism_law.c (pp_output_ism_law, CasADi 3.8.2, from the
 * Function pp_output_ism_step); this file only copies, checks and commits.
 */
#include <math.h>

#include "pp_output_ism.h"
#include "pp_output_ism_law.h"

/* Work vectors of pp_output_ism_law: sz_arg, sz_res, sz_iw, sz_w of the CasADi Function (at
 * least 1, C has no empty arrays). They live on the stack of pp_output_ism_step, never in
 * static storage, so the step stays re-entrant. */
#define PP_OUTPUT_ISM_SZ_ARG 3
#define PP_OUTPUT_ISM_SZ_RES 4
#define PP_OUTPUT_ISM_SZ_IW 1
#define PP_OUTPUT_ISM_SZ_W 86

/* Compile-time checks: the generated code needs no more than these, and uses double. */
typedef char pp_output_ism_check_sz_arg[(PP_OUTPUT_ISM_SZ_ARG >= pp_output_ism_law_SZ_ARG) ? 1 : -1];
typedef char pp_output_ism_check_sz_res[(PP_OUTPUT_ISM_SZ_RES >= pp_output_ism_law_SZ_RES) ? 1 : -1];
typedef char pp_output_ism_check_sz_iw[(PP_OUTPUT_ISM_SZ_IW >= pp_output_ism_law_SZ_IW) ? 1 : -1];
typedef char pp_output_ism_check_sz_w[(PP_OUTPUT_ISM_SZ_W >= pp_output_ism_law_SZ_W) ? 1 : -1];
typedef char pp_output_ism_check_real[(sizeof(casadi_real) == sizeof(double)) ? 1 : -1];
typedef char pp_output_ism_check_meas[(sizeof(pp_output_ism_meas) == PP_OUTPUT_ISM_N_MEAS * sizeof(double)) ? 1 : -1];
typedef char pp_output_ism_check_ref[(sizeof(pp_output_ism_ref) == PP_OUTPUT_ISM_N_REF * sizeof(double)) ? 1 : -1];

/* Initial controller state (read-only data). */
static const double pp_output_ism_x0[PP_OUTPUT_ISM_N_STATE] = {
    80.36, /* T_m */
    0.0, /* T_m_dot */
    0.0, /* started */
    0.0, /* P_sigma[0] */
    0.0, /* P_sigma[1] */
    0.0, /* P_sigma[2] */
    0.0, /* P_w[0] */
    0.0, /* P_w[1] */
    0.0, /* P_w[2] */
    0.0, /* P_s_prev[0] */
    0.0, /* P_s_prev[1] */
    0.0, /* P_s_prev[2] */
    0.0, /* psi_sigma[0] */
    0.0, /* psi_w[0] */
    0.0 /* psi_s_prev[0] */
};

int pp_output_ism_init(pp_output_ism_state *state)
{
    int i;
    if (state == 0) {
        return PP_OUTPUT_ISM_STATUS_BAD_ARGUMENT;
    }
    for (i = 0; i < PP_OUTPUT_ISM_N_STATE; ++i) {
        state->x[i] = pp_output_ism_x0[i];
    }
    return PP_OUTPUT_ISM_STATUS_OK;
}

/* 1 when every v[0..n) is finite, else 0. */
static int pp_output_ism_all_finite(const casadi_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

int pp_output_ism_step(pp_output_ism_state *state, const pp_output_ism_meas *meas,
    const pp_output_ism_ref *ref, pp_output_ism_out *out)
{
    /* Inputs copied into contiguous arrays, outputs into temporaries: the state and the
     * outputs are only written once everything is known to be finite. */
    casadi_real x[PP_OUTPUT_ISM_N_STATE], m[PP_OUTPUT_ISM_N_MEAS], r[PP_OUTPUT_ISM_N_REF];
    casadi_real u[PP_OUTPUT_ISM_N_U], xn[PP_OUTPUT_ISM_N_STATE], a[PP_OUTPUT_ISM_N_AUX], st;
    const casadi_real *arg[PP_OUTPUT_ISM_SZ_ARG];
    casadi_real *res[PP_OUTPUT_ISM_SZ_RES];
    casadi_int iw[PP_OUTPUT_ISM_SZ_IW];
    casadi_real w[PP_OUTPUT_ISM_SZ_W];
    int i, code;

    if (state == 0 || meas == 0 || ref == 0 || out == 0) {
        return PP_OUTPUT_ISM_STATUS_BAD_ARGUMENT;
    }
    for (i = 0; i < PP_OUTPUT_ISM_N_STATE; ++i) {
        x[i] = state->x[i];
    }
    for (i = 0; i < 3; ++i) {
        m[0 + i] = meas->P[i];
    }
    for (i = 0; i < 3; ++i) {
        m[3 + i] = meas->V[i];
    }
    for (i = 0; i < 3; ++i) {
        m[6 + i] = meas->Theta[i];
    }
    for (i = 0; i < 3; ++i) {
        m[9 + i] = meas->omega[i];
    }
    for (i = 0; i < 15; ++i) {
        r[0 + i] = ref->P_d[i / 3][i % 3];
    }
    for (i = 0; i < 3; ++i) {
        r[15 + i] = ref->psi_d[i];
    }

    /* Guards on the inputs, before the law divides by anything. */
    if (!pp_output_ism_all_finite(x, PP_OUTPUT_ISM_N_STATE) || !pp_output_ism_all_finite(m, PP_OUTPUT_ISM_N_MEAS)
        || !pp_output_ism_all_finite(r, PP_OUTPUT_ISM_N_REF)) {
        return PP_OUTPUT_ISM_STATUS_NONFINITE;
    }
    if (x[PP_OUTPUT_ISM_STATE_T_M] <= PP_OUTPUT_ISM_THRUST_MIN) {
        return PP_OUTPUT_ISM_STATUS_THRUST;
    }
    if (!(fabs(cos(m[6])) > PP_OUTPUT_ISM_COS_MIN && fabs(cos(m[7])) > PP_OUTPUT_ISM_COS_MIN)) {
        return PP_OUTPUT_ISM_STATUS_ATTITUDE;
    }

    for (i = 0; i < PP_OUTPUT_ISM_SZ_ARG; ++i) {
        arg[i] = 0;
    }
    for (i = 0; i < PP_OUTPUT_ISM_SZ_RES; ++i) {
        res[i] = 0;
    }
    arg[0] = x;
    arg[1] = m;
    arg[2] = r;
    res[0] = u;
    res[1] = xn;
    res[2] = a;
    res[3] = &st;
    if (pp_output_ism_law(arg, res, iw, w, 0) != 0) {
        return PP_OUTPUT_ISM_STATUS_NONFINITE;
    }

    /* The law's own status (the same guards, evaluated in the Function: 0, 1 or 2, exactly
     * representable), then its outputs. */
    if (!(st >= 0.0 && st <= 2.0)) {
        return PP_OUTPUT_ISM_STATUS_NONFINITE;
    }
    code = (int)st;
    if (code == 1) {
        return PP_OUTPUT_ISM_STATUS_THRUST;
    }
    if (code == 2) {
        return PP_OUTPUT_ISM_STATUS_ATTITUDE;
    }
    if (code != 0 || !pp_output_ism_all_finite(u, PP_OUTPUT_ISM_N_U)
        || !pp_output_ism_all_finite(xn, PP_OUTPUT_ISM_N_STATE) || !pp_output_ism_all_finite(a, PP_OUTPUT_ISM_N_AUX)) {
        return PP_OUTPUT_ISM_STATUS_NONFINITE;
    }

    /* Commit. */
    for (i = 0; i < PP_OUTPUT_ISM_N_STATE; ++i) {
        state->x[i] = xn[i];
    }
    for (i = 0; i < PP_OUTPUT_ISM_N_U; ++i) {
        out->u_c[i] = u[i];
    }
    for (i = 0; i < PP_OUTPUT_ISM_N_AUX; ++i) {
        out->aux[i] = a[i];
    }
    return PP_OUTPUT_ISM_STATUS_OK;
}
