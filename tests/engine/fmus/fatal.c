/* A fatal error: entering Initialization Mode returns Fatal, as an FMU whose memory is
 * corrupted would; the standard then allows no further call, and this one aborts the
 * process at Terminate or FreeInstance (framework.c). y = t (s). */
#include "framework.h"

static int corrupted(Instance *m) {
    m->report(m, "the model's memory is corrupted");
    return FATAL;
}

int model_instantiate(Instance *m) {
    m->initialize = corrupted;
    return OK;
}

void model_outputs(Instance *m) { V(y).f = m->time; }

int model_step(Instance *m, double t, double h) { return STEP_OK; }
