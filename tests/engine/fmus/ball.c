/* A state event inside doStep: a ball falls under gravity g (m/s^2) from height h (m); at
 * each impact (h = 0, located exactly by the ballistic flight's quadratic) its speed v (m/s)
 * reverses and shrinks by the restitution e. */
#include <math.h>

#include "framework.h"

int model_instantiate(Instance *m) { return OK; }

void model_outputs(Instance *m) {}

int model_step(Instance *m, double t, double step) {
    double g = V(g).f, left = step;
    for (int impacts = 0; left > 0.0 && impacts < 100; impacts++) {
        double h = V(h).f, v = V(v).f;
        double impact = (v + sqrt(v * v + 2.0 * g * h)) / g; /* h + v s - g s^2 / 2 = 0 */
        if (impact > left) {
            V(h).f = h + v * left - 0.5 * g * left * left;
            V(v).f = v - g * left;
            break;
        }
        V(h).f = 0.0;
        V(v).f = -V(e).f * (v - g * impact);
        V(bounces).i += 1;
        left -= impact;
    }
    return STEP_OK;
}
