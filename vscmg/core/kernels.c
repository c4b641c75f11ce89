/* Compiled form of the two hot kernels of the workbench (loaded by vscmg/core/native.py).
 *
 * Each function is a line-by-line transcription of a Python kernel, which stays the
 * reference and the fallback where no compiler was present at build time:
 *
 *   vscmg_plant_step     dynamics.advance: Dormand-Prince 5(4) over one communication step
 *                        (integrator.dormand_prince, same tableau, error norm and step-size
 *                        rule) of dynamics.state_derivative, then the quaternion renormalised.
 *   vscmg_plant_outputs  dynamics.diagnostics, written in the Plant FMU's output order.
 *   vscmg_torque_plant_step / _outputs
 *                        the same for the torque-input plant (dynamics.advance_torque,
 *                        torque_diagnostics; docs/model.md §16), in the TorquePlant FMU's output order.
 *   vscmg_controller     controller.controller_block (controller_commands):
 *                        required torque (law I or II), weighted steering, singularity measure
 *                        and null-motion power tracking, in the Controller FMU's output order.
 *   vscmg_pointing       pointing.TargetPointing (with orbit.KeplerOrbit.state): the tracking
 *                        reference attitude, its rate and acceleration, and the orbit position.
 *   vscmg_mekf_propagate estimator.AttitudeEstimator.propagate: the MEKF's attitude and its 6x6
 *                        covariance over a step with the gyro rate held.
 *   vscmg_drive          drives.Servo.step / advance on the actuators motor models (ideal, gain,
 *                        DC and geared DC with their armature, limits and friction), in the
 *                        motor FMUs' output order.
 *
 * Constants of the spacecraft ("k"): I_fixed = I_sc + sum J_g g_g g_g^T as its upper triangle
 * (a11 a12 a13 a22 a23 a33), then per unit s0(3) t0(3) g(3) J_s J_t J_g I_Ws: 6 + 13 n values
 * (native.spacecraft_constants).  SI units; vectors in B unless the name says N or R.
 * kernels.h declares the interface (prototypes, status codes, buffer layouts) once; native.py reads it.
 * tests/core/test_native.py checks every function against its Python kernel.
 */
#include <math.h>
#include <string.h>

#include "kernels.h" /* the interface: prototypes, status codes, buffer layouts */

#define UNIT(k, j) ((k) + 6 + 13 * (j))

/* ---------------------------------------------------------------- dynamics -- */

/* x of [[a b c] [b d e] [c e f]] x = r (cofactors) */
static void solve_sym(const double *S, const double *r, double *x)
{
    const double a = S[0], b = S[1], c = S[2], d = S[3], e = S[4], f = S[5];
    const double c11 = d * f - e * e, c12 = c * e - b * f, c13 = b * e - c * d;
    const double c22 = a * f - c * c, c23 = b * c - a * e, c33 = a * d - b * b;
    const double inv = 1.0 / (a * c11 + b * c12 + c * c13);
    x[0] = (c11 * r[0] + c12 * r[1] + c13 * r[2]) * inv;
    x[1] = (c12 * r[0] + c22 * r[1] + c23 * r[2]) * inv;
    x[2] = (c13 * r[0] + c23 * r[1] + c33 * r[2]) * inv;
}

/* omega_dot from Euler's equation (dynamics._omega_dot); optionally I_T (upper triangle),
 * I_T omega and h for the diagnostics. */
static void omega_dot(int n, const double *k, const double *w, const double *gamma, const double *gamma_dot,
                      const double *Omega, const double *gdd, const double *Od, const double *tau, double *w_dot,
                      double *I_out, double *Iw_out, double *h_out)
{
    double a11 = k[0], a12 = k[1], a13 = k[2], a22 = k[3], a23 = k[4], a33 = k[5];
    double h1 = 0, h2 = 0, h3 = 0, m1 = 0, m2 = 0, m3 = 0;
    const double w1 = w[0], w2 = w[1], w3 = w[2];
    for (int j = 0; j < n; j++) {
        const double *u = UNIT(k, j), *s0 = u, *t0 = u + 3, *g = u + 6;
        const double J_s = u[9], J_t = u[10], J_g = u[11], I_Ws = u[12];
        const double c = cos(gamma[j]), s = sin(gamma[j]);
        const double gs1 = c * s0[0] + s * t0[0], gs2 = c * s0[1] + s * t0[1], gs3 = c * s0[2] + s * t0[2];
        const double gt1 = c * t0[0] - s * s0[0], gt2 = c * t0[1] - s * s0[1], gt3 = c * t0[2] - s * s0[2];
        a11 += J_s * gs1 * gs1 + J_t * gt1 * gt1;
        a12 += J_s * gs1 * gs2 + J_t * gt1 * gt2;
        a13 += J_s * gs1 * gs3 + J_t * gt1 * gt3;
        a22 += J_s * gs2 * gs2 + J_t * gt2 * gt2;
        a23 += J_s * gs2 * gs3 + J_t * gt2 * gt3;
        a33 += J_s * gs3 * gs3 + J_t * gt3 * gt3;
        const double gd = gamma_dot[j], h_wheel = I_Ws * Omega[j], h_gimbal = J_g * gd;
        h1 += h_gimbal * g[0] + h_wheel * gs1;
        h2 += h_gimbal * g[1] + h_wheel * gs2;
        h3 += h_gimbal * g[2] + h_wheel * gs3;
        const double w_s = w1 * gs1 + w2 * gs2 + w3 * gs3, w_t = w1 * gt1 + w2 * gt2 + w3 * gt3;
        const double rate = (J_s - J_t) * gd;
        const double along_t = rate * w_s + h_wheel * gd, along_s = rate * w_t + I_Ws * Od[j], along_g = J_g * gdd[j];
        m1 += along_t * gt1 + along_s * gs1 + along_g * g[0];
        m2 += along_t * gt2 + along_s * gs2 + along_g * g[1];
        m3 += along_t * gt3 + along_s * gs3 + along_g * g[2];
    }
    const double Iw1 = a11 * w1 + a12 * w2 + a13 * w3, Iw2 = a12 * w1 + a22 * w2 + a23 * w3,
                 Iw3 = a13 * w1 + a23 * w2 + a33 * w3;
    const double H1 = Iw1 + h1, H2 = Iw2 + h2, H3 = Iw3 + h3;
    const double r[3] = {tau[0] - (w2 * H3 - w3 * H2) - m1, tau[1] - (w3 * H1 - w1 * H3) - m2,
                         tau[2] - (w1 * H2 - w2 * H1) - m3};
    const double S[6] = {a11, a12, a13, a22, a23, a33};
    solve_sym(S, r, w_dot);
    if (I_out) {
        I_out[0] = a11; I_out[1] = a12; I_out[2] = a13; I_out[3] = a22; I_out[4] = a23; I_out[5] = a33;
    }
    if (Iw_out) { Iw_out[0] = Iw1; Iw_out[1] = Iw2; Iw_out[2] = Iw3; }
    if (h_out) { h_out[0] = h1; h_out[1] = h2; h_out[2] = h3; }
}

/* dx/dt (dynamics.state_derivative) */
static void derivative(int n, const double *k, const double *x, const double *gdd, const double *Od,
                       const double *tau, double *dx)
{
    const double b0 = x[0], b1 = x[1], b2 = x[2], b3 = x[3], w1 = x[4], w2 = x[5], w3 = x[6];
    dx[0] = 0.5 * (-b1 * w1 - b2 * w2 - b3 * w3);
    dx[1] = 0.5 * (b0 * w1 - b3 * w2 + b2 * w3);
    dx[2] = 0.5 * (b3 * w1 + b0 * w2 - b1 * w3);
    dx[3] = 0.5 * (-b2 * w1 + b1 * w2 + b0 * w3);
    omega_dot(n, k, x + 4, x + 7, x + 7 + n, x + 7 + 2 * n, gdd, Od, tau, dx + 4, NULL, NULL, NULL);
    memcpy(dx + 7, x + 7 + n, n * sizeof(double));
    memcpy(dx + 7 + n, gdd, n * sizeof(double));
    memcpy(dx + 7 + 2 * n, Od, n * sizeof(double));
}

/* The accelerations that motor torques u_s, u_g produce (dynamics.torque_accelerations, docs/model.md §16):
 * gamma_ddot* and Omega_dot* of every unit, omega_dot from M omega_dot = I_T omega_dot(§4; *),
 * M = I_T - sum (J_g g_g g_g^T + I_Ws g_s g_s^T), then gamma_ddot = * - g_g.omega_dot,
 * Omega_dot = * - g_s.omega_dot.  n <= VSCMG_MAX_UNITS. */
static void torque_accelerations(int n, const double *k, const double *x, const double *u_s, const double *u_g,
                                 const double *tau, double *w_dot, double *gdd, double *Od)
{
    const double *w = x + 4, *gamma = x + 7, *gamma_dot = x + 7 + n, *Omega = x + 7 + 2 * n;
    double gs[VSCMG_MAX_UNITS][3], I[6], w4[3];
    for (int j = 0; j < n; j++) {
        const double *u = UNIT(k, j), *s0 = u, *t0 = u + 3;
        const double J_s = u[9], J_t = u[10], J_g = u[11], I_Ws = u[12];
        const double c = cos(gamma[j]), s = sin(gamma[j]);
        double gt[3];
        for (int i = 0; i < 3; i++) { gs[j][i] = c * s0[i] + s * t0[i]; gt[i] = c * t0[i] - s * s0[i]; }
        const double w_s = w[0] * gs[j][0] + w[1] * gs[j][1] + w[2] * gs[j][2];
        const double w_t = w[0] * gt[0] + w[1] * gt[1] + w[2] * gt[2];
        Od[j] = u_s[j] / I_Ws - gamma_dot[j] * w_t;
        gdd[j] = (u_g[j] + (J_s - J_t) * w_s * w_t + I_Ws * Omega[j] * w_t) / J_g;
    }
    omega_dot(n, k, w, gamma, gamma_dot, Omega, gdd, Od, tau, w4, I, NULL, NULL);
    const double r1 = I[0] * w4[0] + I[1] * w4[1] + I[2] * w4[2];
    const double r2 = I[1] * w4[0] + I[3] * w4[1] + I[4] * w4[2];
    const double r3 = I[2] * w4[0] + I[4] * w4[1] + I[5] * w4[2];
    double a11 = I[0], a12 = I[1], a13 = I[2], a22 = I[3], a23 = I[4], a33 = I[5];
    for (int j = 0; j < n; j++) {
        const double *u = UNIT(k, j), *g = u + 6, *e = gs[j];
        const double J_g = u[11], I_Ws = u[12];
        a11 -= J_g * g[0] * g[0] + I_Ws * e[0] * e[0];
        a12 -= J_g * g[0] * g[1] + I_Ws * e[0] * e[1];
        a13 -= J_g * g[0] * g[2] + I_Ws * e[0] * e[2];
        a22 -= J_g * g[1] * g[1] + I_Ws * e[1] * e[1];
        a23 -= J_g * g[1] * g[2] + I_Ws * e[1] * e[2];
        a33 -= J_g * g[2] * g[2] + I_Ws * e[2] * e[2];
    }
    const double S[6] = {a11, a12, a13, a22, a23, a33}, r[3] = {r1, r2, r3};
    solve_sym(S, r, w_dot);
    for (int j = 0; j < n; j++) {
        const double *g = UNIT(k, j) + 6, *e = gs[j];
        gdd[j] -= w_dot[0] * g[0] + w_dot[1] * g[1] + w_dot[2] * g[2];
        Od[j] -= w_dot[0] * e[0] + w_dot[1] * e[1] + w_dot[2] * e[2];
    }
}

/* dx/dt of the torque-input plant (dynamics.torque_state_derivative) */
static void torque_derivative(int n, const double *k, const double *x, const double *u_s, const double *u_g,
                              const double *tau, double *dx)
{
    double w_dot[3], gdd[VSCMG_MAX_UNITS], Od[VSCMG_MAX_UNITS];
    torque_accelerations(n, k, x, u_s, u_g, tau, w_dot, gdd, Od);
    derivative(n, k, x, gdd, Od, tau, dx);
}

typedef void (*Derivative)(int, const double *, const double *, const double *, const double *, const double *,
                           double *);

/* Dormand & Prince (1980) tableau, as integrator._A and integrator._E */
static const double A[7][6] = {
    {0},
    {1.0 / 5},
    {3.0 / 40, 9.0 / 40},
    {44.0 / 45, -56.0 / 15, 32.0 / 9},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
    {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84},
};
static const double E[7] = {71.0 / 57600, 0.0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525,
                            -1.0 / 40};


/* Advance x (7 + 3n) by h with the inputs held; *hint: sub-step hint in/out (0: none);
 * *substeps: accepted sub-steps; *evaluations: incremented by the derivative evaluations made;
 * out (unless NULL): vscmg_plant_outputs at the new state.  Returns VSCMG_STEP_OK, VSCMG_STEP_DIVERGED,
 * VSCMG_STEP_TOO_MANY, VSCMG_STEP_NOT_FINITE (the new state has a NaN or infinity) or VSCMG_STEP_INPUT_NOT_FINITE
 * (a held input has: checked first); x is left as it was unless VSCMG_STEP_OK. */
static int dormand_prince_step(Derivative f, int n, const double *k, double *x, const double *gdd,
                               const double *Od, const double *tau, double h, double tol, double *hint,
                               int max_substeps, int *substeps, long long *evaluations)
{
    const int size = 7 + 3 * n;
    double K[7][VSCMG_MAX_STATE], y[VSCMG_MAX_STATE], xc[VSCMG_MAX_STATE];
    if (size > VSCMG_MAX_STATE) return VSCMG_STEP_TOO_LARGE;
    for (int i = 0; i < n; ++i)
        if (!isfinite(gdd[i]) || !isfinite(Od[i])) return VSCMG_STEP_INPUT_NOT_FINITE;
    if (!isfinite(tau[0]) || !isfinite(tau[1]) || !isfinite(tau[2])) return VSCMG_STEP_INPUT_NOT_FINITE;
    *substeps = 0;
    if (h == 0.0) return VSCMG_STEP_OK;
    const double direction = h > 0 ? 1.0 : -1.0, span = fabs(h);
    double dt = *hint != 0.0 ? fmin(fabs(*hint), span) : span;
    double done = 0.0, hint_out = *hint;
    int steps = 0, tries = 0;
    memcpy(xc, x, size * sizeof(double));
    f(n, k, xc, gdd, Od, tau, K[0]);
    *evaluations += 1;
    while (span - done > 1e-13 * span) {
        dt = fmin(dt, span - done);
        const int final = dt >= span - done;
        const double s = direction * dt;
        for (int i = 1; i < 7; i++) {
            for (int e = 0; e < size; e++) {
                double acc = 0.0;
                for (int m = 0; m < i; m++) acc += A[i][m] * K[m][e];
                y[e] = xc[e] + s * acc;
            }
            f(n, k, y, gdd, Od, tau, K[i]);
        }
        *evaluations += 6;
        double norm = 0.0;
        int nan = 0;
        for (int e = 0; e < size; e++) {
            double acc = 0.0;
            for (int m = 0; m < 7; m++) acc += E[m] * K[m][e];
            const double scale = tol * (1.0 + fmax(fabs(xc[e]), fabs(y[e])));
            const double r = fabs(s * acc) / scale;
            if (isnan(r) || isnan(scale)) nan = 1;
            else if (r > norm) norm = r;
        }
        if (nan) norm = NAN;
        tries++;
        if (!isfinite(norm) && dt < 1e-9 * span) return VSCMG_STEP_DIVERGED;
        if (tries > max_substeps) return VSCMG_STEP_TOO_MANY;
        double grow;
        if (!isfinite(norm)) grow = 0.2;
        else if (norm == 0.0) grow = 5.0;
        else grow = fmin(5.0, fmax(0.2, 0.9 * pow(norm, -0.2)));
        if (norm <= 1.0) {
            done += dt;
            memcpy(xc, y, size * sizeof(double));
            memcpy(K[0], K[6], size * sizeof(double));
            steps++;
            hint_out = final ? fmax(hint_out, dt * grow) : dt * grow;
            dt *= grow;
        } else {
            dt *= grow;
            hint_out = dt;
        }
    }
    const double q = sqrt(xc[0] * xc[0] + xc[1] * xc[1] + xc[2] * xc[2] + xc[3] * xc[3]);
    for (int e = 0; e < 4; e++) xc[e] /= q;
    *substeps = steps;
    for (int e = 0; e < size; e++)
        if (!isfinite(xc[e])) return VSCMG_STEP_NOT_FINITE;
    memcpy(x, xc, size * sizeof(double));
    *hint = hint_out;
    return VSCMG_STEP_OK;
}

int vscmg_plant_step(int n, const double *k, double *x, const double *gdd, const double *Od, const double *tau,
                     double h, double tol, double *hint, int max_substeps, int *substeps, long long *evaluations,
                     double *out)
{
    const int status = dormand_prince_step(derivative, n, k, x, gdd, Od, tau, h, tol, hint, max_substeps, substeps,
                                           evaluations);
    if (status == VSCMG_STEP_OK && out) vscmg_plant_outputs(n, k, x, gdd, Od, tau, out);
    return status;
}

/* vscmg_plant_step for the torque-input plant: u_s, u_g [N m] held instead of the accelerations;
 * out (unless NULL): vscmg_torque_plant_outputs.  n <= VSCMG_MAX_UNITS, else VSCMG_STEP_TOO_LARGE. */
int vscmg_torque_plant_step(int n, const double *k, double *x, const double *u_s, const double *u_g,
                            const double *tau, double h, double tol, double *hint, int max_substeps, int *substeps,
                            long long *evaluations, double *out)
{
    if (n > VSCMG_MAX_UNITS) return VSCMG_STEP_TOO_LARGE;
    const int status = dormand_prince_step(torque_derivative, n, k, x, u_s, u_g, tau, h, tol, hint, max_substeps,
                                           substeps, evaluations);
    if (status == VSCMG_STEP_OK && out) vscmg_torque_plant_outputs(n, k, x, u_s, u_g, tau, out);
    return status;
}

/* The Plant's outputs (dynamics.diagnostics) at x for the inputs held over the last step:
 * beta(4) omega(3) gamma(n) gamma_dot(n) Omega(n) omega_dot(3) H_B(3) H_N(3) H_norm T_W P_W
 * T_total P_shaft u_s(n) u_g(n) I_T(9, row-major): 30 + 5n values. */
void vscmg_plant_outputs(int n, const double *k, const double *x, const double *gdd, const double *Od,
                         const double *tau, double *out)
{
    const double *omega = x + 4, *gamma = x + 7, *gamma_dot = x + 7 + n, *Omega = x + 7 + 2 * n;
    double w_dot[3], I[6], Iw[3], h[3];
    omega_dot(n, k, omega, gamma, gamma_dot, Omega, gdd, Od, tau, w_dot, I, Iw, h);
    double *o = out;
    memcpy(o, x, (7 + 3 * n) * sizeof(double));
    o += 7 + 3 * n;
    o[0] = w_dot[0]; o[1] = w_dot[1]; o[2] = w_dot[2];
    const double H1 = Iw[0] + h[0], H2 = Iw[1] + h[1], H3 = Iw[2] + h[2];
    o[3] = H1; o[4] = H2; o[5] = H3;
    /* H_N = L_BN^T H_B (attitude.dcm_from_quaternion) */
    const double b0 = x[0], b1 = x[1], b2 = x[2], b3 = x[3];
    const double d = b0 * b0 - (b1 * b1 + b2 * b2 + b3 * b3);
    const double L[3][3] = {
        {d + 2 * b1 * b1, 2 * b1 * b2 + 2 * b0 * b3, 2 * b1 * b3 - 2 * b0 * b2},
        {2 * b2 * b1 - 2 * b0 * b3, d + 2 * b2 * b2, 2 * b2 * b3 + 2 * b0 * b1},
        {2 * b3 * b1 + 2 * b0 * b2, 2 * b3 * b2 - 2 * b0 * b1, d + 2 * b3 * b3},
    };
    for (int i = 0; i < 3; i++) o[6 + i] = L[0][i] * H1 + L[1][i] * H2 + L[2][i] * H3;
    o[9] = sqrt(H1 * H1 + H2 * H2 + H3 * H3);
    double T_W = 0, T_g = 0, P_W = 0, P_shaft = 0;
    double *u_s = o + 14, *u_g = o + 14 + n;
    for (int j = 0; j < n; j++) {
        const double *u = UNIT(k, j), *g = u + 6;
        const double J_s = u[9], J_t = u[10], J_g = u[11], I_Ws = u[12];
        const double c = cos(gamma[j]), s = sin(gamma[j]);
        double a[6];
        for (int i = 0; i < 3; i++) { a[i] = c * u[i] + s * u[3 + i]; a[3 + i] = c * u[3 + i] - s * u[i]; }
        const double w_s = omega[0] * a[0] + omega[1] * a[1] + omega[2] * a[2];
        const double w_t = omega[0] * a[3] + omega[1] * a[4] + omega[2] * a[5];
        const double us = I_Ws * (Od[j] + (w_dot[0] * a[0] + w_dot[1] * a[1] + w_dot[2] * a[2]) + gamma_dot[j] * w_t);
        const double ug = J_g * ((w_dot[0] * g[0] + w_dot[1] * g[1] + w_dot[2] * g[2]) + gdd[j])
                          - (J_s - J_t) * w_s * w_t - I_Ws * Omega[j] * w_t;
        u_s[j] = us;
        u_g[j] = ug;
        T_W += 0.5 * I_Ws * Omega[j] * Omega[j];
        T_g += 0.5 * J_g * gamma_dot[j] * gamma_dot[j];
        P_W += I_Ws * Omega[j] * Od[j];
        P_shaft += us * Omega[j] + ug * gamma_dot[j];
    }
    o[10] = T_W;
    o[11] = P_W;
    o[12] = 0.5 * (omega[0] * Iw[0] + omega[1] * Iw[1] + omega[2] * Iw[2])
            + (omega[0] * h[0] + omega[1] * h[1] + omega[2] * h[2]) + T_g + T_W;
    o[13] = P_shaft;
    double *IT = o + 14 + 2 * n;
    IT[0] = I[0]; IT[1] = I[1]; IT[2] = I[2];
    IT[3] = I[1]; IT[4] = I[3]; IT[5] = I[4];
    IT[6] = I[2]; IT[7] = I[4]; IT[8] = I[5];
}

/* The TorquePlant's outputs (dynamics.torque_diagnostics) at x for the torques held over the last
 * step: vscmg_plant_outputs at the accelerations they produce, with u_s_load(n) u_g_load(n) in the
 * slots of u_s, u_g, then gamma_ddot(n) Omega_dot(n) after I_T: 30 + 7n values. */
void vscmg_torque_plant_outputs(int n, const double *k, const double *x, const double *u_s, const double *u_g,
                                const double *tau, double *out)
{
    double w_dot[3], gdd[VSCMG_MAX_UNITS], Od[VSCMG_MAX_UNITS];
    if (n > VSCMG_MAX_UNITS) return;
    torque_accelerations(n, k, x, u_s, u_g, tau, w_dot, gdd, Od);
    vscmg_plant_outputs(n, k, x, gdd, Od, tau, out);
    double *load_s = out + 21 + 3 * n, *load_g = out + 21 + 4 * n, *acc = out + 30 + 5 * n;
    for (int j = 0; j < n; j++) {
        const double *u = UNIT(k, j);
        load_s[j] -= u[12] * Od[j];  /* u_s - I_Ws Omega_dot */
        load_g[j] -= u[11] * gdd[j]; /* u_g - J_g gamma_ddot */
        acc[j] = gdd[j];
        acc[n + j] = Od[j];
    }
}

/* -------------------------------------------------------------- controller -- */

/* (lowest, highest) eigenvalue of the symmetric [[a b c] [b d e] [c e f]] (closed form; numpy's eigvalsh in steering.singularity_measure) */
static void eigen_extremes(double a, double b, double c, double d, double e, double f, double *low, double *high)
{
    const double p1 = b * b + c * c + e * e, q = (a + d + f) / 3.0;
    if (p1 <= 1e-30 * (a * a + d * d + f * f)) {
        *low = fmin(a, fmin(d, f));
        *high = fmax(a, fmax(d, f));
        return;
    }
    const double p = sqrt(((a - q) * (a - q) + (d - q) * (d - q) + (f - q) * (f - q) + 2.0 * p1) / 6.0);
    const double a_ = (a - q) / p, d_ = (d - q) / p, f_ = (f - q) / p, b_ = b / p, c_ = c / p, e_ = e / p;
    const double r = 0.5 * (a_ * (d_ * f_ - e_ * e_) - b_ * (b_ * f_ - e_ * c_) + c_ * (b_ * e_ - d_ * c_));
    const double phi = acos(fmin(1.0, fmax(-1.0, r))) / 3.0;
    *low = q + 2.0 * p * cos(phi + 2.0943951023931953 /* 2.0 * math.pi / 3.0 */);
    *high = q + 2.0 * p * cos(phi);
}


static void dcm(double b0, double b1, double b2, double b3, double L[3][3])
{
    L[0][0] = b0 * b0 + b1 * b1 - b2 * b2 - b3 * b3; L[0][1] = 2.0 * (b1 * b2 + b0 * b3); L[0][2] = 2.0 * (b1 * b3 - b0 * b2);
    L[1][0] = 2.0 * (b1 * b2 - b0 * b3); L[1][1] = b0 * b0 - b1 * b1 + b2 * b2 - b3 * b3; L[1][2] = 2.0 * (b2 * b3 + b0 * b1);
    L[2][0] = 2.0 * (b1 * b3 + b0 * b2); L[2][1] = 2.0 * (b2 * b3 - b0 * b1); L[2][2] = b0 * b0 - b1 * b1 - b2 * b2 + b3 * b3;
}


/* The Controller block.  gains: K(9, row-major) k law; steer: W_s0 W_g0 mu lambda CONDITION_LIMIT
 * POWER_PIVOT_LIMIT MIN_QUATERNION_NORM; in: beta_r(4) omega_r(3) omega_r_dot(3) P_ref beta_m(4)
 * omega_m(3) gamma_m(n) gamma_dot_m(n) Omega_m(n); out: gamma_ddot_c(n) Omega_dot_c(n)
 * gamma_dot_d(n) tau_r(3) delta W_s beta_err(4) omega_err(3); *robust: 1 = C1 W C1^T damped,
 * 2 = C2 P_N C2^T damped.  VSCMG_CONTROL_GRAM_LOST: the Gram matrix lost its digits (the caller takes
 * the SVD path of the Python kernel); VSCMG_CONTROL_NO_ATTITUDE: a quaternion is too short (the caller
 * commands nothing); VSCMG_CONTROL_NOT_FINITE: an input is NaN or infinite (the caller names it); out is
 * then not written. */
int vscmg_controller(int n, const double *k, const double *gains, const double *steer, const double *in,
                     double *out, int *robust_out)
{
    if (n > VSCMG_MAX_UNITS) return VSCMG_CONTROL_TOO_LARGE;
    for (int i = 0; i < 18 + 3 * n; ++i)
        if (!isfinite(in[i])) return VSCMG_CONTROL_NOT_FINITE;
    const double *beta_r_in = in, *wr = in + 4, *wrd = in + 7, P_ref = in[10], *beta_in = in + 11,
                 *omega = in + 15, *gamma = in + 18, *gamma_dot = in + 18 + n, *Omega = in + 18 + 2 * n;
    const double nr = sqrt(beta_r_in[0] * beta_r_in[0] + beta_r_in[1] * beta_r_in[1] + beta_r_in[2] * beta_r_in[2]
                           + beta_r_in[3] * beta_r_in[3]);
    const double nm = sqrt(beta_in[0] * beta_in[0] + beta_in[1] * beta_in[1] + beta_in[2] * beta_in[2]
                           + beta_in[3] * beta_in[3]);
    if (fmin(nr, nm) < steer[6]) return VSCMG_CONTROL_NO_ATTITUDE;
    const double b0 = beta_in[0] / nm, b1 = beta_in[1] / nm, b2 = beta_in[2] / nm, b3 = beta_in[3] / nm;
    const double r0 = beta_r_in[0] / nr, r1 = beta_r_in[1] / nr, r2 = beta_r_in[2] / nr, r3 = beta_r_in[3] / nr;
    const double w1 = omega[0], w2 = omega[1], w3 = omega[2];
    double a11 = k[0], a12 = k[1], a13 = k[2], a22 = k[3], a23 = k[4], a33 = k[5];
    double gs[VSCMG_MAX_UNITS][3], gt[VSCMG_MAX_UNITS][3];
    for (int j = 0; j < n; j++) {
        const double *u = UNIT(k, j), J_s = u[9], J_t = u[10];
        const double c = cos(gamma[j]), s = sin(gamma[j]);
        for (int i = 0; i < 3; i++) { gs[j][i] = c * u[i] + s * u[3 + i]; gt[j][i] = c * u[3 + i] - s * u[i]; }
        a11 += J_s * gs[j][0] * gs[j][0] + J_t * gt[j][0] * gt[j][0];
        a12 += J_s * gs[j][0] * gs[j][1] + J_t * gt[j][0] * gt[j][1];
        a13 += J_s * gs[j][0] * gs[j][2] + J_t * gt[j][0] * gt[j][2];
        a22 += J_s * gs[j][1] * gs[j][1] + J_t * gt[j][1] * gt[j][1];
        a23 += J_s * gs[j][1] * gs[j][2] + J_t * gt[j][1] * gt[j][2];
        a33 += J_s * gs[j][2] * gs[j][2] + J_t * gt[j][2] * gt[j][2];
    }
#define I_T(x1, x2, x3, o) do { (o)[0] = a11 * (x1) + a12 * (x2) + a13 * (x3); \
        (o)[1] = a12 * (x1) + a22 * (x2) + a23 * (x3); (o)[2] = a13 * (x1) + a23 * (x2) + a33 * (x3); } while (0)
    double Iw[3], gyro[3], tau[3], dw[3], Iwrd[3], beta_err[4];
    I_T(w1, w2, w3, Iw);
    gyro[0] = w2 * Iw[2] - w3 * Iw[1];
    gyro[1] = w3 * Iw[0] - w1 * Iw[2];
    gyro[2] = w1 * Iw[1] - w2 * Iw[0];
    const double *K = gains, kk = gains[9];
    if ((int)gains[10] == 1) {
        dw[0] = w1 - wr[0]; dw[1] = w2 - wr[1]; dw[2] = w3 - wr[2];
        const double qtr[3] = {-b1 * r0 + b0 * r1 + b3 * r2 - b2 * r3, -b2 * r0 - b3 * r1 + b0 * r2 + b1 * r3,
                               -b3 * r0 + b2 * r1 - b1 * r2 + b0 * r3};
        I_T(wrd[0], wrd[1], wrd[2], Iwrd);
        for (int i = 0; i < 3; i++)
            tau[i] = K[3 * i] * dw[0] + K[3 * i + 1] * dw[1] + K[3 * i + 2] * dw[2] - kk * qtr[i] - Iwrd[i] - gyro[i];
        beta_err[0] = b0 - r0; beta_err[1] = b1 - r1; beta_err[2] = b2 - r2; beta_err[3] = b3 - r3;
    } else {
        double LB[3][3], LR[3][3], L[3][3], wrB[3], wrdB[3], wxwr[3], Iwxwr[3];
        dcm(b0, b1, b2, b3, LB);
        dcm(r0, r1, r2, r3, LR);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) L[i][j] = LB[i][0] * LR[j][0] + LB[i][1] * LR[j][1] + LB[i][2] * LR[j][2];
        for (int i = 0; i < 3; i++) {
            wrB[i] = L[i][0] * wr[0] + L[i][1] * wr[1] + L[i][2] * wr[2];
            wrdB[i] = L[i][0] * wrd[0] + L[i][1] * wrd[1] + L[i][2] * wrd[2];
        }
        dw[0] = w1 - wrB[0]; dw[1] = w2 - wrB[1]; dw[2] = w3 - wrB[2];
        double d[4] = {b0 * r0 + b1 * r1 + b2 * r2 + b3 * r3, r0 * b1 - b0 * r1 + (b2 * r3 - b3 * r2),
                       r0 * b2 - b0 * r2 + (b3 * r1 - b1 * r3), r0 * b3 - b0 * r3 + (b1 * r2 - b2 * r1)};
        if (d[0] < 0.0)
            for (int i = 0; i < 4; i++) d[i] = -d[i];
        I_T(wrdB[0], wrdB[1], wrdB[2], Iwrd);
        wxwr[0] = w2 * wrB[2] - w3 * wrB[1];
        wxwr[1] = w3 * wrB[0] - w1 * wrB[2];
        wxwr[2] = w1 * wrB[1] - w2 * wrB[0];
        I_T(wxwr[0], wxwr[1], wxwr[2], Iwxwr);
        for (int i = 0; i < 3; i++)
            tau[i] = K[3 * i] * dw[0] + K[3 * i + 1] * dw[1] + K[3 * i + 2] * dw[2] + kk * d[i + 1] - gyro[i] - Iwrd[i]
                     + Iwxwr[i];
        memcpy(beta_err, d, sizeof d);
    }
#undef I_T
    /* C1 = [E D] column by column, E Omega */
    double cols[2 * VSCMG_MAX_UNITS][3];
    double e1 = 0, e2 = 0, e3 = 0;
    for (int j = 0; j < n; j++) {
        const double I_Ws = UNIT(k, j)[12];
        for (int i = 0; i < 3; i++) cols[j][i] = gs[j][i] * I_Ws;
        e1 += gs[j][0] * I_Ws * Omega[j];
        e2 += gs[j][1] * I_Ws * Omega[j];
        e3 += gs[j][2] * I_Ws * Omega[j];
    }
    for (int j = 0; j < n; j++) {
        const double *u = UNIT(k, j), *g = u + 6, J_s = u[9], J_t = u[10], J_g = u[11], I_Ws = u[12];
        const double dJ = J_s - J_t;
        const double w_s = w1 * gs[j][0] + w2 * gs[j][1] + w3 * gs[j][2];
        const double w_t = w1 * gt[j][0] + w2 * gt[j][1] + w3 * gt[j][2];
        const double e_s = dw[0] * gs[j][0] + dw[1] * gs[j][1] + dw[2] * gs[j][2];
        const double e_t = dw[0] * gt[j][0] + dw[1] * gt[j][1] + dw[2] * gt[j][2];
        const double along_t = I_Ws * Omega[j] + dJ * w_s - 0.5 * dJ * e_s, along_s = dJ * w_t - 0.5 * dJ * e_t;
        const double wxg[3] = {w2 * g[2] - w3 * g[1], w3 * g[0] - w1 * g[2], w1 * g[1] - w2 * g[0]};
        for (int i = 0; i < 3; i++) cols[n + j][i] = gt[j][i] * along_t + gs[j][i] * along_s + wxg[i] * J_g;
    }
    const double F_pv[3] = {tau[0] - (w2 * e3 - w3 * e2), tau[1] - (w3 * e1 - w1 * e3), tau[2] - (w1 * e2 - w2 * e1)};
    double G[6] = {0};
    for (int c = 0; c < 2 * n; c++) {
        const double x = cols[c][0], y = cols[c][1], z = cols[c][2];
        G[0] += x * x; G[1] += x * y; G[2] += x * z; G[3] += y * y; G[4] += y * z; G[5] += z * z;
    }
    double low, high;
    eigen_extremes(G[0], G[1], G[2], G[3], G[4], G[5], &low, &high);
    if (!(low > 1e-8 * high)) return VSCMG_CONTROL_GRAM_LOST;
    const double delta = sqrt(low);
    const double W_s = steer[0] * exp(-steer[2] * delta);
    double weights[2 * VSCMG_MAX_UNITS];
    for (int j = 0; j < n; j++) { weights[j] = W_s; weights[n + j] = steer[1]; }
    double S[6] = {0};
    for (int c = 0; c < 2 * n; c++) {
        const double w = weights[c], x = cols[c][0], y = cols[c][1], z = cols[c][2];
        S[0] += w * x * x; S[1] += w * x * y; S[2] += w * x * z; S[3] += w * y * y; S[4] += w * y * z; S[5] += w * z * z;
    }
    int robust = 0;
    double a_low, a_high;
    eigen_extremes(S[0], S[1], S[2], S[3], S[4], S[5], &a_low, &a_high);
    a_high = fmax(a_high, 1e-300);
    if (!(a_low > a_high / steer[4])) {
        const double damp = a_high / steer[4];
        S[0] += damp; S[3] += damp; S[5] += damp;
        robust |= 1;
    }
    double y[3], z_[3], u0[2 * VSCMG_MAX_UNITS], v[2 * VSCMG_MAX_UNITS], C2[2 * VSCMG_MAX_UNITS], c1c2[3] = {0, 0, 0};
    solve_sym(S, F_pv, y);
    for (int c = 0; c < 2 * n; c++)
        u0[c] = weights[c] * (cols[c][0] * y[0] + cols[c][1] * y[1] + cols[c][2] * y[2]);
    for (int j = 0; j < n; j++) { C2[j] = UNIT(k, j)[12] * Omega[j]; C2[n + j] = 0.0; }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < n; j++) c1c2[i] += cols[j][i] * C2[j];
    solve_sym(S, c1c2, z_);
    for (int c = 0; c < 2 * n; c++)
        v[c] = C2[c] - weights[c] * (cols[c][0] * z_[0] + cols[c][1] * z_[1] + cols[c][2] * z_[2]);
    double pivot = 0, scale = 0, P_m = P_ref;
    for (int c = 0; c < n; c++) { pivot += C2[c] * v[c]; scale += C2[c] * C2[c]; }
    for (int c = 0; c < n; c++) P_m -= C2[c] * u0[c];
    double *gamma_ddot_c = out, *Omega_dot_c = out + n, *gamma_dot_d = out + 2 * n;
    double uu[2 * VSCMG_MAX_UNITS];
    if (scale == 0.0) {
        memcpy(uu, u0, 2 * n * sizeof(double));
        if (P_m != 0.0) robust |= 2;
    } else {
        if (!(pivot > steer[5] * scale)) {
            pivot += steer[5] * scale;
            robust |= 2;
        }
        const double f = P_m / pivot;
        for (int c = 0; c < 2 * n; c++) uu[c] = u0[c] + v[c] * f;
    }
    for (int j = 0; j < n; j++) {
        gamma_dot_d[j] = uu[n + j];
        Omega_dot_c[j] = uu[j];
        gamma_ddot_c[j] = steer[3] * (uu[n + j] - gamma_dot[j]);
    }
    double *rest = out + 3 * n;
    rest[0] = tau[0]; rest[1] = tau[1]; rest[2] = tau[2];
    rest[3] = delta;
    rest[4] = W_s;
    for (int i = 0; i < 4; i++) rest[5 + i] = beta_err[i];
    for (int i = 0; i < 3; i++) rest[9 + i] = dw[i];
    *robust_out = robust;
    return VSCMG_CONTROL_OK;
}

/* ---------------------------------------------------------------- pointing -- */

typedef struct { double v[3][3]; } Jet;  /* value, first and second time derivative of a vector */

static void cross3(const double *a, const double *b, double *o)
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* (a x b) and its derivatives by the product rule (pointing._cross) */
static Jet jet_cross(const Jet *a, const Jet *b)
{
    Jet o;
    double p[3], q[3], r[3];
    cross3(a->v[0], b->v[0], o.v[0]);
    cross3(a->v[1], b->v[0], p);
    cross3(a->v[0], b->v[1], q);
    for (int i = 0; i < 3; i++) o.v[1][i] = p[i] + q[i];
    cross3(a->v[2], b->v[0], p);
    cross3(a->v[1], b->v[1], q);
    cross3(a->v[0], b->v[2], r);
    for (int i = 0; i < 3; i++) o.v[2][i] = p[i] + 2.0 * q[i] + r[i];
    return o;
}

/* a/|a| as a jet (pointing._normalize) */
static Jet jet_normalize(const Jet *a)
{
    const double s0 = dot3(a->v[0], a->v[0]), s1 = 2.0 * dot3(a->v[0], a->v[1]);
    const double s2 = 2.0 * (dot3(a->v[1], a->v[1]) + dot3(a->v[0], a->v[2]));
    const double r0 = pow(s0, -0.5), r1 = -0.5 * pow(s0, -1.5) * s1;
    const double r2 = 0.75 * pow(s0, -2.5) * s1 * s1 - 0.5 * pow(s0, -1.5) * s2;
    Jet o;
    for (int i = 0; i < 3; i++) {
        o.v[0][i] = r0 * a->v[0][i];
        o.v[1][i] = r0 * a->v[1][i] + r1 * a->v[0][i];
        o.v[2][i] = r0 * a->v[2][i] + 2.0 * r1 * a->v[1][i] + r2 * a->v[0][i];
    }
    return o;
}

/* Euler parameters of a rotation matrix, b0 >= 0 (attitude.quaternion_from_dcm) */
static void quaternion_from_dcm(const double c[3][3], double *b)
{
    const double trace = c[0][0] + c[1][1] + c[2][2];
    const double sq[4] = {(1.0 + trace) / 4.0, (1.0 + 2.0 * c[0][0] - trace) / 4.0,
                          (1.0 + 2.0 * c[1][1] - trace) / 4.0, (1.0 + 2.0 * c[2][2] - trace) / 4.0};
    int i = 0;
    for (int j = 1; j < 4; j++)
        if (sq[j] > sq[i]) i = j;
    b[i] = sqrt(sq[i]);
    const double p01 = (c[1][2] - c[2][1]) / 4.0, p02 = (c[2][0] - c[0][2]) / 4.0, p03 = (c[0][1] - c[1][0]) / 4.0;
    const double p12 = (c[0][1] + c[1][0]) / 4.0, p13 = (c[2][0] + c[0][2]) / 4.0, p23 = (c[1][2] + c[2][1]) / 4.0;
    if (i == 0) { b[1] = p01 / b[0]; b[2] = p02 / b[0]; b[3] = p03 / b[0]; }
    else if (i == 1) { b[0] = p01 / b[1]; b[2] = p12 / b[1]; b[3] = p13 / b[1]; }
    else if (i == 2) { b[0] = p02 / b[2]; b[1] = p12 / b[2]; b[3] = p23 / b[2]; }
    else { b[0] = p03 / b[3]; b[1] = p13 / b[3]; b[2] = p23 / b[3]; }
    if (b[0] < 0.0)
        for (int j = 0; j < 4; j++) b[j] = -b[j];
    const double norm = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2] + b[3] * b[3]);
    for (int j = 0; j < 4; j++) b[j] /= norm;
}


/* The target-pointing reference at t (pointing.TargetPointing.__call__ with orbit.KeplerOrbit.state
 * and orbit.rotating_target).  orbit: a e n M0 mu sqrt(1-e^2) sqrt(mu a) P(3) Q(3); target:
 * r0(3) earth_rate sun(3) SINGULAR_LIMIT.  out: beta_r(4) omega_r(3) omega_r_dot(3) r(3) (the
 * spacecraft position).  VSCMG_POINTING_SINGULAR: |z_R x l_s| < SINGULAR_LIMIT, its value in *size. */
int vscmg_pointing(const double *orbit, const double *target, double t, double *out, double *size)
{
    const double a = orbit[0], e = orbit[1], n = orbit[2], M0 = orbit[3], mu = orbit[4], root = orbit[5],
                 h = orbit[6], *P = orbit + 7, *Q = orbit + 10;
    /* eccentric anomaly (KeplerOrbit.eccentric_anomaly) */
    const double M = remainder(M0 + n * t, 2.0 * 3.141592653589793);
    double E = M + e * sin(M);
    for (int it = 0; it < 50; it++) {
        const double step = (E - e * sin(E) - M) / (1.0 - e * cos(E));
        E -= step;
        if (fabs(step) <= 4e-16 * fmax(1.0, fabs(E))) break;
    }
    const double cE = cos(E), sE = sin(E);
    const double x = a * (cE - e), y = a * root * sE, r = a * (1.0 - e * cE);
    const double k = h / r, vx = -sE, vy = root * cE, g = -mu / (r * r * r);
    double rs[3], vs[3], as[3];
    for (int i = 0; i < 3; i++) {
        rs[i] = x * P[i] + y * Q[i];
        vs[i] = k * (vx * P[i] + vy * Q[i]);
        as[i] = g * rs[i];
    }
    /* the ground target (rotating_target) */
    const double *r0 = target, rate = target[3], *sun = target + 4, limit = target[7];
    const double c = cos(rate * t), s = sin(rate * t);
    const double rt[3] = {c * r0[0] - s * r0[1], s * r0[0] + c * r0[1], r0[2]};
    const double vt[3] = {rate * -rt[1], rate * rt[0], rate * 0.0};
    const double at[3] = {rate * -vt[1], rate * vt[0], rate * 0.0};
    Jet line, sun_jet;
    for (int i = 0; i < 3; i++) {
        line.v[0][i] = rt[i] - rs[i];
        line.v[1][i] = vt[i] - vs[i];
        line.v[2][i] = at[i] - as[i];
        sun_jet.v[0][i] = sun[i];
        sun_jet.v[1][i] = sun_jet.v[2][i] = 0.0;
    }
    const Jet zj = jet_normalize(&line);
    const Jet y_raw = jet_cross(&zj, &sun_jet);
    *size = pow(dot3(y_raw.v[0], y_raw.v[0]), 0.5);
    if (*size < limit) return VSCMG_POINTING_SINGULAR;
    const Jet yj = jet_normalize(&y_raw);
    const Jet xj = jet_cross(&yj, &zj);
    double L[3][3][3];  /* L[d][row][col]: d-th derivative of L_RN = [x; y; z] */
    for (int d = 0; d < 3; d++)
        for (int i = 0; i < 3; i++) {
            L[d][0][i] = xj.v[d][i];
            L[d][1][i] = yj.v[d][i];
            L[d][2][i] = zj.v[d][i];
        }
    double M1[3][3], M2[3][3];  /* -L' L^T and -L'' L^T - L' L'^T */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            M1[i][j] = -dot3(L[1][i], L[0][j]);
            M2[i][j] = -dot3(L[2][i], L[0][j]) - dot3(L[1][i], L[1][j]);
        }
    quaternion_from_dcm(L[0], out);
    out[4] = 0.5 * (M1[2][1] - M1[1][2]);
    out[5] = 0.5 * (M1[0][2] - M1[2][0]);
    out[6] = 0.5 * (M1[1][0] - M1[0][1]);
    out[7] = 0.5 * (M2[2][1] - M2[1][2]);
    out[8] = 0.5 * (M2[0][2] - M2[2][0]);
    out[9] = 0.5 * (M2[1][0] - M2[0][1]);
    out[10] = rs[0]; out[11] = rs[1]; out[12] = rs[2];
    return VSCMG_POINTING_OK;
}

/* ------------------------------------------------------------------- drives -- */

static double clip(double x, double low, double high) { return x < low ? low : (x > high ? high : x); }

/* the friction torque at the axis speed w (actuators.DcMotor.friction; none for ideal and gain) */
static double drive_friction(int model, double coulomb, double viscous, double friction_speed, double w)
{
    if (model != VSCMG_DRIVE_MODEL_DC) return 0.0;
    return coulomb * clip(w / friction_speed, -1.0, 1.0) + viscous * w;
}

/* drives.Servo.step (advance = 0: the outputs) or .advance (advance = 1: the state) for one set of
 * n units; rate_reference NULL: the reference integrated from the commands (Servo._reference) */
void vscmg_drive(int n, const double *p, double *state, const double *command, const double *speed,
                 const double *load, const double *rate_reference, double h, int advance, double *out)
{
    /* the parameters in VSCMG_DRIVE_PARAMETERS_LAYOUT order */
    const double *q = p;
    const int model = (int)*q++, exact = *q++ != 0.0, compensation = *q++ != 0.0;
    const double K = *q++, tmax = *q++, speed_min = *q++, speed_max = *q++, gain = *q++, k_t = *q++, k_e = *q++;
    const double R = *q++, L = *q++, V_max = *q++, i_max = *q++, coulomb = *q++, viscous = *q++, ratio = *q++;
    const double efficiency = *q++, friction_speed = *q++;
    const double *units = q; /* per unit: inertia, effective inertia */
    const int torque_limited = isfinite(tmax), speed_limited = isfinite(speed_min) || isfinite(speed_max);
    const double k_axis = ratio * efficiency * k_t; /* axis torque per ampere (DcMotor.axis_gain) */
    const double x = h * R / L, decay = exp(-x), mean_factor = x > 0.0 ? -expm1(-x) / x : 1.0;
    double *current = state + 3, *reference = state + 3 + n, *reanchor = state + 3 + 2 * n;
    double *o_expected = out, *o_torque = out + n, *o_current = out + 2 * n, *o_voltage = out + 3 * n;
    double *o_demand = out + 4 * n + 1, *o_saturated = out + 5 * n + 1, *o_shortfall = out + 6 * n + 1;
    double *o_low = out + 7 * n + 1, *o_high = out + 8 * n + 1;
    double power = 0.0;
    int any_at_limit = 0;
    for (int j = 0; j < n; j++) {
        const double I = units[2 * j], I_eff = units[2 * j + 1], w = speed[j];
        double accel = command[j];
        if (K != 0.0) {
            double ref = w;
            if (rate_reference) ref = rate_reference[j];
            else if (state[1] != 0.0) ref = (state[2] != 0.0 && reanchor[j] != 0.0) ? w : reference[j];
            accel = command[j] + K * (ref - w);
        }
        double demand, torque = 0.0, i_mean = 0.0, voltage = 0.0, saturated = 0.0;
        if (exact) {
            demand = I * accel + load[j];
            torque = demand;
        } else {
            if (speed_limited) {
                const double low = fmin(0.0, (speed_min - w) / h), high = fmax(0.0, (speed_max - w) / h);
                accel = clip(accel, low, high);
            }
            demand = I * accel + load[j];
            if (compensation) demand = demand + drive_friction(model, coulomb, viscous, friction_speed, w);
            const double limited = torque_limited ? clip(demand, -tmax, tmax) : demand;
            int cut = 0;
            if (model == VSCMG_DRIVE_MODEL_DC) {
                const double rotor = (I_eff - I) * accel; /* torque spent on the reflected rotor */
                const double f = drive_friction(model, coulomb, viscous, friction_speed, w);
                const double wanted_torque = limited + rotor;
                const double i_request = wanted_torque / k_axis;
                double i_c = clip(i_request, -i_max, i_max);
                if (torque_limited) { /* tau_max held on the current (DcMotor._drive) */
                    const double t_low = f + rotor - tmax, t_high = f + rotor + tmax;
                    i_c = clip(i_c, t_low / k_axis, t_high / k_axis);
                }
                const double w_m = ratio * w;
                const double wanted = R * i_c + k_e * w_m;
                voltage = clip(wanted, -V_max, V_max);
                const double i_ss = (voltage - k_e * w_m) / R;
                const double i0 = state[0] != 0.0 ? i_ss : current[j];
                cut = i_c != i_request || voltage != wanted;
                if (advance) {
                    current[j] = i_ss + (i0 - i_ss) * decay;
                } else {
                    i_mean = i_ss + (i0 - i_ss) * mean_factor;
                    torque = k_axis * i_mean - f - rotor;
                }
            } else {
                torque = model == VSCMG_DRIVE_MODEL_GAIN ? gain * limited : limited;
                if (torque_limited) torque = clip(torque, -tmax, tmax);
            }
            saturated = (cut || limited != demand) ? 1.0 : 0.0; /* the same in the step and its advance */
        }
        if (advance) {
            if (!rate_reference && K != 0.0) { /* w_ref(t + h) = w_ref(t) + h a_c, re-anchored after a limit */
                double ref = w;
                if (state[1] != 0.0) ref = (state[2] != 0.0 && reanchor[j] != 0.0) ? w : reference[j];
                reference[j] = ref + h * command[j];
            }
            if (saturated > 0.0) any_at_limit = 1;
            reanchor[j] = saturated; /* this step's limits: where the next reference restarts */
            continue;
        }
        o_expected[j] = exact ? accel : (torque - load[j]) / I;
        o_torque[j] = torque;
        o_current[j] = i_mean;
        o_voltage[j] = voltage;
        o_demand[j] = demand;
        o_saturated[j] = saturated;
        o_shortfall[j] = saturated * fabs(demand - torque);
        power += model == VSCMG_DRIVE_MODEL_DC && !exact ? voltage * i_mean : torque * w;
        /* actuators.Motor.torque_range (DcMotor: current, voltage and torque limits, friction);
         * 0, 0 where unlimited (the FMU's convention) */
        double low = -tmax, high = tmax;
        if (model == VSCMG_DRIVE_MODEL_DC) {
            const double back_emf = k_e * ratio * w, f = drive_friction(model, coulomb, viscous, friction_speed, w);
            const double i_high = fmin(i_max, (V_max - back_emf) / R);
            const double i_low = fmax(-i_max, (-V_max - back_emf) / R);
            low = fmax(k_axis * i_low - f, low);
            high = fmin(k_axis * i_high - f, high);
        }
        const int finite = isfinite(low) && isfinite(high);
        o_low[j] = finite ? low : 0.0;
        o_high[j] = finite ? high : 0.0;
    }
    if (!advance) {
        out[4 * n] = power;
        return;
    }
    if (model == VSCMG_DRIVE_MODEL_DC) state[0] = 0.0; /* the first step taken: the armature runs on */
    if (!rate_reference && K != 0.0) state[1] = 1.0;
    state[2] = any_at_limit ? 1.0 : 0.0;
}

/* ---------------------------------------------------------------- estimator -- */

/* estimator.AttitudeEstimator.propagate: w = omega_m - bias held over h; beta <- L(w h) beta
 * (sensors.small_rotation); P <- Phi P Phi^T + Q, Phi = [[R, -J], [0, 1]] with R = exp(-[w x] h),
 * J = int_0^h exp(-[w x] s) ds (estimator._rotation_and_integral), Q the Farrenkopf noise of
 * sv2 = sigma_v^2, su2 = sigma_u^2.  P is 6x6, row-major. */
void vscmg_mekf_propagate(const double *omega_m, const double *bias, double *beta, double *P, double h, double sv2,
                          double su2)
{
    const double w[3] = {omega_m[0] - bias[0], omega_m[1] - bias[1], omega_m[2] - bias[2]};
    const double v[3] = {w[0] * h, w[1] * h, w[2] * h};
    const double angle = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (angle != 0.0) {
        const double s = sin(angle / 2.0) / angle;
        const double d0 = cos(angle / 2.0), d1 = s * v[0], d2 = s * v[1], d3 = s * v[2];
        const double b0 = beta[0], b1 = beta[1], b2 = beta[2], b3 = beta[3];
        double o[4] = {d0 * b0 - d1 * b1 - d2 * b2 - d3 * b3, d1 * b0 + d0 * b1 + d3 * b2 - d2 * b3,
                       d2 * b0 - d3 * b1 + d0 * b2 + d1 * b3, d3 * b0 + d2 * b1 - d1 * b2 + d0 * b3};
        const double norm = sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2] + o[3] * o[3]);
        const double sign = (o[0] * b0 + o[1] * b1 + o[2] * b2 + o[3] * b3) >= 0.0 ? 1.0 : -1.0; /* beta's sign */
        for (int i = 0; i < 4; i++) beta[i] = sign * (o[i] / norm);
    }
    const double W[3][3] = {{0.0, -w[2], w[1]}, {w[2], 0.0, -w[0]}, {-w[1], w[0], 0.0}};
    double W2[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) W2[i][j] = W[i][0] * W[0][j] + W[i][1] * W[1][j] + W[i][2] * W[2][j];
    const double a = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), x = a * h;
    double sine, one_cos, x_sine; /* R = 1 - W sine + W2 one_cos, J = h - W one_cos + W2 x_sine */
    if (x < 1e-4) {
        const double a2 = a * a;
        sine = h - a2 * h * h * h / 6.0;
        one_cos = h * h / 2.0 - a2 * h * h * h * h / 24.0;
        x_sine = h * h * h / 6.0 - a2 * h * h * h * h * h / 120.0;
    } else {
        sine = sin(x) / a;
        one_cos = (1.0 - cos(x)) / (a * a);
        x_sine = (x - sin(x)) / (a * a * a);
    }
    double Phi[6][6] = {{0.0}};
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            const double eye = i == j ? 1.0 : 0.0;
            Phi[i][j] = eye - W[i][j] * sine + W2[i][j] * one_cos;
            Phi[i][3 + j] = -(eye * h - W[i][j] * one_cos + W2[i][j] * x_sine);
        }
        Phi[3 + i][3 + i] = 1.0;
    }
    double T[6][6];
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) {
            double sum = 0.0;
            for (int k = 0; k < 6; k++) sum += Phi[i][k] * P[6 * k + j];
            T[i][j] = sum;
        }
    const double q_tt = sv2 * h + su2 * h * h * h / 3.0, q_tb = -(su2 * h * h / 2.0), q_bb = su2 * h;
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) {
            double sum = 0.0;
            for (int k = 0; k < 6; k++) sum += T[i][k] * Phi[j][k];
            double q = 0.0;
            if (i % 3 == j % 3) q = (i < 3 && j < 3) ? q_tt : ((i >= 3 && j >= 3) ? q_bb : q_tb);
            P[6 * i + j] = sum + q;
        }
}
