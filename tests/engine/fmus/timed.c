/* A time event: x' = rate_before until t_event, rate_after from then on (both read from
 * resources/rates.txt at instantiation); a step over t_event lands on it and goes on from
 * there, so x is exact at every communication point. */
#include <stdio.h>

#include "framework.h"

int model_instantiate(Instance *m) {
    char path[2100];
    snprintf(path, sizeof path, "%srates.txt", m->resources);
    FILE *file = fopen(path, "r");
    if (!file) { m->report(m, "cannot open resources/rates.txt"); return ERROR; }
    int read = fscanf(file, "%lf %lf", &V(rate_before).f, &V(rate_after).f);
    fclose(file);
    if (read != 2) { m->report(m, "resources/rates.txt must hold two numbers"); return ERROR; }
    return OK;
}

void model_outputs(Instance *m) { V(switched).i = m->time >= V(t_event).f; }

int model_step(Instance *m, double t, double h) {
    double event = V(t_event).f, end = t + h;
    if (t < event && end >= event) { /* the step reaches the event */
        V(x).f += V(rate_before).f * (event - t) + V(rate_after).f * (end - event);
        V(events).i += 1;
    } else {
        V(x).f += (end <= event ? V(rate_before).f : V(rate_after).f) * h;
    }
    return STEP_OK;
}
