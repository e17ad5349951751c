/* A termination request: y = t (s), and the first step that would pass t_stop (s) is refused
 * with a request to end the simulation (FMI 2: fmi2Discard and fmi2Terminated; FMI 3:
 * terminateSimulation). */
#include "framework.h"

int model_instantiate(Instance *m) { return OK; }

void model_outputs(Instance *m) { V(y).f = m->time; V(steps).i = m->steps; }

int model_step(Instance *m, double t, double h) {
    return t + h > V(t_stop).f * (1.0 + 1e-12) ? STEP_TERMINATE : STEP_OK;
}
