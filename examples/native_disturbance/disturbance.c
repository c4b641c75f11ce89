/*
 * A native FMI 2.0 co-simulation Disturbance for the VSCMG Workbench, written in C.
 *
 * It has the Disturbance connectors of the workbench's block diagram (docs/models.md):
 * inputs beta[0..3], r_N[1..3], I_T[1,1]..I_T[3,3], gamma[1..n], Omega[1..n] and the
 * output tau_d[1..3] (N m, body frame B), and computes
 *   model none:             tau_d = 0
 *   model constant:         tau_d = offset
 *   model gravity_gradient: tau_d = 3 mu / |r|^3  r_B x (I_T r_B) + offset,
 *                             r_B = L_BN(beta) r_N / |r_N|  (beta scalar first, N -> B)
 *                             (the Python block's model = gravity_gradient, model_2 = constant)
 * from the current inputs (direct feedthrough).  N_UNITS (the number of VSCMGs) is set
 * when compiling; build.py writes the matching modelDescription.xml.
 *
 * Build: cc -shared -fPIC -O2 -DN_UNITS=4 -I<fmpy>/c-code disturbance.c -o Disturbance.so -lm
 *
 * Fault injection for the workbench's own tests (tests/faults), off unless compiled in:
 * -DFAULT_AT=5.0 -DFAULT_KIND=1|2|3 makes fmi2DoStep from t >= FAULT_AT segfault (1),
 * never return (2) or end the process with exit(3) (3): what a foreign FMU may do.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef N_UNITS
#define N_UNITS 4
#endif

#if defined(FAULT_AT) && FAULT_KIND == 1
#include <signal.h>
static void raise_segfault(void) { raise(SIGSEGV); }
#endif

/* the models' Integer codes: build.py passes the Python Disturbance's (vscmg/core/disturbances.py), so a
 * parameter set selects the same model in either FMU */
#if !defined(MODEL_NONE) || !defined(MODEL_CONSTANT) || !defined(MODEL_GRAVITY_GRADIENT)
#error "build with build.py, which defines MODEL_NONE, MODEL_CONSTANT and MODEL_GRAVITY_GRADIENT"
#endif

/* value references (build.py writes the same numbers into modelDescription.xml) */
enum {
    VR_TAU_D = 0,     /* 3 outputs */
    VR_BETA = 10,     /* 4 inputs */
    VR_R_N = 20,      /* 3 inputs */
    VR_I_T = 30,      /* 9 inputs, row-major */
    VR_GAMMA = 100,   /* N_UNITS inputs (accepted, unused) */
    VR_OMEGA = 200,   /* N_UNITS inputs (accepted, unused) */
    VR_OFFSET = 300,  /* 3 parameters */
    VR_MU = 303,      /* 1 parameter */
    VR_REAL_END = 304
};
enum { VR_MODEL = 0 }; /* Integer parameter */

typedef struct {
    fmi2Real real[VR_REAL_END];
    fmi2Integer model;
    fmi2String name;
    const fmi2CallbackFunctions *cb;
    int initialized;
} Instance;

static void say(Instance *c, fmi2Status status, const char *format, ...) {
    char text[512];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    if (c->cb && c->cb->logger) c->cb->logger(c->cb->componentEnvironment, c->name, status, "error", "%s", text);
}

static char *copy_text(const char *text) {
    size_t n = strlen(text) + 1;
    char *out = (char *)malloc(n);
    if (out) memcpy(out, text, n);
    return out;
}

static int is_real_vr(fmi2ValueReference vr) {
    return vr < 3 || (vr >= VR_BETA && vr < VR_BETA + 4) || (vr >= VR_R_N && vr < VR_R_N + 3) ||
           (vr >= VR_I_T && vr < VR_I_T + 9) || (vr >= VR_GAMMA && vr < VR_GAMMA + N_UNITS) ||
           (vr >= VR_OMEGA && vr < VR_OMEGA + N_UNITS) || (vr >= VR_OFFSET && vr < VR_REAL_END);
}

/* tau_d from the current inputs; 0 on success, -1 (with a message) otherwise */
static int compute(Instance *c) {
    fmi2Real *x = c->real, *tau = x + VR_TAU_D;
    const fmi2Real *b = x + VR_BETA, *rn = x + VR_R_N, *I = x + VR_I_T, *off = x + VR_OFFSET;
    int i;
    for (i = 0; i < 3; i++) tau[i] = 0.0;
    if (c->model == MODEL_NONE) return 0;
    for (i = 0; i < 3; i++) tau[i] = off[i];
    if (c->model == MODEL_CONSTANT) return 0;
    {
        double r = sqrt(rn[0] * rn[0] + rn[1] * rn[1] + rn[2] * rn[2]);
        double u[3], rb[3], Ir[3], L[3][3], k;
        double b0 = b[0], b1 = b[1], b2 = b[2], b3 = b[3];
        if (!(r > 0.0)) {
            say(c, fmi2Error, "Disturbance (native): the position r_N is the zero vector");
            return -1;
        }
        /* L_BN = (b0^2 - bv.bv) I + 2 bv bv^T - 2 b0 [bv x] */
        L[0][0] = b0 * b0 + b1 * b1 - b2 * b2 - b3 * b3;
        L[0][1] = 2.0 * (b1 * b2 + b0 * b3);
        L[0][2] = 2.0 * (b1 * b3 - b0 * b2);
        L[1][0] = 2.0 * (b1 * b2 - b0 * b3);
        L[1][1] = b0 * b0 - b1 * b1 + b2 * b2 - b3 * b3;
        L[1][2] = 2.0 * (b2 * b3 + b0 * b1);
        L[2][0] = 2.0 * (b1 * b3 + b0 * b2);
        L[2][1] = 2.0 * (b2 * b3 - b0 * b1);
        L[2][2] = b0 * b0 - b1 * b1 - b2 * b2 + b3 * b3;
        for (i = 0; i < 3; i++) u[i] = rn[i] / r;
        for (i = 0; i < 3; i++) rb[i] = L[i][0] * u[0] + L[i][1] * u[1] + L[i][2] * u[2];
        for (i = 0; i < 3; i++) Ir[i] = I[3 * i] * rb[0] + I[3 * i + 1] * rb[1] + I[3 * i + 2] * rb[2];
        k = 3.0 * x[VR_MU] / (r * r * r);
        tau[0] += k * (rb[1] * Ir[2] - rb[2] * Ir[1]);
        tau[1] += k * (rb[2] * Ir[0] - rb[0] * Ir[2]);
        tau[2] += k * (rb[0] * Ir[1] - rb[1] * Ir[0]);
    }
    return 0;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    (void)guid; (void)location; (void)visible; (void)logging;
    if (type != fmi2CoSimulation) return NULL;
    c = (Instance *)calloc(1, sizeof *c);
    if (!c) return NULL;
    c->cb = cb;
    c->name = copy_text(name ? name : "Disturbance");
    if (!c->name) { free(c); return NULL; }
    c->model = MODEL_NONE;
    c->real[VR_BETA] = 1.0;
    c->real[VR_MU] = 3.986004418e14;
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *s = (Instance *)c;
    if (!s) return;
    free((void *)s->name);
    free(s);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol, fmi2Real t0, fmi2Boolean stop_on,
                               fmi2Real stop) {
    (void)c; (void)tol_on; (void)tol; (void)t0; (void)stop_on; (void)stop;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *s = (Instance *)c;
    if (s->model != MODEL_NONE && s->model != MODEL_CONSTANT && s->model != MODEL_GRAVITY_GRADIENT) {
        say(s, fmi2Error, "Disturbance (native): parameter 'model': must be one of %d = none, %d = constant, "
                          "%d = gravity_gradient; got %d", MODEL_NONE, MODEL_CONSTANT, MODEL_GRAVITY_GRADIENT,
            (int)s->model);
        return fmi2Error;
    }
    if (!(s->real[VR_MU] > 0.0)) {
        say(s, fmi2Error, "Disturbance (native): parameter 'mu_earth': must be positive");
        return fmi2Error;
    }
    s->initialized = 1;
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Instance *s = (Instance *)c;
    memset(s->real, 0, sizeof s->real);
    s->model = MODEL_NONE;
    s->real[VR_BETA] = 1.0;
    s->real[VR_MU] = 3.986004418e14;
    s->initialized = 0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance *s = (Instance *)c;
    size_t i;
    if (compute(s) != 0) return fmi2Error;
    for (i = 0; i < n; i++) {
        if (!is_real_vr(vr[i])) { say(s, fmi2Error, "no Real variable with value reference %u", vr[i]); return fmi2Error; }
        value[i] = s->real[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance *s = (Instance *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (!is_real_vr(vr[i]) || vr[i] < 3) {
            say(s, fmi2Error, "Real variable %u cannot be set", vr[i]);
            return fmi2Error;
        }
        s->real[vr[i]] = value[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    Instance *s = (Instance *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_MODEL) return fmi2Error;
        value[i] = s->model;
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    Instance *s = (Instance *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_MODEL) return fmi2Error;
        s->model = value[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    (void)c; (void)vr; (void)value;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    (void)c; (void)vr; (void)value;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    (void)c; (void)vr; (void)value;
    return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    (void)c; (void)vr; (void)value;
    return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    (void)t; (void)no_prior;
    if (!(h > 0.0)) { say((Instance *)c, fmi2Error, "step size must be positive"); return fmi2Error; }
#ifdef FAULT_AT
    if (t >= FAULT_AT) {
#if FAULT_KIND == 1
        raise_segfault();
#elif FAULT_KIND == 2
        for (volatile unsigned long spin = 0;; spin++) { }
#else
        exit(3);
#endif
    }
#endif
    return fmi2OK; /* no state: tau_d follows the inputs */
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

/* not supported (canGetAndSetFMUstate="false", no derivatives) */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)c; (void)s; (void)n;
    return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)c; (void)s; (void)b; (void)n;
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)c; (void)b; (void)n; (void)s;
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)value;
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)value;
    return fmi2Error;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)c; (void)k; (void)v; return fmi2Discard; }
