/* radau_linear.h: the linear algebra of the solver (instance.c): dense LU with partial pivoting,
 * and the simplified Newton step of the 3-stage Radau IIA stage system by RADAU5's
 * transformation (Hairer & Wanner, Solving ODEs II, Sect. IV.8).
 *
 * The stage system of m residuals F(xdot, x, zr) per stage, with unknowns w_i = [K_i; Zr_i]
 * (the state derivatives and implicit algebraics at stage i), has the iteration matrix
 *   M = I (x) P + h A (x) Q,   P = [F_xdot, F_zr],  Q = [F_x, 0]   (3m x 3m).
 * With T^-1 A T = [[gamma0, 0, 0], [0, alpha, beta], [0, -beta, alpha]] it splits into the real
 * m x m block P + h gamma0 Q and the complex m x m block P + h (alpha - i beta) Q, which act on
 * the transformed unknowns v = (T^-1 (x) I) w (the complex one on v_2 + i v_3). The real block is
 * also the matrix of the embedded error estimate. Complex arithmetic is written out in reals.
 * Matrices are column-major (CasADi's dense layout). A factorisation is one array of doubles, so
 * that it can live in the solver memory of the FMU state: the factors, the pivot rows, and the
 * envelope of the factors (the first nonzero column of each row of L and the first nonzero row
 * of each column of U): the substitutions skip the zeros outside it, which in the sparse
 * iteration matrices of the models (a state's residual depends on a few states) are most of L
 * and U, and give the same result as dense ones (each entry receives the same updates in the
 * same order).
 */
#ifndef COSIM_RADAU_LINEAR_H
#define COSIM_RADAU_LINEAR_H

#define RADAU_STAGES 3 /* Radau IIA's s: the transformation is for 3 stages (order 5) */

typedef struct {
    const double *t, *t_inverse; /* T and T^-1, 3 x 3 row-major */
    double gamma0, alpha, beta;  /* A's eigenvalues gamma0 and alpha +- i beta */
} RadauTransform;

/* Doubles of a factorisation of an n x n real or complex matrix: factors, pivots, envelope. */
#define LU_SIZE(n) ((n) * (n) + 3 * (n))
#define COMPLEX_LU_SIZE(n) (2 * (n) * (n) + 3 * (n))

/* LU of the n x n matrix in lu [LU_SIZE(n)] (its first n x n) in place; -1 if an entry is not
 * finite or a pivot is zero or not finite. */
int lu_factor(double *lu, int n);
/* Solves (LU) x = b in place. */
void lu_solve(const double *restrict lu, int n, double *restrict b);

/* Factorises the real block into real_lu [LU_SIZE(m)] and the complex block into complex_lu
 * [COMPLEX_LU_SIZE(m): real parts, imaginary parts, then pivots and envelope] from dfv =
 * dF/d[xdot; zr] (m x m) and dfx = dF/dx (m x nx) for the substep h. Returns -1 if either is
 * singular or not finite. */
int radau_factorise(const RadauTransform *tr, const double *dfv, const double *dfx, int m, int nx, double h,
                    double *real_lu, double *complex_lu);

/* The simplified Newton step dW = -M^-1 G: g [3 m] the stage residuals by stage (rows i m ..
 * i m + m - 1), dw [3 m] the step in the unknowns' layout [K_1, K_2, K_3, Zr_1, Zr_2, Zr_3] (nx and
 * m - nx each); work [3 m] scratch. */
void radau_solve(const RadauTransform *tr, int m, int nx, const double *real_lu, const double *complex_lu,
                 const double *restrict g, double *restrict dw, double *restrict work);

#endif
