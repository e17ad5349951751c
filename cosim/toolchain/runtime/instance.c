/* instance.c: the generic co-simulation instance: variable storage, consistent initialisation,
 * and the implicit solver that advances one communication step.
 *
 * Solver: Radau IIA (L-stable, stiffly accurate; order MODEL.order) applied to the model's
 * residual form F(xdot, x, z, u, p, t) = 0, inputs held constant over the step. The stage
 * equations and their dense Jacobian come from the generated MODEL.stage function; this file
 * only runs Newton's method on them, with a dense LU factorisation. The substep size is
 * controlled by step doubling: one step of size h against two of h/2, error estimated as
 * their difference / (2^order - 1), the two-half-step result kept.
 */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NEWTON_MAX_ITERATIONS 12
#define NEWTON_INIT_MAX_ITERATIONS 60
#define NEWTON_TOLERANCE_FRACTION 1e-3 /* Newton stops at this fraction of the step tolerance */
#define MAX_SUBSTEPS 1000000

static const double SOLVER_DEFAULTS[N_SOLVER_SETTINGS] = {1e-6, 1e-10, 0.0};

/* ---- layout of the values array (see model.h) ---- */
static int off_z(void) { return MODEL.n_x; }
static int off_u(void) { return MODEL.n_x + MODEL.n_z; }
static int off_p(void) { return MODEL.n_x + MODEL.n_z + MODEL.n_u; }
static int off_xdot(void) { return MODEL.n_x + MODEL.n_z + MODEL.n_u + MODEL.n_p; }
static int n_unknowns(void) { return MODEL.n_stages * (MODEL.n_x + MODEL.n_zr); }
static int n_init_unknowns(void) { return MODEL.n_x + MODEL.n_zr + MODEL.n_free; }
int instance_n_values(void) { return MODEL.n_values + N_SOLVER_SETTINGS; }

static const char *value_name(int vr) {
    static const char *const SOLVER_NAMES[N_SOLVER_SETTINGS] = {"solver.rtol", "solver.atol", "solver.h_max"};
    return vr < MODEL.n_values ? MODEL.names[vr] : SOLVER_NAMES[vr - MODEL.n_values];
}

const char *instance_phase_name(Phase phase) {
    static const char *const NAMES[] = {"instantiated", "initialization", "stepping", "terminated", "failed"};
    return NAMES[phase];
}

void instance_log(Instance *inst, Status status, const char *category, const char *fmt, ...) {
    char message[1024];
    va_list args;
    if (!inst->log || (!inst->logging_on && status < STATUS_WARNING)) return;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    inst->log(inst->log_env, inst->name, status, category, message);
}

static Status fail(Instance *inst, const char *fmt, const char *detail, double t) {
    instance_log(inst, STATUS_ERROR, "logStatusError", fmt, detail, t);
    inst->state.phase = PHASE_FAILED;
    return STATUS_ERROR;
}

/* ---- generated functions ---- */

static int call(Instance *inst, const GeneratedFunction *f, const double *const *args, int n_args,
                double *const *results, int n_results) {
    int i;
    for (i = 0; i < n_args; i++) inst->work_arg[i] = args[i];
    for (i = 0; i < n_results; i++) inst->work_res[i] = results[i];
    return f->eval(inst->work_arg, inst->work_res, inst->work_iw, inst->work_w, 0);
}

static void work_size(const GeneratedFunction *f, long long *arg, long long *res, long long *iw, long long *w) {
    long long a, r, i, d;
    f->work(&a, &r, &i, &d);
    if (a > *arg) *arg = a;
    if (r > *res) *res = r;
    if (i > *iw) *iw = i;
    if (d > *w) *w = d;
}

/* ---- dense LU with partial pivoting, column-major n x n (CasADi's dense layout) ---- */

static int lu_factor(double *a, int n, int *pivots) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int p = k;
        double max = fabs(a[k + k * n]);
        for (i = k + 1; i < n; i++)
            if (fabs(a[i + k * n]) > max) { max = fabs(a[i + k * n]); p = i; }
        if (!(max > 0.0) || !isfinite(max)) return -1;
        pivots[k] = p;
        if (p != k)
            for (j = 0; j < n; j++) { double t = a[k + j * n]; a[k + j * n] = a[p + j * n]; a[p + j * n] = t; }
        for (i = k + 1; i < n; i++) {
            double factor = a[i + k * n] /= a[k + k * n];
            for (j = k + 1; j < n; j++) a[i + j * n] -= factor * a[k + j * n];
        }
    }
    return 0;
}

static void lu_solve(const double *a, int n, const int *pivots, double *b) {
    int i, j;
    for (i = 0; i < n; i++) {
        double t = b[pivots[i]]; b[pivots[i]] = b[i]; b[i] = t;
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < i; j++) b[i] -= a[i + j * n] * b[j];
    for (i = n - 1; i >= 0; i--) {
        for (j = i + 1; j < n; j++) b[i] -= a[i + j * n] * b[j];
        b[i] /= a[i + i * n];
    }
}

static int largest_entry(const double *v, int n) {
    int i, k = 0;
    for (i = 1; i < n; i++)
        if (!(fabs(v[i]) <= fabs(v[k]))) k = i; /* NaN wins */
    return k;
}

/* Name of the model equation behind a residual row of the stage or init system. */
static const char *equation_origin(int row) {
    int n_eq = MODEL.n_x + MODEL.n_zr;
    row %= n_eq > 0 ? n_eq : 1;
    return MODEL.equation_origin[row];
}

/* ---- one Radau IIA step ---- */

typedef struct {
    int failed_row;     /* residual row with the largest |G| when Newton failed */
    double failed_time;
} NewtonDiagnostic;

/* Solves the stage equations of one step of size h from x0 at t0 by simplified Newton: the
 * Jacobian is factorised once and refreshed only when the iteration contracts slowly.
 * W holds the initial guess and receives the solution. Returns 0 on success. */
static int radau_step(Instance *inst, const double *x0, double t0, double h, double *W, NewtonDiagnostic *diag) {
    const int n = n_unknowns(), nx = MODEL.n_x, s = MODEL.n_stages, nk = s * nx;
    const double *values = inst->state.values;
    const double rtol = values[MODEL.n_values + SOLVER_RTOL], atol = values[MODEL.n_values + SOLVER_ATOL];
    const double *args[6];
    double *results[2];
    double previous = 0.0;
    int it, i, refresh = 1;
    args[0] = W; args[1] = x0; args[2] = values + off_u(); args[3] = values + off_p();
    args[4] = &t0; args[5] = &h;
    results[0] = inst->G; results[1] = inst->JG;
    for (it = 0; it < NEWTON_MAX_ITERATIONS; it++) {
        double norm = 0.0;
        if (call(inst, refresh ? &MODEL.stage : &MODEL.stage_residual, args, 6, results, refresh ? 2 : 1) != 0) break;
        diag->failed_row = largest_entry(inst->G, n);
        if (!isfinite(inst->G[diag->failed_row])) break;
        if (refresh && lu_factor(inst->JG, n, inst->pivots) != 0) break;
        for (i = 0; i < n; i++) inst->W_trial[i] = -inst->G[i];
        lu_solve(inst->JG, n, inst->pivots, inst->W_trial);
        for (i = 0; i < n; i++) {
            double delta = inst->W_trial[i], scale;
            W[i] += delta;
            if (i < nk) { /* a state derivative: judge by the state increment it causes */
                delta *= h;
                scale = atol + rtol * fabs(x0[i % nx]);
            } else {
                scale = atol + rtol * fabs(W[i]);
            }
            if (!(fabs(delta) / scale <= norm)) norm = fabs(delta) / scale; /* NaN propagates */
        }
        if (norm <= NEWTON_TOLERANCE_FRACTION) return 0;
        if (!isfinite(norm)) break;
        refresh = it > 0 && norm > 0.5 * previous; /* contracting slowly: a fresh Jacobian */
        previous = norm;
    }
    diag->failed_time = t0;
    return -1;
}

/* x1 = x0 + h sum_j b_j K_j */
static void radau_update(const double *x0, double h, const double *W, double *x1) {
    int i, j;
    for (i = 0; i < MODEL.n_x; i++) {
        double sum = 0.0;
        for (j = 0; j < MODEL.n_stages; j++) sum += MODEL.b[j] * W[j * MODEL.n_x + i];
        x1[i] = x0[i] + h * sum;
    }
}

/* Fills W with the current xdot and zr at every stage. */
static void initial_guess(const Instance *inst, double *W) {
    const double *values = inst->state.values;
    int i, j;
    for (j = 0; j < MODEL.n_stages; j++) {
        for (i = 0; i < MODEL.n_x; i++) W[j * MODEL.n_x + i] = values[off_xdot() + i];
        for (i = 0; i < MODEL.n_zr; i++)
            W[MODEL.n_stages * MODEL.n_x + j * MODEL.n_zr + i] = values[off_z() + MODEL.zr_index[i]];
    }
}

/* Stores the last stage of W (the end of the step) as the current xdot and zr. */
static void store_last_stage(Instance *inst, const double *W) {
    double *values = inst->state.values;
    int i, last = MODEL.n_stages - 1;
    for (i = 0; i < MODEL.n_x; i++) values[off_xdot() + i] = W[last * MODEL.n_x + i];
    for (i = 0; i < MODEL.n_zr; i++)
        values[off_z() + MODEL.zr_index[i]] = W[MODEL.n_stages * MODEL.n_x + last * MODEL.n_zr + i];
}

/* Evaluates every algebraic from the states, derivatives and implicit algebraics. */
static int update_outputs(Instance *inst, double t) {
    double *values = inst->state.values;
    double *zr = inst->x_full; /* scratch of size >= n_zr */
    const double *args[6];
    double *results[1];
    int i;
    for (i = 0; i < MODEL.n_zr; i++) zr[i] = values[off_z() + MODEL.zr_index[i]];
    args[0] = values + off_xdot(); args[1] = values; args[2] = zr;
    args[3] = values + off_u(); args[4] = values + off_p(); args[5] = &t;
    results[0] = inst->W_trial;
    if (call(inst, &MODEL.outputs, args, 6, results, 1) != 0) return -1;
    memcpy(values + off_z(), inst->W_trial, sizeof(double) * MODEL.n_z);
    return 0;
}

static int first_non_finite(const double *values, int n) {
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(values[i])) return i;
    return -1;
}

/* ---- life cycle ---- */

static void load_start_values(Instance *inst) {
    memcpy(inst->state.values, MODEL.start, sizeof(double) * MODEL.n_values);
    memcpy(inst->state.values + MODEL.n_values, SOLVER_DEFAULTS, sizeof SOLVER_DEFAULTS);
    inst->state.time = 0.0;
    inst->state.h_next = 0.0;
    inst->state.phase = PHASE_INSTANTIATED;
    inst->state.stale = 1;
}

Instance *instance_new(const char *name, LogFn log, void *log_env, int logging_on) {
    Instance *inst = calloc(1, sizeof(Instance));
    long long sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
    int n = n_unknowns() > n_init_unknowns() ? n_unknowns() : n_init_unknowns();
    int scratch = n > MODEL.n_z ? n : MODEL.n_z;
    if (!inst) return NULL;
    if (scratch < MODEL.n_x) scratch = MODEL.n_x;
    scratch += 1;
    inst->name = malloc(strlen(name) + 1);
    if (inst->name) strcpy(inst->name, name);
    inst->log = log;
    inst->log_env = log_env;
    inst->logging_on = logging_on;
    work_size(&MODEL.init, &sz_arg, &sz_res, &sz_iw, &sz_w);
    work_size(&MODEL.stage, &sz_arg, &sz_res, &sz_iw, &sz_w);
    work_size(&MODEL.stage_residual, &sz_arg, &sz_res, &sz_iw, &sz_w);
    work_size(&MODEL.outputs, &sz_arg, &sz_res, &sz_iw, &sz_w);
    work_size(&MODEL.algebraic, &sz_arg, &sz_res, &sz_iw, &sz_w);
    inst->state.values = calloc((size_t)instance_n_values(), sizeof(double));
    inst->W = calloc((size_t)scratch, sizeof(double));
    inst->W_trial = calloc((size_t)scratch, sizeof(double));
    inst->G = calloc((size_t)scratch, sizeof(double));
    inst->JG = calloc((size_t)scratch * (size_t)scratch, sizeof(double));
    inst->x_half = calloc((size_t)scratch, sizeof(double));
    inst->x_full = calloc((size_t)scratch, sizeof(double));
    inst->x_new = calloc((size_t)scratch, sizeof(double));
    inst->W_half1 = calloc((size_t)scratch, sizeof(double));
    inst->W_half2 = calloc((size_t)scratch, sizeof(double));
    inst->pivots = calloc((size_t)scratch, sizeof(int));
    inst->work_w = calloc((size_t)sz_w + 1, sizeof(double));
    inst->work_iw = calloc((size_t)sz_iw + 1, sizeof(long long));
    inst->work_arg = calloc((size_t)sz_arg + 1, sizeof(double *));
    inst->work_res = calloc((size_t)sz_res + 1, sizeof(double *));
    if (!inst->name || !inst->state.values || !inst->W || !inst->W_trial || !inst->G || !inst->JG ||
        !inst->x_half || !inst->x_full || !inst->x_new || !inst->W_half1 || !inst->W_half2 || !inst->pivots || !inst->work_w || !inst->work_iw ||
        !inst->work_arg || !inst->work_res) {
        instance_free(inst);
        return NULL;
    }
    load_start_values(inst);
    return inst;
}

void instance_free(Instance *inst) {
    size_t i;
    if (!inst) return;
    for (i = 0; i < inst->n_handed_out; i++) instance_free_state(inst->handed_out[i]);
    free(inst->handed_out);
    free(inst->name); free(inst->state.values); free(inst->W); free(inst->W_trial); free(inst->G);
    free(inst->JG); free(inst->x_half); free(inst->x_full); free(inst->x_new);
    free(inst->W_half1); free(inst->W_half2); free(inst->pivots); free(inst->work_w);
    free(inst->work_iw); free(inst->work_arg); free(inst->work_res);
    free(inst);
}

Status instance_reset(Instance *inst) {
    load_start_values(inst);
    return STATUS_OK;
}

Status instance_setup(Instance *inst, double start_time, double stop_time) {
    inst->start_time = start_time;
    inst->stop_time = stop_time;
    inst->state.time = start_time;
    return STATUS_OK;
}

Status instance_enter_initialization(Instance *inst) {
    inst->state.phase = PHASE_INITIALIZATION;
    return STATUS_OK;
}

/* Newton's method on r(v) = 0 for the init or algebraic function, args = (v, x, u, p, t).
 * Returns the number of iterations, or -1 (with the largest residual's row in *failed_row). */
static int newton(Instance *inst, const GeneratedFunction *f, double *v, int n, int *failed_row) {
    double *values = inst->state.values, *r = inst->G;
    const double t = inst->state.time;
    const double *args[5];
    double *results[2];
    int it, i;
    args[0] = v; args[1] = values; args[2] = values + off_u(); args[3] = values + off_p(); args[4] = &t;
    results[0] = r; results[1] = inst->JG;
    for (it = 1; it <= NEWTON_INIT_MAX_ITERATIONS && n > 0; it++) {
        double max_delta = 0.0;
        if (call(inst, f, args, 5, results, 2) != 0) break;
        *failed_row = largest_entry(r, n);
        if (!isfinite(r[*failed_row]) || lu_factor(inst->JG, n, inst->pivots) != 0) break;
        for (i = 0; i < n; i++) inst->W_trial[i] = -r[i];
        lu_solve(inst->JG, n, inst->pivots, inst->W_trial);
        for (i = 0; i < n; i++) {
            double scale = 1e-12 + 1e-12 * fabs(v[i]);
            v[i] += inst->W_trial[i];
            if (fabs(inst->W_trial[i]) / scale > max_delta) max_delta = fabs(inst->W_trial[i]) / scale;
        }
        if (max_delta <= 1.0) return it;
    }
    return n > 0 ? -1 : 0;
}

/* v = [xdot; zr; x_free] from and back to the values array (n_free = 0 for the algebraic solve). */
static void gather(const Instance *inst, double *v, int n_free) {
    const double *values = inst->state.values;
    int i;
    for (i = 0; i < MODEL.n_x; i++) v[i] = values[off_xdot() + i];
    for (i = 0; i < MODEL.n_zr; i++) v[MODEL.n_x + i] = values[off_z() + MODEL.zr_index[i]];
    for (i = 0; i < n_free; i++) v[MODEL.n_x + MODEL.n_zr + i] = values[MODEL.free_index[i]];
}

static void scatter(Instance *inst, const double *v, int n_free) {
    double *values = inst->state.values;
    int i;
    for (i = 0; i < MODEL.n_x; i++) values[off_xdot() + i] = v[i];
    for (i = 0; i < MODEL.n_zr; i++) values[off_z() + MODEL.zr_index[i]] = v[MODEL.n_x + i];
    for (i = 0; i < n_free; i++) values[MODEL.free_index[i]] = v[MODEL.n_x + MODEL.n_zr + i];
}

/* Consistent xdot, zr (and free states when initialising), then every output. */
static Status solve_consistent(Instance *inst, int initializing, const char *caller) {
    const int n_free = initializing ? MODEL.n_free : 0;
    const int n = MODEL.n_x + MODEL.n_zr + n_free;
    const double t = inst->state.time;
    int row = 0, k = first_non_finite(inst->state.values, MODEL.n_values);
    if (k >= 0) return fail(inst, "%s is not finite at t = %g s", value_name(k), t);
    gather(inst, inst->W, n_free);
    if (newton(inst, initializing ? &MODEL.init : &MODEL.algebraic, inst->W, n, &row) < 0) {
        instance_log(inst, STATUS_ERROR, "logStatusError",
                     "%s: Newton iteration did not converge at t = %g s; the largest residual is in %s", caller, t,
                     row < MODEL.n_x + MODEL.n_zr ? equation_origin(row) : "an initial equation");
        inst->state.phase = PHASE_FAILED;
        return STATUS_ERROR;
    }
    scatter(inst, inst->W, n_free);
    if (update_outputs(inst, t) != 0 || (k = first_non_finite(inst->state.values, MODEL.n_values)) >= 0) {
        instance_log(inst, STATUS_ERROR, "logStatusError", "%s: %s is not finite at t = %g s", caller,
                     k >= 0 ? value_name(k) : "an output", t);
        inst->state.phase = PHASE_FAILED;
        return STATUS_ERROR;
    }
    inst->state.stale = 0;
    return STATUS_OK;
}

Status instance_exit_initialization(Instance *inst) {
    Status status = solve_consistent(inst, 1, "initialization");
    if (status == STATUS_OK) inst->state.phase = PHASE_STEPPING;
    return status;
}

Status instance_terminate(Instance *inst) {
    inst->state.phase = PHASE_TERMINATED;
    return STATUS_OK;
}

Status instance_get(Instance *inst, const unsigned *vr, size_t n, double *value) {
    size_t k;
    if (inst->state.stale && (inst->state.phase == PHASE_INITIALIZATION || inst->state.phase == PHASE_STEPPING)) {
        Status status = solve_consistent(inst, inst->state.phase == PHASE_INITIALIZATION, "get");
        if (status != STATUS_OK) return status;
    }
    for (k = 0; k < n; k++) {
        if (vr[k] == (unsigned)instance_n_values()) { /* the independent variable, time */
            value[k] = inst->state.time;
            continue;
        }
        if (vr[k] > (unsigned)instance_n_values()) {
            instance_log(inst, STATUS_ERROR, "logStatusError", "get: unknown value reference %u", vr[k]);
            return STATUS_ERROR;
        }
        value[k] = inst->state.values[vr[k]];
    }
    return STATUS_OK;
}

/* Inputs may be set in any phase before termination; parameters and start values only before
 * initialisation ends, except tunable parameters (all model parameters here) and the solver
 * settings, which may change between steps. States and algebraics are never set after start. */
Status instance_set(Instance *inst, const unsigned *vr, size_t n, const double *value) {
    size_t k;
    for (k = 0; k < n; k++) {
        int index = (int)vr[k];
        int computed = index < off_u() || (index >= off_xdot() && index < MODEL.n_values);
        if (vr[k] >= (unsigned)instance_n_values()) {
            instance_log(inst, STATUS_ERROR, "logStatusError", "set: unknown value reference %u", vr[k]);
            return STATUS_ERROR;
        }
        if (computed && inst->state.phase == PHASE_STEPPING) {
            instance_log(inst, STATUS_ERROR, "logStatusError", "set: %s is computed by the model and cannot be set while stepping",
                         value_name(index));
            return STATUS_ERROR;
        }
        inst->state.values[index] = value[k];
        inst->state.stale = 1;
    }
    return STATUS_OK;
}

Status instance_do_step(Instance *inst, double t, double h_comm) {
    double *values = inst->state.values;
    const int n = n_unknowns(), nx = MODEL.n_x;
    const double rtol = values[MODEL.n_values + SOLVER_RTOL], atol = values[MODEL.n_values + SOLVER_ATOL];
    const double h_max = values[MODEL.n_values + SOLVER_H_MAX];
    const double t_end = t + h_comm;
    const double h_min = 1e-14 * (fabs(t_end) > 1.0 ? fabs(t_end) : 1.0);
    double tc = t, h, *W_full = inst->W, *W_half = inst->W_half1, *W2 = inst->W_half2;
    double *x = values, *x_full = inst->x_full, *x_half = inst->x_half, *x_new = inst->x_new;
    NewtonDiagnostic diag = {0, t};
    int substeps = 0, i, k;
    if (fabs(t - inst->state.time) > 1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0)) {
        instance_log(inst, STATUS_ERROR, "logStatusError", "doStep: currentCommunicationPoint %.17g s differs from the FMU time %.17g s", t, inst->state.time);
        return STATUS_ERROR;
    }
    if (!(h_comm > 0.0)) {
        instance_log(inst, STATUS_ERROR, "logStatusError", "doStep: communicationStepSize must be positive, got %g s", h_comm);
        return STATUS_ERROR;
    }
    h = inst->state.h_next > 0.0 ? inst->state.h_next : h_comm;
    while (tc < t_end) {
        double h_try, err = 0.0;
        int ok;
        if (h_max > 0.0 && h > h_max) h = h_max;
        h_try = (tc + h >= t_end - 1e-12 * h) ? t_end - tc : h;
        /* one full step, then two half steps from the same start */
        initial_guess(inst, W_full);
        ok = radau_step(inst, x, tc, h_try, W_full, &diag) == 0;
        if (ok) {
            radau_update(x, h_try, W_full, x_full);
            initial_guess(inst, W_half);
            ok = radau_step(inst, x, tc, 0.5 * h_try, W_half, &diag) == 0;
        }
        if (ok) {
            radau_update(x, 0.5 * h_try, W_half, x_half);
            memcpy(W2, W_half, sizeof(double) * (size_t)n);
            ok = radau_step(inst, x_half, tc + 0.5 * h_try, 0.5 * h_try, W2, &diag) == 0;
        }
        if (ok) {
            radau_update(x_half, 0.5 * h_try, W2, x_new);
            for (i = 0; i < nx; i++) {
                double scale = atol + rtol * fmax(fabs(x[i]), fabs(x_new[i]));
                double e = (x_new[i] - x_full[i]) / scale;
                err += e * e;
            }
            err = nx > 0 ? sqrt(err / nx) / (pow(2.0, MODEL.order) - 1.0) : 0.0;
            ok = isfinite(err);
            if (ok && err <= 1.0) {
                memcpy(x, x_new, sizeof(double) * (size_t)nx);
                store_last_stage(inst, W2);
                tc = (h_try == t_end - tc) ? t_end : tc + h_try;
                if (++substeps > MAX_SUBSTEPS) break;
            }
        }
        if (!ok) {
            h = 0.25 * h_try;
        } else {
            double factor = 0.9 * pow(err > 1e-10 ? err : 1e-10, -1.0 / (MODEL.order + 1));
            if (factor > 5.0) factor = 5.0;
            if (factor < 0.2) factor = 0.2;
            /* a step shortened to land on t_end says nothing against the longer proposal */
            h = (h_try < h && err <= 1.0) ? fmax(h, h_try * factor) : h_try * factor;
        }
        if (h < h_min) {
            instance_log(inst, STATUS_ERROR, "logStatusError",
                         "doStep: Newton iteration failed at t = %.9g s: the step size fell below %g s; the largest residual is in the equation at %s",
                         diag.failed_time, h_min, equation_origin(diag.failed_row));
            inst->state.phase = PHASE_FAILED;
            return STATUS_ERROR;
        }
    }
    inst->state.h_next = h;
    inst->state.time = t_end;
    inst->state.stale = 0;
    if (update_outputs(inst, t_end) != 0 || (k = first_non_finite(values, MODEL.n_values)) >= 0) {
        k = first_non_finite(values, MODEL.n_values);
        return fail(inst, "doStep: %s is not finite at t = %.9g s", k >= 0 ? value_name(k) : "an output", t_end);
    }
    return STATUS_OK;
}

/* ---- FMU state ---- */

InstanceState *instance_get_state(Instance *inst, InstanceState *reuse) {
    InstanceState *s = reuse;
    if (!s) {
        s = calloc(1, sizeof(InstanceState));
        if (!s) return NULL;
        s->values = calloc((size_t)instance_n_values(), sizeof(double));
        if (!s->values) { free(s); return NULL; }
    }
    s->time = inst->state.time;
    s->h_next = inst->state.h_next;
    s->phase = inst->state.phase;
    s->stale = inst->state.stale;
    memcpy(s->values, inst->state.values, sizeof(double) * (size_t)instance_n_values());
    return s;
}

Status instance_set_state(Instance *inst, const InstanceState *s) {
    inst->state.time = s->time;
    inst->state.h_next = s->h_next;
    inst->state.phase = s->phase;
    inst->state.stale = s->stale;
    memcpy(inst->state.values, s->values, sizeof(double) * (size_t)instance_n_values());
    return STATUS_OK;
}

void instance_free_state(InstanceState *s) {
    if (!s) return;
    free(s->values);
    free(s);
}

int instance_track_state(Instance *inst, InstanceState *s) {
    if (inst->n_handed_out == inst->capacity_handed_out) {
        size_t capacity = inst->capacity_handed_out ? 2 * inst->capacity_handed_out : 4;
        InstanceState **grown = realloc(inst->handed_out, capacity * sizeof *grown);
        if (!grown) return 0;
        inst->handed_out = grown;
        inst->capacity_handed_out = capacity;
    }
    inst->handed_out[inst->n_handed_out++] = s;
    return 1;
}

int instance_owns_state(const Instance *inst, const InstanceState *s) {
    size_t i;
    for (i = 0; i < inst->n_handed_out; i++)
        if (inst->handed_out[i] == s) return 1;
    return 0;
}

void instance_untrack_state(Instance *inst, const InstanceState *s) {
    size_t i;
    for (i = 0; i < inst->n_handed_out; i++)
        if (inst->handed_out[i] == s) {
            inst->handed_out[i] = inst->handed_out[--inst->n_handed_out];
            return;
        }
}

size_t instance_serialized_size(void) { return sizeof(double) * (size_t)(instance_n_values() + 4); }

Status instance_serialize(const InstanceState *s, char *buffer, size_t size) {
    double header[4];
    if (size < instance_serialized_size()) return STATUS_ERROR;
    header[0] = s->time; header[1] = s->h_next; header[2] = (double)s->phase; header[3] = (double)s->stale;
    memcpy(buffer, header, sizeof header);
    memcpy(buffer + sizeof header, s->values, sizeof(double) * (size_t)instance_n_values());
    return STATUS_OK;
}

InstanceState *instance_deserialize(const char *buffer, size_t size) {
    double header[4];
    InstanceState *s;
    if (size != instance_serialized_size()) return NULL;
    s = calloc(1, sizeof(InstanceState));
    if (!s) return NULL;
    s->values = calloc((size_t)instance_n_values(), sizeof(double));
    if (!s->values) { free(s); return NULL; }
    memcpy(header, buffer, sizeof header);
    s->time = header[0]; s->h_next = header[1]; s->phase = (Phase)(int)header[2]; s->stale = (int)header[3];
    memcpy(s->values, buffer + sizeof header, sizeof(double) * (size_t)instance_n_values());
    return s;
}
