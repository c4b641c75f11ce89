/* The interface of kernels.c, declared once: kernels.c includes this file and vscmg/core/native.py
 * reads it (ctypes argument types from the prototypes, the status codes, MAX_UNITS and the layout
 * of every buffer from the defines), and the FMUs check their variables against the layouts.
 *
 * Format (native.py parses it, one declaration per line):
 *   #define VSCMG_<NAME> <integer>            a constant
 *   #define VSCMG_<NAME>_LAYOUT "<fields>"    a buffer: fields "name:size" in order, the size a
 *                                             number or n (one per unit); "*n" after a group in
 *                                             braces repeats it per unit
 *   <int|void> vscmg_<name>(<arguments>);     a function (int, double, pointers)
 * SI units; vectors in B unless the name says N or R.
 */
#ifndef VSCMG_KERNELS_H
#define VSCMG_KERNELS_H

#define VSCMG_MAX_UNITS 64 /* the largest n of the torque plant and the controller (stack buffers) */
#define VSCMG_MAX_STATE 256 /* the longest plant state (7 + 3n) */

/* plant steps */
#define VSCMG_STEP_OK 0
#define VSCMG_STEP_DIVERGED 1
#define VSCMG_STEP_TOO_MANY 2
#define VSCMG_STEP_TOO_LARGE 3
#define VSCMG_STEP_NOT_FINITE 4
#define VSCMG_STEP_INPUT_NOT_FINITE 5
/* the controller */
#define VSCMG_CONTROL_OK 0
#define VSCMG_CONTROL_GRAM_LOST 1
#define VSCMG_CONTROL_NO_ATTITUDE 2
#define VSCMG_CONTROL_TOO_LARGE 3
#define VSCMG_CONTROL_NOT_FINITE 4
/* the pointing reference */
#define VSCMG_POINTING_OK 0
#define VSCMG_POINTING_SINGULAR 1

/* I_fixed = I_sc + sum J_g g_g g_g^T (upper triangle), then per unit */
#define VSCMG_CONSTANTS_LAYOUT "I_fixed:6 {s0:3 t0:3 g:3 J_s:1 J_t:1 J_g:1 I_Ws:1}*n"
#define VSCMG_STATE_LAYOUT "beta:4 omega:3 gamma:n gamma_dot:n Omega:n"
/* the Plant FMU's and the TorquePlant FMU's outputs (dynamics.diagnostics, torque_diagnostics) */
#define VSCMG_PLANT_OUTPUTS_LAYOUT "beta:4 omega:3 gamma:n gamma_dot:n Omega:n omega_dot:3 H_B:3 H_N:3 H_norm:1 T_W:1 P_W:1 T_total:1 P_shaft:1 u_s:n u_g:n I_T:9"
#define VSCMG_TORQUE_PLANT_OUTPUTS_LAYOUT "beta:4 omega:3 gamma:n gamma_dot:n Omega:n omega_dot:3 H_B:3 H_N:3 H_norm:1 T_W:1 P_W:1 T_total:1 P_shaft:1 u_s_load:n u_g_load:n I_T:9 gamma_ddot:n Omega_dot:n"
/* the Controller FMU's inputs and outputs, its gains and steering constants */
#define VSCMG_CONTROLLER_INPUTS_LAYOUT "beta_r:4 omega_r:3 omega_r_dot:3 P_ref:1 beta_m:4 omega_m:3 gamma_m:n gamma_dot_m:n Omega_m:n"
#define VSCMG_CONTROLLER_OUTPUTS_LAYOUT "gamma_ddot_c:n Omega_dot_c:n gamma_dot_d:n tau_r:3 delta:1 W_s:1 beta_err:4 omega_err:3"
#define VSCMG_CONTROLLER_GAINS_LAYOUT "K:9 k:1 law:1"
#define VSCMG_CONTROLLER_STEERING_LAYOUT "W_s0:1 W_g0:1 mu:1 lambda:1 condition_limit:1 power_pivot_limit:1 min_quaternion_norm:1"
/* the target-pointing reference */
#define VSCMG_POINTING_ORBIT_LAYOUT "a:1 e:1 n_mean:1 M0:1 mu:1 root:1 h:1 P:3 Q:3"
#define VSCMG_POINTING_TARGET_LAYOUT "r0:3 earth_rate:1 sun:3 singular_limit:1"
#define VSCMG_POINTING_OUTPUTS_LAYOUT "beta_r:4 omega_r:3 omega_r_dot:3 r:3"
/* a servo drive (drives.Servo on an actuators.Motor; model 1 ideal, 2 gain, 3 DC, geared or not;
 * exact = an ideal motor without limits; torque_max, speed_min, speed_max +-inf for none) */
#define VSCMG_DRIVE_MODEL_IDEAL 1
#define VSCMG_DRIVE_MODEL_GAIN 2
#define VSCMG_DRIVE_MODEL_DC 3
#define VSCMG_DRIVE_PARAMETERS_LAYOUT "model:1 exact:1 friction_compensation:1 rate_gain:1 torque_max:1 speed_min:1 speed_max:1 gain:1 k_t:1 k_e:1 R:1 L:1 V_max:1 i_max:1 coulomb:1 viscous:1 ratio:1 efficiency:1 friction_speed:1 {inertia:1 effective_inertia:1}*n"
#define VSCMG_DRIVE_STATE_LAYOUT "steady_start:1 has_reference:1 has_reanchor:1 current:n reference:n reanchor:n"
/* the motor FMUs' outputs in their order (MotorSlave: the delivered block, then the servo's) */
#define VSCMG_DRIVE_OUTPUTS_LAYOUT "expected:n torque:n current:n voltage:n power:1 demand:n saturated:n shortfall:n limit_low:n limit_high:n"

int vscmg_plant_step(int n, const double *k, double *x, const double *gdd, const double *Od, const double *tau, double h, double tol, double *hint, int max_substeps, int *substeps, long long *evaluations, double *out);
void vscmg_plant_outputs(int n, const double *k, const double *x, const double *gdd, const double *Od, const double *tau, double *out);
int vscmg_torque_plant_step(int n, const double *k, double *x, const double *u_s, const double *u_g, const double *tau, double h, double tol, double *hint, int max_substeps, int *substeps, long long *evaluations, double *out);
void vscmg_torque_plant_outputs(int n, const double *k, const double *x, const double *u_s, const double *u_g, const double *tau, double *out);
int vscmg_controller(int n, const double *k, const double *gains, const double *steer, const double *in, double *out, int *robust_out);
void vscmg_drive(int n, const double *p, double *state, const double *command, const double *speed, const double *load, const double *rate_reference, double h, int advance, double *out);
void vscmg_mekf_propagate(const double *omega_m, const double *bias, double *beta, double *P, double h, double sv2, double su2);
int vscmg_pointing(const double *orbit, const double *target, double t, double *out, double *size);

#endif
