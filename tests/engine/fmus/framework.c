/* Instances and typed access to their variables (see framework.h). */
#include "framework.h"

#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const VarInfo VARIABLES[] = VARIABLE_TABLE;

void set_bytes(Value *value, const char *bytes, size_t n);

static void set_start_values(Value *v) { START_VALUES }

void set_bytes(Value *value, const char *bytes, size_t n) {
    free(value->s);
    value->s = malloc(n + 1);
    memcpy(value->s, bytes, n);
    value->s[n] = '\0';
    value->n = n;
}

void set_text(Value *value, const char *text) { set_bytes(value, text, strlen(text)); }

Instance *framework_new(const char *name, const char *resource_folder) {
    Instance *m = calloc(1, sizeof(Instance));
    snprintf(m->name, sizeof m->name, "%s", name ? name : "");
    snprintf(m->resources, sizeof m->resources, "%s", resource_folder ? resource_folder : "");
    set_start_values(m->v);
    return m;
}

void framework_free(Instance *m) {
    framework_check_alive(m);
    for (int k = 0; k < NSLOTS; k++) free(m->v[k].s);
    free(m);
}

int framework_initialize(Instance *m) {
    int status = m->initialize ? m->initialize(m) : OK;
    if (status == FATAL) m->fatal = 1;
    return status;
}

void framework_check_alive(const Instance *m) {
    if (m->fatal) abort();
}

static const VarInfo *find(Instance *m, unsigned vr, int type, int type2) {
    for (size_t k = 0; k < sizeof VARIABLES / sizeof VARIABLES[0]; k++)
        if (VARIABLES[k].vr == vr) {
            if (VARIABLES[k].type == type || VARIABLES[k].type == type2) return &VARIABLES[k];
            break;
        }
    char message[128];
    snprintf(message, sizeof message, "no variable of this type has value reference %u", vr);
    m->report(m, message);
    return NULL;
}

/* Get (set = 0) or set the variables vr[] of type `type` (or `type2`) through a C array of
 * `c_type` (a T_ code; T_BOOL: C bool; T_I32 also for FMI 2's int Booleans). */
int framework_access(Instance *m, const unsigned vr[], size_t nvr, int type, int type2,
                     int c_type, void *values, int set) {
    size_t k = 0;
    if (!set) model_outputs(m);
    for (size_t r = 0; r < nvr; r++) {
        const VarInfo *var = find(m, vr[r], type, type2);
        if (!var) return ERROR;
        for (int e = 0; e < var->count; e++, k++) {
            Value *x = &m->v[var->slot + e];
#define CASE(code, ctype, field, cast) case code: \
    if (set) x->field = cast ((ctype *)values)[k]; else ((ctype *)values)[k] = (ctype)x->field; break;
            switch (c_type) {
                CASE(T_F64, double, f, )
                CASE(T_F32, float, f, (double)(float))
                CASE(T_I8, int8_t, i, )
                CASE(T_U8, uint8_t, i, )
                CASE(T_I16, int16_t, i, )
                CASE(T_U16, uint16_t, i, )
                CASE(T_I32, int32_t, i, )
                CASE(T_U32, uint32_t, i, )
                CASE(T_I64, int64_t, i, )
                CASE(T_U64, uint64_t, u, )
                CASE(T_BOOL, bool, i, )
            }
#undef CASE
        }
    }
    return OK;
}

/* Strings (sizes NULL) or binaries: get hands out pointers to the instance's copies. */
int framework_strings(Instance *m, const unsigned vr[], size_t nvr, int type,
                      const char *values[], size_t sizes[], int set) {
    if (!set) model_outputs(m);
    for (size_t r = 0; r < nvr; r++) {
        const VarInfo *var = find(m, vr[r], type, type);
        if (!var) return ERROR;
        Value *x = &m->v[var->slot];
        if (set) {
            if (sizes) set_bytes(x, values[r], sizes[r]); else set_text(x, values[r]);
        } else {
            values[r] = x->s;
            if (sizes) sizes[r] = x->n;
        }
    }
    return OK;
}
