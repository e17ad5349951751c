/* The part of the test FMUs shared by every model and both FMI versions.
 *
 * A model is a table of variables (variables.h, written by build.py from the model's
 * description there) and three functions: model_instantiate (after the start values are
 * set: read resources), model_outputs (outputs from inputs, parameters, states and time,
 * called before every get) and model_step (advance from t by h; STEP_OK or STEP_TERMINATE).
 * Every variable element owns one Value slot: floats in f (a Float32 rounded to float),
 * signed integers, Booleans and enumerations in i, UInt64 in u, strings and binaries in s
 * (n bytes). fmi2.c and fmi3.c map the FMI calls onto this; stubs.c has the functions the
 * test FMUs do not support (they return Error). A model may also check the entry into
 * Initialization Mode (Instance.initialize); one that returns FATAL is dead: the standard
 * allows no further call of it, and fmi2/fmi3 Terminate and FreeInstance then abort the
 * process (as a corrupted FMU may crash), so a master that calls them is caught. */
#ifndef FRAMEWORK_H
#define FRAMEWORK_H

#include <stddef.h>
#include <stdint.h>

enum { T_F64, T_F32, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64, T_BOOL, T_ENUM, T_STR, T_BIN };
enum { STEP_OK, STEP_TERMINATE };
enum { OK = 0, ERROR = 3, FATAL = 4 };

typedef struct { double f; int64_t i; uint64_t u; char *s; size_t n; } Value;
typedef struct { unsigned vr; int type; int slot; int count; } VarInfo;

#include "variables.h"

typedef struct Instance {
    Value v[NSLOTS];
    double time;        /* s: the end of the last step */
    long steps;         /* completed doSteps */
    int terminated;     /* the model asked to end the simulation */
    char resources[2048]; /* the resource folder, with a trailing '/' */
    void (*report)(struct Instance *, const char *message); /* an error to the logger */
    void *environment;
    int (*initialize)(struct Instance *); /* on entering Initialization Mode (NULL: OK) */
    int fatal;          /* initialize returned FATAL */
    const void *callbacks;
    char name[256];
} Instance;

#define V(name) (m->v[S_##name])
#define AT(name, k) (m->v[S_##name + (k)])

Instance *framework_new(const char *name, const char *resource_folder);
void framework_free(Instance *m);
int framework_initialize(Instance *m);
void framework_check_alive(const Instance *m);
int framework_access(Instance *m, const unsigned vr[], size_t nvr, int type, int type2,
                     int c_type, void *values, int set);
int framework_strings(Instance *m, const unsigned vr[], size_t nvr, int type,
                      const char *values[], size_t sizes[], int set);
void set_bytes(Value *value, const char *bytes, size_t n);
void set_text(Value *value, const char *text);

int model_instantiate(Instance *m);
void model_outputs(Instance *m);
int model_step(Instance *m, double t, double h);

#endif
