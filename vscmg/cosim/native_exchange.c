/* The master's exchange of one communication point and the steps after it, compiled
 * (vscmg/cosim/native_exchange.py builds and binds it; vscmg/cosim/exchange.py is the same in Python).
 *
 * For each component in the visiting order: its early inputs gathered from the row and set
 * (fmi2SetReal), its Real outputs read straight into their columns (fmi2GetReal), its flags
 * (fmi2GetInteger) copied into theirs; then every component's late inputs.  Before each call
 * activity[1] says which call is under way, as the Python exchange does, so a supervisor can
 * name the call a crash or a hang happened in.  A call that returns fmi2Error or fmi2Fatal
 * (status > 1) ends the exchange: the return value says which (see FAILED).  The calls are
 * the FMUs' own functions; nothing here knows what an FMU computes.  Where ``seconds`` is not
 * NULL, each unit's calls are timed into seconds[i] (the time shares of a run's timed points).
 */
#define _POSIX_C_SOURCE 199309L
#include <stddef.h>
#include <time.h>

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*get_integer_fn)(void *, const unsigned int *, size_t, int *);
typedef int (*do_step_fn)(void *, double, double, int);

typedef struct {
    const ptrdiff_t *columns;     /* the row's columns the inputs come from */
    const unsigned int *vrs;  /* their value references */
    double *buffer;           /* gathered here, then set with one call */
    size_t n;
} vscmg_inputs;

typedef struct {
    void *component;
    set_real_fn set_real;
    get_real_fn get_real;
    get_integer_fn get_integer;
    do_step_fn do_step;
    vscmg_inputs early, late;
    const unsigned int *output_vrs;
    size_t n_outputs;
    ptrdiff_t output_offset;      /* column of the first Real output */
    const unsigned int *flag_vrs;
    size_t n_flags;
    ptrdiff_t flag_offset;       /* column of the first flag */
    int *flags;
    double code_set, code_get, code_step;
} vscmg_unit;

/* FAILED(i, call): unit i's call failed; call 1 fmi2SetReal, 2 fmi2GetReal, 3 fmi2GetInteger,
 * 4 fmi2DoStep. */
#define FAILED(i, call) ((int)(8 * ((i) + 1) + (call)))

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int set_inputs(const vscmg_unit *u, const vscmg_inputs *in, const double *row, volatile double *activity,
                      double *seconds)
{
    for (size_t j = 0; j < in->n; ++j)
        in->buffer[j] = row[in->columns[j]];
    activity[1] = u->code_set;
    double t0 = seconds ? now() : 0.0;
    int failed = u->set_real(u->component, in->vrs, in->n, in->buffer) > 1;
    if (seconds)
        *seconds += now() - t0;
    return failed;
}

int vscmg_exchange(const vscmg_unit *units, size_t count, double *row, volatile double *activity, double *seconds)
{
    for (size_t i = 0; i < count; ++i) {
        const vscmg_unit *u = units + i;
        double *own = seconds ? seconds + i : NULL;
        if (u->early.n && set_inputs(u, &u->early, row, activity, own))
            return FAILED(i, 1);
        activity[1] = u->code_get;
        double t0 = own ? now() : 0.0;
        if (u->get_real(u->component, u->output_vrs, u->n_outputs, row + u->output_offset) > 1)
            return FAILED(i, 2);
        if (u->n_flags) {
            if (u->get_integer(u->component, u->flag_vrs, u->n_flags, u->flags) > 1)
                return FAILED(i, 3);
            if (own)
                *own += now() - t0;
            for (size_t j = 0; j < u->n_flags; ++j)
                row[u->flag_offset + (ptrdiff_t)j] = (double)u->flags[j];
        } else if (own) {
            *own += now() - t0;
        }
    }
    for (size_t i = 0; i < count; ++i) {
        const vscmg_unit *u = units + i;
        if (u->late.n && set_inputs(u, &u->late, row, activity, seconds ? seconds + i : NULL))
            return FAILED(i, 1);
    }
    return 0;
}

int vscmg_step(const vscmg_unit *units, size_t count, double t, double h, volatile double *activity,
               double *seconds)
{
    for (size_t i = 0; i < count; ++i) {
        const vscmg_unit *u = units + i;
        activity[1] = u->code_step;
        double t0 = seconds ? now() : 0.0;
        if (u->do_step(u->component, t, h, 1) > 1)
            return FAILED(i, 4);
        if (seconds)
            seconds[i] += now() - t0;
    }
    return 0;
}
