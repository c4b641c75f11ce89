/* A minimal non-Python FMI 2.0 co-simulation host, used by tests/test_native_host.py.
 *
 * usage: fmu_host LIBRARY RESOURCE_URI GUID STEPS STEP VR...
 * Loads the FMU binary with dlopen, instantiates it, initialises it, takes STEPS
 * steps of size STEP and prints "t v1 v2 ..." (the Reals at the value references
 * VR...) after initialisation and after every step.  Exit code 1 on any error.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...) {
    (void)env; (void)category;
    fprintf(stderr, "[%s status %d] %s\n", name, status, message);
}

typedef fmi2Component (*Instantiate)(const char *, int, const char *, const char *, const fmi2CallbackFunctions *,
                                     int, int);
typedef fmi2Status (*SetupExperiment)(fmi2Component, int, double, double, int, double);
typedef fmi2Status (*ModeChange)(fmi2Component);
typedef fmi2Status (*DoStep)(fmi2Component, double, double, int);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, double *);
typedef void (*FreeInstance)(fmi2Component);

#define LOAD(type, name) type name = (type)dlsym(lib, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 1; }
#define CHECK(call) if ((call) > 1) { fprintf(stderr, "%s failed\n", #call); return 1; }

int main(int argc, char **argv) {
    if (argc < 7) { fprintf(stderr, "usage: fmu_host LIBRARY RESOURCE_URI GUID STEPS STEP VR...\n"); return 2; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 1; }
    LOAD(Instantiate, fmi2Instantiate)
    LOAD(SetupExperiment, fmi2SetupExperiment)
    LOAD(ModeChange, fmi2EnterInitializationMode)
    LOAD(ModeChange, fmi2ExitInitializationMode)
    LOAD(DoStep, fmi2DoStep)
    LOAD(GetReal, fmi2GetReal)
    LOAD(ModeChange, fmi2Terminate)
    LOAD(FreeInstance, fmi2FreeInstance)

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("native", 1 /* fmi2CoSimulation */, argv[3], argv[2], &callbacks, 0, 1);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
    int steps = atoi(argv[4]);
    double h = atof(argv[5]);
    size_t nvr = (size_t)(argc - 6);
    fmi2ValueReference *vr = malloc(nvr * sizeof *vr);
    double *values = malloc(nvr * sizeof *values);
    for (size_t i = 0; i < nvr; i++) vr[i] = (fmi2ValueReference)atoi(argv[6 + i]);
    CHECK(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2ExitInitializationMode(c))
    for (int k = 0; k <= steps; k++) {
        if (k > 0) CHECK(fmi2DoStep(c, (k - 1) * h, h, 1))
        CHECK(fmi2GetReal(c, vr, nvr, values))
        printf("%.17g", k * h);
        for (size_t i = 0; i < nvr; i++) printf(" %.17g", values[i]);
        printf("\n");
    }
    CHECK(fmi2Terminate(c))
    fmi2FreeInstance(c);
    free(vr);
    free(values);
    return 0;
}
