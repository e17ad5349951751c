/* instance.c: the generic co-simulation instance: variable storage, consistent initialisation,
 * and the implicit solver that advances one communication step.
 *
 * Solver: Radau IIA (3 stages, order 5, L-stable, stiffly accurate) applied to the model's
 * residual form F(xdot, x, z, u, p, t) = 0, as in Hairer & Wanner's RADAU5 (Solving ODEs II,
 * Sect. IV.8): simplified Newton on the stage equations (MODEL.stage_residual) with an iteration
 * matrix assembled from one linearisation of F (MODEL.algebraic), transformed by A's
 * eigen-decomposition into one real and one complex m x m factorisation (radau_linear.c), kept
 * and reused while Newton contracts fast and the substep size is unchanged; the collocation
 * polynomial of the last substep extrapolated as the initial guess; the embedded error estimate
 * filtered through the real block of the iteration matrix (MODEL.error_weights,
 * MODEL.transform.gamma0) for the substep size control. Error weights atol nominal_i + rtol |x_i|:
 * the absolute tolerance is per unit of each variable's Modelica nominal.
 *
 * Inputs: over the communication step from t_c the model sees u(t) = u + du (t - t_c), u the
 * inputs set and du their first derivatives (instance_set_input_derivatives; 0: held inputs), at
 * every stage, linearisation and output time. The derivatives apply to the one step that follows
 * them: at its end the inputs take their interpolated values u(t_c + h) and du returns to 0, so
 * the input trajectory stays continuous when the environment sets nothing new.
 */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NEWTON_MAX_ITERATIONS 7
#define NEWTON_INIT_MAX_ITERATIONS 60
#define NEWTON_TOLERANCE_FRACTION 1e-3 /* Newton stops at this fraction of the step tolerance */
#define NEWTON_SLOW 0.9                /* contraction rate at which Newton gives up */
#define JACOBIAN_REUSE 1e-3            /* a faster contraction keeps the linearisation (RADAU5's thet) */
#define SAFETY 0.9
#define MAX_SUBSTEPS 1000000


/* ---- layout of the values array (see model.h) ---- */
static int off_z(void) { return MODEL.n_x; }
static int off_u(void) { return MODEL.n_x + MODEL.n_z; }
static int off_p(void) { return MODEL.n_x + MODEL.n_z + MODEL.n_u; }
static int off_xdot(void) { return MODEL.n_x + MODEL.n_z + MODEL.n_u + MODEL.n_p; }
static int n_unknowns(void) { return RADAU_STAGES * (MODEL.n_x + MODEL.n_zr); }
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
    for (i = 0; i < inst->n_work_res; i++) inst->work_res[i] = i < n_results ? results[i] : NULL;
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

/* ---- the Radau IIA substep ---- */

/* Solver memory, carried from substep to substep and across doSteps in InstanceState.memory, so
 * that a restored FMU state repeats its steps bit for bit. Column-major matrices; m = n_x + n_zr
 * residuals, n = n_unknowns():
 *   dF/d[xdot; zr] (m x m) and dF/dx (m x n_x) at the start of a substep (MODEL.algebraic),
 *   the stage iteration matrix [I (x) F_xdot + h A (x) F_x, I (x) F_zr] (n x n) as the LUs of its
 *   real block [F_xdot + h gamma0 F_x, F_zr] (m x m, also the error filter) and of its complex
 *   block [F_xdot + h (alpha - i beta) F_x, F_zr] (2 m x m), for h = MEM_H_LU, with their pivots
 *   and envelopes (radau_linear.h), the stages W of the last accepted substep, of size MEM_H_PREV,
 *   and the input derivatives du for the next communication step (part of the FMU state). */
enum { MEM_H_LU, MEM_H_PREV, MEM_LINEARISED, N_MEM_SCALARS }; /* 0: none, 0: none, 0: no */
static int n_eq(void) { return MODEL.n_x + MODEL.n_zr; }
static int mem_dfv(void) { return N_MEM_SCALARS; }
static int mem_dfx(void) { return mem_dfv() + n_eq() * n_eq(); }
static int mem_real_lu(void) { return mem_dfx() + n_eq() * MODEL.n_x; }
static int mem_complex_lu(void) { return mem_real_lu() + LU_SIZE(n_eq()); }
static int mem_w_prev(void) { return mem_complex_lu() + COMPLEX_LU_SIZE(n_eq()); }
static int mem_du(void) { return mem_w_prev() + n_unknowns(); }
static int memory_size(void) { return mem_du() + MODEL.n_u; }

typedef struct {
    int failed_row;     /* residual row with the largest |G| when Newton failed */
    double failed_time;
} NewtonDiagnostic;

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

/* The inputs at time t of the current communication step, u + du (t - t_c), in scratch. */
static const double *inputs_at(Instance *inst, double t) {
    const double *u = inst->state.values + off_u(), *du = inst->state.memory + mem_du();
    int i;
    for (i = 0; i < MODEL.n_u; i++) inst->u_t[i] = u[i] + du[i] * (t - inst->state.time);
    return inst->u_t;
}

/* F's Jacobians at the current values (the start of a substep at t) into the memory. */
static int linearise(Instance *inst, double t) {
    double *values = inst->state.values, *mem = inst->state.memory;
    const double *args[5];
    double *results[3];
    gather(inst, inst->v, 0);
    args[0] = inst->v; args[1] = values; args[2] = inputs_at(inst, t); args[3] = values + off_p(); args[4] = &t;
    results[0] = inst->G; results[1] = mem + mem_dfv(); results[2] = mem + mem_dfx();
    mem[MEM_H_LU] = 0.0;
    mem[MEM_LINEARISED] = call(inst, &MODEL.algebraic, args, 5, results, 3) == 0;
    return mem[MEM_LINEARISED] > 0.0 ? 0 : -1;
}

/* Factorises the stage iteration matrix dG/dW (its real block also the error filter) for size h. */
static int factorise(Instance *inst, double h) {
    double *mem = inst->state.memory;
    mem[MEM_H_LU] = 0.0;
    if (radau_factorise(&MODEL.transform, mem + mem_dfv(), mem + mem_dfx(), n_eq(), MODEL.n_x, h, mem + mem_real_lu(),
                        mem + mem_complex_lu()) != 0)
        return -1;
    mem[MEM_H_LU] = h;
    return 0;
}

/* Initial guess for the stages of a substep of size h: the collocation polynomial of the last
 * accepted substep extrapolated (its derivative, degree s - 1 through K_j at c_j, and likewise
 * Zr); without one, the current xdot and zr at every stage. */
static void predict(const Instance *inst, double h, double *restrict W) {
    const double *values = inst->state.values, *restrict prev = inst->state.memory + mem_w_prev();
    const double h_prev = inst->state.memory[MEM_H_PREV], *c = MODEL.c;
    const int s = RADAU_STAGES, nx = MODEL.n_x, nzr = MODEL.n_zr;
    int i, j, k, l;
    for (i = 0; i < s; i++) {
        double *K = W + i * nx, *Zr = W + s * nx + i * nzr, basis[RADAU_STAGES];
        const double tau = 1.0 + c[i] * h / h_prev; /* stage i in units of the last substep */
        if (!(h_prev > 0.0)) {
            for (l = 0; l < nx; l++) K[l] = values[off_xdot() + l];
            for (l = 0; l < nzr; l++) Zr[l] = values[off_z() + MODEL.zr_index[l]];
            continue;
        }
        for (j = 0; j < s; j++) { /* the Lagrange polynomial of node j at tau */
            basis[j] = 1.0;
            for (k = 0; k < s; k++)
                if (k != j) basis[j] *= (tau - c[k]) / (c[j] - c[k]);
        }
        for (l = 0; l < nx; l++) {
            double sum = 0.0;
            for (j = 0; j < s; j++) sum += basis[j] * prev[j * nx + l];
            K[l] = sum;
        }
        for (l = 0; l < nzr; l++) {
            double sum = 0.0;
            for (j = 0; j < s; j++) sum += basis[j] * prev[s * nx + j * nzr + l];
            Zr[l] = sum;
        }
    }
}

/* Simplified Newton on the stage equations of the substep h from x0 at t0 with the factorised
 * iteration matrix; W holds the initial guess and receives the solution. Converged when the
 * estimated distance to the solution, eta |dW| with eta = theta / (1 - theta) from the observed
 * contraction theta (eta = 1 at the first iteration), is below NEWTON_TOLERANCE_FRACTION of the
 * step tolerance (RADAU5's test). Returns theta (0 if converged at once) and the iterations
 * taken, or -1 if the iteration fails, diverges or contracts too slowly. */
static double newton_stages(Instance *inst, const double *x0, double t0, double h, double *W, int *iterations,
                            NewtonDiagnostic *diag) {
    const int n = n_unknowns(), nx = MODEL.n_x, s = RADAU_STAGES, nk = s * nx, nzr = MODEL.n_zr;
    const double *values = inst->state.values, *mem = inst->state.memory;
    const double rtol = inst->step_rtol, atol = inst->step_atol;
    const double *args[7];
    double *results[1], *dW = inst->W_trial, *state_scale = inst->state_scale;
    double previous = 0.0, ratio = 0.0, theta = 0.0;
    int i, j, l;
    args[0] = W; args[1] = x0; args[2] = inputs_at(inst, t0); args[3] = mem + mem_du(); args[4] = values + off_p();
    args[5] = &t0; args[6] = &h;
    results[0] = inst->G;
    for (l = 0; l < nx; l++) state_scale[l] = atol * MODEL.nominal[l] + rtol * fabs(x0[l]);
    for (*iterations = 1; *iterations <= NEWTON_MAX_ITERATIONS; ++*iterations) {
        double norm = 0.0;
        if (call(inst, &MODEL.stage_residual, args, 7, results, 1) != 0) break;
        radau_solve(&MODEL.transform, n_eq(), nx, mem + mem_real_lu(), mem + mem_complex_lu(), inst->G, dW,
                    inst->transformed);
        for (j = 0; j < s; j++) /* a state derivative: judged by the state increment it causes */
            for (l = 0; l < nx; l++) {
                const double delta = h * dW[j * nx + l];
                W[j * nx + l] += dW[j * nx + l];
                if (!(fabs(delta) / state_scale[l] <= norm)) norm = fabs(delta) / state_scale[l]; /* NaN propagates */
            }
        for (i = nk; i < n; i++) { /* an implicit algebraic: judged by its own size */
            double scale;
            W[i] += dW[i];
            scale = atol * MODEL.nominal[off_z() + MODEL.zr_index[(i - nk) % nzr]] + rtol * fabs(W[i]);
            if (!(fabs(dW[i]) / scale <= norm)) norm = fabs(dW[i]) / scale;
        }
        if (!isfinite(norm)) break; /* also a residual that is not finite */
        if (*iterations > 1) { /* theta: the last ratio, then the geometric mean of the last two */
            theta = *iterations == 2 ? norm / previous : sqrt(norm / previous * ratio);
            ratio = norm / previous;
            if (!(theta < NEWTON_SLOW)) break;
        }
        if ((*iterations > 1 ? theta / (1.0 - theta) : 1.0) * norm <= NEWTON_TOLERANCE_FRACTION) return theta;
        previous = norm > 1e-300 ? norm : 1e-300;
    }
    diag->failed_row = largest_entry(inst->G, n);
    diag->failed_time = t0;
    return -1.0;
}

/* x1 = x0 + h sum_j b_j K_j */
static void radau_update(const double *x0, double h, const double *W, double *x1) {
    int i, j;
    for (i = 0; i < MODEL.n_x; i++) {
        double sum = 0.0;
        for (j = 0; j < RADAU_STAGES; j++) sum += MODEL.b[j] * W[j * MODEL.n_x + i];
        x1[i] = x0[i] + h * sum;
    }
}

static double error_norm(const Instance *inst, const double *e, const double *x0, const double *x1) {
    const double rtol = inst->step_rtol, atol = inst->step_atol;
    double sum = 0.0;
    int i;
    for (i = 0; i < MODEL.n_x; i++) {
        double q = e[i] / (atol * MODEL.nominal[i] + rtol * (fabs(x0[i]) > fabs(x1[i]) ? fabs(x0[i]) : fabs(x1[i])));
        sum += q * q;
    }
    return MODEL.n_x > 0 ? sqrt(sum / MODEL.n_x) : 0.0;
}

/* The embedded error estimate of the substep h from x0 (xdot0 and zr0 in the values) to x1 with
 * stages W (RADAU5's, in residual form; e_zr is scaled by h gamma0):
 *   [F_xdot + h gamma0 F_x, F_zr] e = F_xdot r,  r = h (gamma0 xdot0 + sum_j d_j K_j).
 * With refine (the first substep, or after a rejection) and an estimate above 1, it is taken
 * again with F_xdot r - h gamma0 F(xdot0, x0 + e_x, zr0 + e_zr / (h gamma0)) on the right
 * (RADAU5's second filtering, which keeps stiff components from being overestimated).
 * Returns the weighted RMS norm of e_x (not finite on failure). */
static double estimate_error(Instance *inst, const double *x0, double t0, double h, const double *W,
                             const double *x1, int refine) {
    double *values = inst->state.values, *mem = inst->state.memory, *e = inst->e, *rhs = inst->rhs;
    const double *dfv = mem + mem_dfv(), *xdot0 = values + off_xdot();
    const int nx = MODEL.n_x, m = n_eq(), s = RADAU_STAGES;
    double err;
    int i, j;
    for (i = 0; i < nx; i++) {
        double sum = MODEL.transform.gamma0 * xdot0[i];
        for (j = 0; j < s; j++) sum += MODEL.error_weights[j] * W[j * nx + i];
        e[i] = h * sum;
    }
    for (i = 0; i < m; i++) rhs[i] = 0.0;
    for (j = 0; j < nx; j++) /* column by column, each rhs_i summed in the same order */
        for (i = 0; i < m; i++) rhs[i] += dfv[i + j * m] * e[j];
    memcpy(e, rhs, sizeof(double) * (size_t)m);
    lu_solve(mem + mem_real_lu(), m, e);
    err = error_norm(inst, e, x0, x1);
    if (refine && !(err <= 1.0)) {
        const double *args[5];
        double *results[1];
        gather(inst, inst->v, 0);
        for (i = 0; i < nx; i++) inst->x_e[i] = x0[i] + e[i];
        for (i = nx; i < m; i++) inst->v[i] += e[i] / (h * MODEL.transform.gamma0);
        args[0] = inst->v; args[1] = inst->x_e; args[2] = inputs_at(inst, t0); args[3] = values + off_p(); args[4] = &t0;
        results[0] = inst->G;
        if (call(inst, &MODEL.algebraic, args, 5, results, 1) != 0) return NAN;
        for (i = 0; i < m; i++) e[i] = rhs[i] - h * MODEL.transform.gamma0 * inst->G[i];
        lu_solve(mem + mem_real_lu(), m, e);
        err = error_norm(inst, e, x0, x1);
    }
    return err;
}

/* Stores the last stage of W (the end of the step) as the current xdot and zr. */
static void store_last_stage(Instance *inst, const double *W) {
    double *values = inst->state.values;
    int i, last = RADAU_STAGES - 1;
    for (i = 0; i < MODEL.n_x; i++) values[off_xdot() + i] = W[last * MODEL.n_x + i];
    for (i = 0; i < MODEL.n_zr; i++)
        values[off_z() + MODEL.zr_index[i]] = W[RADAU_STAGES * MODEL.n_x + last * MODEL.n_zr + i];
}

/* Evaluates every algebraic from the states, derivatives and implicit algebraics. */
static int update_outputs(Instance *inst, double t) {
    double *values = inst->state.values;
    double *zr = inst->v; /* scratch of size >= n_zr */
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
    memcpy(inst->state.values + MODEL.n_values, MODEL.solver_defaults, sizeof(double) * N_SOLVER_SETTINGS);
    memset(inst->state.memory, 0, sizeof(double) * (size_t)memory_size());
    inst->state.time = 0.0;
    inst->state.h_next = 0.0;
    inst->state.phase = PHASE_INSTANTIATED;
    inst->state.stale = 1;
}

Instance *instance_new(const char *name, LogFn log, void *log_env, int logging_on) {
    Instance *inst = calloc(1, sizeof(Instance));
    long long sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
    int n = n_unknowns() > n_init_unknowns() ? n_unknowns() : n_init_unknowns();
    size_t scratch;
    if (!inst) return NULL;
    if (n < MODEL.n_z) n = MODEL.n_z;
    scratch = (size_t)n + 1;
    inst->name = malloc(strlen(name) + 1);
    if (inst->name) strcpy(inst->name, name);
    inst->log = log;
    inst->log_env = log_env;
    inst->logging_on = logging_on;
    work_size(&MODEL.init, &sz_arg, &sz_res, &sz_iw, &sz_w);
    work_size(&MODEL.stage_residual, &sz_arg, &sz_res, &sz_iw, &sz_w);
    work_size(&MODEL.outputs, &sz_arg, &sz_res, &sz_iw, &sz_w);
    work_size(&MODEL.algebraic, &sz_arg, &sz_res, &sz_iw, &sz_w);
    inst->n_work_res = (int)sz_res;
    inst->state.values = calloc((size_t)instance_n_values(), sizeof(double));
    inst->state.memory = calloc((size_t)memory_size(), sizeof(double));
    inst->W = calloc(scratch, sizeof(double));
    inst->W_trial = calloc(scratch, sizeof(double));
    inst->transformed = calloc(scratch, sizeof(double));
    inst->state_scale = calloc(scratch, sizeof(double));
    inst->G = calloc(scratch, sizeof(double));
    inst->JG = calloc(LU_SIZE(scratch), sizeof(double));
    inst->x_new = calloc(scratch, sizeof(double));
    inst->x_e = calloc(scratch, sizeof(double));
    inst->u_t = calloc((size_t)MODEL.n_u + 1, sizeof(double));
    inst->e = calloc(scratch, sizeof(double));
    inst->rhs = calloc(scratch, sizeof(double));
    inst->v = calloc(scratch, sizeof(double));
    inst->work_w = calloc((size_t)sz_w + 1, sizeof(double));
    inst->work_iw = calloc((size_t)sz_iw + 1, sizeof(long long));
    inst->work_arg = calloc((size_t)sz_arg + 1, sizeof(double *));
    inst->work_res = calloc((size_t)sz_res + 1, sizeof(double *));
    if (!inst->name || !inst->state.values || !inst->state.memory || !inst->W || !inst->W_trial || !inst->transformed ||
        !inst->state_scale || !inst->G || !inst->JG || !inst->x_new || !inst->x_e || !inst->u_t || !inst->e || !inst->rhs ||
        !inst->v || !inst->work_w || !inst->work_iw || !inst->work_arg || !inst->work_res) {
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
    free(inst->name); free(inst->state.values); free(inst->state.memory); free(inst->W); free(inst->W_trial);
    free(inst->transformed); free(inst->state_scale); free(inst->G); free(inst->JG); free(inst->x_new); free(inst->x_e);
    free(inst->u_t); free(inst->e); free(inst->rhs); free(inst->v); free(inst->work_w);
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

/* Newton's method on r(v) = 0 for the init or algebraic function, args = (v, x, u, p, t); an
 * affine r is solved by the first step (to the rounding of its LU, which a second step would
 * only confirm). Returns the number of iterations, or -1 (with the largest residual's row in
 * *failed_row). */
static int newton(Instance *inst, const GeneratedFunction *f, int affine, double *v, int n, int *failed_row) {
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
        if (!isfinite(r[*failed_row]) || lu_factor(inst->JG, n) != 0) break;
        for (i = 0; i < n; i++) inst->W_trial[i] = -r[i];
        lu_solve(inst->JG, n, inst->W_trial);
        for (i = 0; i < n; i++) {
            double scale = 1e-12 + 1e-12 * fabs(v[i]);
            v[i] += inst->W_trial[i];
            if (fabs(inst->W_trial[i]) / scale > max_delta) max_delta = fabs(inst->W_trial[i]) / scale;
        }
        if (max_delta <= 1.0 || affine) return it;
    }
    return n > 0 ? -1 : 0;
}

/* Consistent xdot, zr (and free states when initialising), then every output. */
static Status solve_consistent(Instance *inst, int initializing, const char *caller) {
    const int n_free = initializing ? MODEL.n_free : 0;
    const int n = MODEL.n_x + MODEL.n_zr + n_free;
    const double t = inst->state.time;
    int row = 0, k = first_non_finite(inst->state.values, MODEL.n_values);
    if (k >= 0) return fail(inst, "%s is not finite at t = %g s", value_name(k), t);
    gather(inst, inst->W, n_free);
    if (newton(inst, initializing ? &MODEL.init : &MODEL.algebraic, !initializing && MODEL.affine, inst->W, n, &row) < 0) {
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
    /* Not solved again if nothing changed since the last get: a master that read outputs in
     * Initialization Mode keeps seeing those values (a new Newton solve from that solution
     * could move them by an ulp). */
    Status status = inst->state.stale ? solve_consistent(inst, 1, "initialization") : STATUS_OK;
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
 * settings, which may change between steps. States and algebraics are never set after start.
 * Every value must be finite and within its declared min..max. All values are checked before
 * any is applied, so a call that fails changes nothing. */
Status instance_set(Instance *inst, const unsigned *vr, size_t n, const double *value) {
    size_t k;
    for (k = 0; k < n; k++) {
        int index = (int)vr[k];
        if (vr[k] >= (unsigned)instance_n_values()) {
            instance_log(inst, STATUS_ERROR, "logStatusError", "set: unknown value reference %u", vr[k]);
            return STATUS_ERROR;
        }
        if ((index < off_u() || (index >= off_xdot() && index < MODEL.n_values)) && inst->state.phase == PHASE_STEPPING) {
            instance_log(inst, STATUS_ERROR, "logStatusError", "set: %s is computed by the model and cannot be set while stepping",
                         value_name(index));
            return STATUS_ERROR;
        }
        if (!isfinite(value[k])) {
            instance_log(inst, STATUS_ERROR, "logStatusError", "set: %s = %g is not finite at t = %g s", value_name(index),
                         value[k], inst->state.time);
            return STATUS_ERROR;
        }
        if (value[k] < MODEL.min[index] || value[k] > MODEL.max[index]) {
            instance_log(inst, STATUS_ERROR, "logStatusError", "set: %s = %g is outside its range [%g, %g] at t = %g s",
                         value_name(index), value[k], MODEL.min[index], MODEL.max[index], inst->state.time);
            return STATUS_ERROR;
        }
    }
    for (k = 0; k < n; k++) {
        int index = (int)vr[k];
        inst->state.values[index] = value[k];
        if (index >= off_p() && index < off_xdot()) inst->state.memory[MEM_LINEARISED] = 0.0; /* F changed */
    }
    if (n) inst->state.stale = 1;
    return STATUS_OK;
}

/* First-order input derivatives for the next communication step (see the top of this file);
 * higher orders are accepted and ignored, i.e. taken as 0. */
Status instance_set_input_derivatives(Instance *inst, const unsigned *vr, size_t n, const int *order, const double *value) {
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] < (unsigned)off_u() || vr[k] >= (unsigned)off_p()) {
            instance_log(inst, STATUS_ERROR, "logStatusError", "set input derivatives: value reference %u is not an input", vr[k]);
            return STATUS_ERROR;
        }
        if (order[k] < 1) {
            instance_log(inst, STATUS_ERROR, "logStatusError", "set input derivatives: order %d of %s must be at least 1",
                         order[k], value_name((int)vr[k]));
            return STATUS_ERROR;
        }
    }
    for (k = 0; k < n; k++)
        if (order[k] == 1) inst->state.memory[mem_du() + (int)vr[k] - off_u()] = value[k];
    return STATUS_OK;
}

/* Substep size control (RADAU5): h_new = h / quot, quot = err^(1/(s+1)) / fac within [1/8, 5]
 * (s = 3: the fourth root), the safety factor fac lowered when Newton needed many iterations. */
static double next_size(double h, double err, int iterations) {
    const double fac = SAFETY * (1 + 2 * NEWTON_MAX_ITERATIONS) / (iterations + 2 * NEWTON_MAX_ITERATIONS);
    const double quot = sqrt(sqrt(err)) / (fac < SAFETY ? fac : SAFETY);
    return h / (quot < 0.125 ? 0.125 : quot > 5.0 ? 5.0 : quot);
}

Status instance_do_step(Instance *inst, double t, double h_comm) {
    double *values = inst->state.values, *mem = inst->state.memory;
    const int n = n_unknowns(), nx = MODEL.n_x;
    const double h_max = values[MODEL.n_values + SOLVER_H_MAX];
    const double t_end = t + h_comm;
    const double h_min = 1e-14 * (fabs(t_end) > 1.0 ? fabs(t_end) : 1.0);
    double tc = t, h, *W = inst->W, *x = values, *x_new = inst->x_new;
    NewtonDiagnostic diag = {0, t};
    int substeps = 0, rejected = 0, fresh = 0, k;
    if (fabs(t - inst->state.time) > 1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0)) {
        instance_log(inst, STATUS_ERROR, "logStatusError", "doStep: currentCommunicationPoint %.17g s differs from the FMU time %.17g s", t, inst->state.time);
        return STATUS_ERROR;
    }
    if (!(h_comm > 0.0)) {
        instance_log(inst, STATUS_ERROR, "logStatusError", "doStep: communicationStepSize must be positive, got %g s", h_comm);
        return STATUS_ERROR;
    }
    if (inst->state.stale) { /* xdot0 and zr0 for the inputs set since the last step, for the error
                              * estimate; if that fails, the stage solve below reports where */
        gather(inst, W, 0);
        if (newton(inst, &MODEL.algebraic, MODEL.affine, W, nx + MODEL.n_zr, &k) >= 0) scatter(inst, W, 0);
    }
    /* the estimate, of the embedded order-3 solution, is pessimistic for the order-5 one: it is held
     * to RADAU5's rtol' = 0.1 rtol^(2/3), atol' = atol rtol' / rtol */
    inst->step_rtol = 0.1 * pow(values[MODEL.n_values + SOLVER_RTOL], 2.0 / 3.0);
    inst->step_atol = values[MODEL.n_values + SOLVER_ATOL] * inst->step_rtol / values[MODEL.n_values + SOLVER_RTOL];
    h = inst->state.h_next > 0.0 ? inst->state.h_next : h_comm;
    while (tc < t_end) {
        double h_try, pieces, theta = -1.0, err = NAN;
        int iterations = 0;
        if (h_max > 0.0 && h > h_max) h = h_max;
        /* equal substeps to t_end: the size, and with it the factorisation, carries over to the next doStep */
        pieces = ceil((t_end - tc) / h * (1.0 - 1e-9));
        h_try = pieces > 1.0 ? (t_end - tc) / pieces : t_end - tc;
        if (!(mem[MEM_LINEARISED] > 0.0)) fresh = linearise(inst, tc) == 0;
        if (mem[MEM_LINEARISED] > 0.0 && (fabs(h_try - mem[MEM_H_LU]) <= 1e-9 * h_try || factorise(inst, h_try) == 0)) {
            predict(inst, h_try, W);
            theta = newton_stages(inst, x, tc, h_try, W, &iterations, &diag);
        }
        if (theta >= 0.0) {
            radau_update(x, h_try, W, x_new);
            err = estimate_error(inst, x, tc, h_try, W, x_new, rejected || !(mem[MEM_H_PREV] > 0.0));
        }
        if (!isfinite(err)) {
            if (!fresh) { /* a fresh linearisation first, then smaller substeps */
                mem[MEM_LINEARISED] = 0.0;
                continue;
            }
            h = 0.5 * h_try;
            rejected = 1;
        } else if (err <= 1.0) {
            double h_new = next_size(h_try, err, iterations);
            memcpy(x, x_new, sizeof(double) * (size_t)nx);
            store_last_stage(inst, W);
            memcpy(mem + mem_w_prev(), W, sizeof(double) * (size_t)n);
            mem[MEM_H_PREV] = h_try;
            tc = pieces > 1.0 ? tc + h_try : t_end;
            fresh = 0;
            if (theta > JACOBIAN_REUSE) mem[MEM_LINEARISED] = 0.0; /* linearise again at the next substep */
            if (rejected) h_new = fmin(h_new, h_try);
            else if (theta <= JACOBIAN_REUSE && h_new >= h_try && h_new <= 1.2 * h_try) h_new = h_try; /* keep the LU */
            /* equal substeps shorter than the proposal say nothing against it */
            h = h_try < h && !rejected ? fmax(h, h_new) : h_new;
            rejected = 0;
            if (++substeps > MAX_SUBSTEPS) break;
        } else {
            h = mem[MEM_H_PREV] > 0.0 ? next_size(h_try, err, iterations) : 0.1 * h_try;
            rejected = 1;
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
    for (k = 0; k < MODEL.n_u; k++) { /* the inputs at t_end; their derivatives served this step only */
        values[off_u() + k] += mem[mem_du() + k] * h_comm;
        mem[mem_du() + k] = 0.0;
    }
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
        s->memory = calloc((size_t)memory_size(), sizeof(double));
        if (!s->values || !s->memory) { instance_free_state(s); return NULL; }
    }
    s->time = inst->state.time;
    s->h_next = inst->state.h_next;
    s->phase = inst->state.phase;
    s->stale = inst->state.stale;
    memcpy(s->values, inst->state.values, sizeof(double) * (size_t)instance_n_values());
    memcpy(s->memory, inst->state.memory, sizeof(double) * (size_t)memory_size());
    return s;
}

Status instance_set_state(Instance *inst, const InstanceState *s) {
    inst->state.time = s->time;
    inst->state.h_next = s->h_next;
    inst->state.phase = s->phase;
    inst->state.stale = s->stale;
    memcpy(inst->state.values, s->values, sizeof(double) * (size_t)instance_n_values());
    memcpy(inst->state.memory, s->memory, sizeof(double) * (size_t)memory_size());
    return STATUS_OK;
}

void instance_free_state(InstanceState *s) {
    if (!s) return;
    free(s->values);
    free(s->memory);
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

size_t instance_serialized_size(void) { return sizeof(double) * (size_t)(4 + instance_n_values() + memory_size()); }

Status instance_serialize(const InstanceState *s, char *buffer, size_t size) {
    double header[4];
    if (size < instance_serialized_size()) return STATUS_ERROR;
    header[0] = s->time; header[1] = s->h_next; header[2] = (double)s->phase; header[3] = (double)s->stale;
    memcpy(buffer, header, sizeof header);
    memcpy(buffer + sizeof header, s->values, sizeof(double) * (size_t)instance_n_values());
    memcpy(buffer + sizeof header + sizeof(double) * (size_t)instance_n_values(), s->memory,
           sizeof(double) * (size_t)memory_size());
    return STATUS_OK;
}

InstanceState *instance_deserialize(const char *buffer, size_t size) {
    double header[4];
    InstanceState *s;
    if (size != instance_serialized_size()) return NULL;
    s = calloc(1, sizeof(InstanceState));
    if (!s) return NULL;
    s->values = calloc((size_t)instance_n_values(), sizeof(double));
    s->memory = calloc((size_t)memory_size(), sizeof(double));
    if (!s->values || !s->memory) { instance_free_state(s); return NULL; }
    memcpy(header, buffer, sizeof header);
    s->time = header[0]; s->h_next = header[1]; s->phase = (Phase)(int)header[2]; s->stale = (int)header[3];
    memcpy(s->values, buffer + sizeof header, sizeof(double) * (size_t)instance_n_values());
    memcpy(s->memory, buffer + sizeof header + sizeof(double) * (size_t)instance_n_values(),
           sizeof(double) * (size_t)memory_size());
    return s;
}
