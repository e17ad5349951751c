/* instance.h: the generic co-simulation instance that both FMI front ends (fmi2Functions.c,
 * fmi3Functions.c) wrap. It owns the variable values, the implicit solver and the logging,
 * and knows nothing of FMI types or of any particular model (see model.h).
 */
#ifndef COSIM_INSTANCE_H
#define COSIM_INSTANCE_H

#include <stddef.h>
#include "model.h"

typedef enum { STATUS_OK = 0, STATUS_WARNING = 1, STATUS_DISCARD = 2, STATUS_ERROR = 3, STATUS_FATAL = 4 } Status;

typedef enum {
    PHASE_INSTANTIATED,   /* after instantiate / reset: parameters and start values may be set */
    PHASE_INITIALIZATION, /* between enter and exit initialisation mode */
    PHASE_STEPPING,       /* after exit initialisation mode: doStep allowed */
    PHASE_TERMINATED,
    PHASE_FAILED          /* after an error: only get, reset and free are allowed */
} Phase;

/* Log sink: status, category ("logStatusError", "logEvents", ...) and a formatted message. */
typedef void (*LogFn)(void *env, const char *instance_name, Status status, const char *category, const char *message);

/* The solver's own tunable settings, exposed as FMU parameters after the model's variables. */
enum { SOLVER_RTOL, SOLVER_ATOL, SOLVER_H_MAX, N_SOLVER_SETTINGS };

typedef struct {
    double time;            /* current simulation time, s */
    double h_next;          /* substep size the error control proposes next, s (0: none yet) */
    Phase phase;
    int stale;              /* inputs or parameters changed since the outputs were computed */
    double *values;         /* [MODEL.n_values + N_SOLVER_SETTINGS], by value reference */
    double *memory;         /* the solver's linearisation, factorisations and last stages (instance.c) */
} InstanceState;

typedef struct {
    char *name;
    LogFn log;
    void *log_env;
    int logging_on;
    InstanceState state;
    /* scratch for the solver, allocated once at instantiation */
    double *W, *W_trial, *transformed, *state_scale, *G, *JG, *x_new, *x_e, *e, *rhs, *v, *work_w;
    double *u_t;                  /* the inputs at a time within the step (first-order hold) */
    int n_work_res;
    double step_rtol, step_atol;  /* the tolerances of the current doStep's error control */
    long long *work_iw;
    const double **work_arg;
    double **work_res;
    double start_time, stop_time;
    InstanceState **handed_out;   /* states given to the environment, freed with the instance */
    size_t n_handed_out, capacity_handed_out;
} Instance;

Instance *instance_new(const char *name, LogFn log, void *log_env, int logging_on);
void instance_free(Instance *inst);
Status instance_reset(Instance *inst);                 /* back to start values, PHASE_INSTANTIATED */
Status instance_setup(Instance *inst, double start_time, double stop_time); /* stop_time <= 0: none */
Status instance_enter_initialization(Instance *inst);
Status instance_exit_initialization(Instance *inst);   /* solves the consistent initial values */
Status instance_terminate(Instance *inst);

/* Values by value reference (see model.h for the layout; solver settings follow the model's;
 * the value reference instance_n_values() reads the time, FMI 3's independent variable). */
int instance_n_values(void);                           /* MODEL.n_values + N_SOLVER_SETTINGS */
Status instance_get(Instance *inst, const unsigned *vr, size_t n, double *value);
Status instance_set(Instance *inst, const unsigned *vr, size_t n, const double *value);

/* First time derivatives of inputs for the next doStep (order >= 1; orders above 1 are ignored). */
Status instance_set_input_derivatives(Instance *inst, const unsigned *vr, size_t n, const int *order, const double *value);

/* Advance from t to t + h, the inputs held or, with derivatives set, interpolated to first
 * order; t must equal the current time. */
Status instance_do_step(Instance *inst, double t, double h);

/* FMU state for rollback: a deep copy of InstanceState; serialised as a flat array of doubles. */
InstanceState *instance_get_state(Instance *inst, InstanceState *reuse); /* reuse may be NULL */
Status instance_set_state(Instance *inst, const InstanceState *s);
void instance_free_state(InstanceState *s);
/* Registry of the states handed to the environment: a foreign pointer can be refused, and
 * instance_free releases the states the environment did not free. */
int instance_track_state(Instance *inst, InstanceState *s);      /* 0 when out of memory */
int instance_owns_state(const Instance *inst, const InstanceState *s);
void instance_untrack_state(Instance *inst, const InstanceState *s);
size_t instance_serialized_size(void);                 /* bytes */
Status instance_serialize(const InstanceState *s, char *buffer, size_t size);
InstanceState *instance_deserialize(const char *buffer, size_t size);

const char *instance_phase_name(Phase phase);            /* "instantiated", "stepping", ... */

/* Formats and sends a message through the log sink (always for errors, else if logging_on). */
void instance_log(Instance *inst, Status status, const char *category, const char *fmt, ...);

#endif
