/* model.h: what the code generated for one Modelica model provides to the generic runtime.
 *
 * The generator (cosim.toolchain.codegen) writes model.c, which defines MODEL below, and
 * model_equations.c (CasADi-generated numerics). Nothing in this runtime is model-specific.
 *
 * Storage: every FMU variable lives in one array `values`, indexed by its value reference:
 *   [ x (n_x states) | z (n_z algebraics, outputs included) | u (n_u inputs) |
 *     p (n_p parameters) | xdot (n_x state derivatives) ]
 * The Newton unknowns of one Radau IIA step are W = [K_1..K_s, Zr_1..Zr_s], K_i the state
 * derivatives and Zr_i the algebraics left implicit, at stage i.
 */
#ifndef COSIM_MODEL_H
#define COSIM_MODEL_H

#include <stddef.h>
#include "radau_linear.h"

/* Signature of a CasADi-generated function (casadi_int = long long, casadi_real = double). */
typedef int (*casadi_fn)(const double **arg, double **res, long long *iw, double *w, int mem);
typedef int (*casadi_work_fn)(long long *sz_arg, long long *sz_res, long long *sz_iw, long long *sz_w);

typedef struct {
    casadi_fn eval;
    casadi_work_fn work;
} GeneratedFunction;

typedef struct {
    const char *model_name;
    const char *instantiation_token; /* FMI 2 guid / FMI 3 instantiationToken */
    int n_x, n_z, n_u, n_p;
    int n_zr;        /* algebraics solved by Newton (the rest are explicit functions) */
    int n_free;      /* states whose start value is computed at initialisation */
    int n_values;    /* 2 n_x + n_z + n_u + n_p */
    int affine;      /* 1 if F is affine in [xdot; zr] (dF/d[xdot; zr] free of them): one Newton step
                      * solves the algebraic system exactly */
    const char *const *names;     /* [n_values] variable name per value reference */
    const double *start;          /* [n_values] start values */
    const double *nominal;        /* [n_values] Modelica nominal (default 1): scales the absolute tolerance */
    const int *zr_index;          /* [n_zr] index into z of each implicit algebraic */
    const int *free_index;        /* [n_free] index into x of each free state */
    const char *const *equation_origin; /* [n_x + n_zr] "File.mo:line" of each residual */
    /* init(v, x, u, p, t) -> (r, dr/dv); v = [xdot; zr; x_free], r = [F; initial equations] */
    GeneratedFunction init;
    /* algebraic(v, x, u, p, t) -> (F, dF/dv, dF/dx), dense; v = [xdot; zr]: consistent values at
     * fixed states, and the linearisation the solver's iteration matrices are built from */
    GeneratedFunction algebraic;
    /* stage_residual(W, x0, u, du, p, t0, h) -> G, the stage equations with the inputs a
     * first-order hold from their value u at t0 with derivatives du,
     * G_i = F(K_i, x0 + h sum_j A_ij K_j, Zr_i, u + c_i h du, p, t0 + c_i h), i = 1..s */
    GeneratedFunction stage_residual;
    /* outputs(xdot, x, zr, u, p, t) -> z: every algebraic, explicit ones evaluated */
    GeneratedFunction outputs;
    /* Radau IIA tableau (RADAU_STAGES entries each): nodes c, weights b (x1 = x0 + h sum_j b_j K_j; stiffly accurate: b = last
     * row of A), the embedded error estimate
     * err = (F_xdot + h gamma0 F_x)^-1 F_xdot h (gamma0 xdot0 + sum_j d_j K_j) (d = error_weights),
     * and A's eigen-decomposition, from which the stage iteration matrix is built and solved
     * (radau_linear.h; gamma0 is A's real eigenvalue) */
    const double *c, *b, *error_weights;
    RadauTransform transform;
    /* [N_SOLVER_SETTINGS] default solver settings (rtol, atol, h_max): the model's
     * experiment(Tolerance) annotation, else the toolchain's defaults (codegen.SOLVER_SETTINGS) */
    const double *solver_defaults;
    /* [n_values + N_SOLVER_SETTINGS] the declared min and max of every variable by value
     * reference (solver settings last), -INFINITY / INFINITY where none is declared */
    const double *min, *max;
} ModelInfo;

extern const ModelInfo MODEL;

#endif
