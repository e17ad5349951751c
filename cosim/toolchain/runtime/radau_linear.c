/* radau_linear.c: dense LU and RADAU5's transformed stage solve (see radau_linear.h). */
#include "radau_linear.h"

#include <math.h>

/* The envelope, found during the elimination (see radau_linear.h), as doubles after the pivots:
 * the first nonzero column of each row of L (n until one is met, then at least the row's own
 * index) and the first nonzero row of each column of U. */
static void start_envelope(double *l_first, double *u_first, int n) {
    int i;
    for (i = 0; i < n; i++) { l_first[i] = n; u_first[i] = i; }
}

static void end_envelope(double *l_first, int n) {
    int i;
    for (i = 0; i < n; i++)
        if (l_first[i] > i) l_first[i] = i;
}

static void swap(double *a, double *b) {
    double t = *a;
    *a = *b;
    *b = t;
}

int lu_factor(double *a, int n) {
    double *pivots = a + n * n, *l_first = pivots + n, *u_first = l_first + n;
    int i, j, k, r, rows[n + 1]; /* the rows below the pivot with a nonzero multiplier */
    start_envelope(l_first, u_first, n);
    for (k = 0; k < n; k++) {
        int p = k, n_rows = 0;
        double max = fabs(a[k + k * n]);
        for (i = k + 1; i < n; i++)
            if (fabs(a[i + k * n]) > max) { max = fabs(a[i + k * n]); p = i; }
        if (!(max > 0.0) || !isfinite(max)) return -1;
        pivots[k] = (double)p;
        if (p != k) {
            for (j = 0; j < n; j++) swap(&a[k + j * n], &a[p + j * n]);
            swap(&l_first[k], &l_first[p]);
        }
        for (i = k + 1; i < n; i++) /* only the rows with a nonzero multiplier change */
            if (a[i + k * n] != 0.0) {
                a[i + k * n] /= a[k + k * n];
                if (l_first[i] == n) l_first[i] = k;
                rows[n_rows++] = i;
            }
        for (j = k + 1; j < n; j++) { /* column by column: contiguous; exact zeros change nothing */
            const double pivot_row = a[k + j * n];
            if (pivot_row == 0.0) continue;
            if (u_first[j] == j) u_first[j] = k;
            for (r = 0; r < n_rows; r++) a[rows[r] + j * n] -= a[rows[r] + k * n] * pivot_row;
        }
    }
    end_envelope(l_first, n);
    return 0;
}

/* Row-oriented forward and column-oriented back substitution within the envelope: each b[i]
 * receives the same updates in the same order as a dense substitution. */
void lu_solve(const double *restrict a, int n, double *restrict b) {
    const double *pivots = a + n * n, *l_first = pivots + n, *u_first = l_first + n;
    int i, j;
    for (i = 0; i < n; i++) {
        int p = (int)pivots[i];
        if (p != i) { double t = b[p]; b[p] = b[i]; b[i] = t; }
    }
    for (i = 1; i < n; i++) {
        double sum = b[i];
        for (j = (int)l_first[i]; j < i; j++) sum -= a[i + j * n] * b[j];
        b[i] = sum;
    }
    for (j = n - 1; j >= 0; j--) {
        const double *column = a + j * n, x = b[j] /= column[j];
        for (i = (int)u_first[j]; i < j; i++) b[i] -= column[i] * x;
    }
}

/* The complex LU: the real parts re and imaginary parts im of an n x n matrix, pivoting on
 * |re| + |im| (LAPACK's choice for complex matrices), then pivots and envelope (as lu_factor). */
static int complex_lu_factor(double *re, int n) {
    double *im = re + n * n, *pivots = im + n * n, *l_first = pivots + n, *u_first = l_first + n;
    int i, j, k, r, rows[n + 1]; /* the rows below the pivot with a nonzero multiplier */
    start_envelope(l_first, u_first, n);
    for (k = 0; k < n; k++) {
        int p = k, n_rows = 0;
        double max = fabs(re[k + k * n]) + fabs(im[k + k * n]), inverse_re, inverse_im, size;
        for (i = k + 1; i < n; i++)
            if (fabs(re[i + k * n]) + fabs(im[i + k * n]) > max) { max = fabs(re[i + k * n]) + fabs(im[i + k * n]); p = i; }
        if (!(max > 0.0) || !isfinite(max)) return -1;
        pivots[k] = (double)p;
        if (p != k) {
            for (j = 0; j < n; j++) { swap(&re[k + j * n], &re[p + j * n]); swap(&im[k + j * n], &im[p + j * n]); }
            swap(&l_first[k], &l_first[p]);
        }
        size = re[k + k * n] * re[k + k * n] + im[k + k * n] * im[k + k * n];
        inverse_re = re[k + k * n] / size;
        inverse_im = -im[k + k * n] / size;
        for (i = k + 1; i < n; i++)
            if (re[i + k * n] != 0.0 || im[i + k * n] != 0.0) {
                const double factor_re = re[i + k * n] * inverse_re - im[i + k * n] * inverse_im;
                const double factor_im = re[i + k * n] * inverse_im + im[i + k * n] * inverse_re;
                re[i + k * n] = factor_re;
                im[i + k * n] = factor_im;
                if (l_first[i] == n) l_first[i] = k;
                rows[n_rows++] = i;
            }
        for (j = k + 1; j < n; j++) {
            const double pivot_re = re[k + j * n], pivot_im = im[k + j * n];
            if (pivot_re == 0.0 && pivot_im == 0.0) continue;
            if (u_first[j] == j) u_first[j] = k;
            for (r = 0; r < n_rows; r++) {
                const int row = rows[r];
                const double factor_re = re[row + k * n], factor_im = im[row + k * n];
                re[row + j * n] -= factor_re * pivot_re - factor_im * pivot_im;
                im[row + j * n] -= factor_re * pivot_im + factor_im * pivot_re;
            }
        }
    }
    end_envelope(l_first, n);
    return 0;
}

/* Solves (LU) x = b in place for b = b_re + i b_im (within the envelope, as lu_solve). */
static void complex_lu_solve(const double *restrict re, int n, double *restrict b_re, double *restrict b_im) {
    const double *im = re + n * n, *pivots = im + n * n, *l_first = pivots + n, *u_first = l_first + n;
    int i, j;
    for (i = 0; i < n; i++) {
        int p = (int)pivots[i];
        if (p != i) {
            double t = b_re[p]; b_re[p] = b_re[i]; b_re[i] = t;
            t = b_im[p]; b_im[p] = b_im[i]; b_im[i] = t;
        }
    }
    for (i = 1; i < n; i++) {
        double sum_re = b_re[i], sum_im = b_im[i];
        for (j = (int)l_first[i]; j < i; j++) {
            sum_re -= re[i + j * n] * b_re[j] - im[i + j * n] * b_im[j];
            sum_im -= re[i + j * n] * b_im[j] + im[i + j * n] * b_re[j];
        }
        b_re[i] = sum_re;
        b_im[i] = sum_im;
    }
    for (j = n - 1; j >= 0; j--) {
        const double *column_re = re + j * n, *column_im = im + j * n;
        const double size = column_re[j] * column_re[j] + column_im[j] * column_im[j];
        const double x_re = (b_re[j] * column_re[j] + b_im[j] * column_im[j]) / size;
        const double x_im = (b_im[j] * column_re[j] - b_re[j] * column_im[j]) / size;
        b_re[j] = x_re;
        b_im[j] = x_im;
        for (i = (int)u_first[j]; i < j; i++) {
            b_re[i] -= column_re[i] * x_re - column_im[i] * x_im;
            b_im[i] -= column_re[i] * x_im + column_im[i] * x_re;
        }
    }
}

int radau_factorise(const RadauTransform *tr, const double *dfv, const double *dfx, int m, int nx, double h,
                    double *real_lu, double *complex_lu) {
    double *complex_im = complex_lu + m * m;
    int r, c;
    for (c = 0; c < m; c++)
        for (r = 0; r < m; r++) {
            const double p = dfv[r + c * m], q = c < nx ? dfx[r + c * m] : 0.0;
            real_lu[r + c * m] = p + h * tr->gamma0 * q;
            complex_lu[r + c * m] = p + h * tr->alpha * q;
            complex_im[r + c * m] = -h * tr->beta * q;
        }
    if (lu_factor(real_lu, m) != 0) return -1;
    return complex_lu_factor(complex_lu, m);
}

void radau_solve(const RadauTransform *tr, int m, int nx, const double *real_lu, const double *complex_lu,
                 const double *restrict g, double *restrict dw, double *restrict work) {
    const double *t = tr->t, *ti = tr->t_inverse; /* in locals: the stores below cannot change them */
    const double t00 = t[0], t01 = t[1], t02 = t[2], t10 = t[3], t11 = t[4], t12 = t[5], t20 = t[6], t21 = t[7], t22 = t[8];
    const double i00 = ti[0], i01 = ti[1], i02 = ti[2], i10 = ti[3], i11 = ti[4], i12 = ti[5], i20 = ti[6], i21 = ti[7],
                 i22 = ti[8];
    const double *g1 = g + m, *g2 = g + 2 * m;
    double *v1 = work + m, *v2 = work + 2 * m, *k1 = dw + nx, *k2 = dw + 2 * nx, *zr = dw + 2 * nx;
    const int nzr = m - nx;
    int r;
    for (r = 0; r < m; r++) { /* the right-hand side -(T^-1 (x) I) G */
        work[r] = -(i00 * g[r] + i01 * g1[r] + i02 * g2[r]);
        v1[r] = -(i10 * g[r] + i11 * g1[r] + i12 * g2[r]);
        v2[r] = -(i20 * g[r] + i21 * g1[r] + i22 * g2[r]);
    }
    lu_solve(real_lu, m, work);
    complex_lu_solve(complex_lu, m, v1, v2);
    for (r = 0; r < nx; r++) { /* dW = (T (x) I) v, into the unknowns' layout [K_1, K_2, K_3, Zr_1, Zr_2, Zr_3] */
        dw[r] = t00 * work[r] + t01 * v1[r] + t02 * v2[r];
        k1[r] = t10 * work[r] + t11 * v1[r] + t12 * v2[r];
        k2[r] = t20 * work[r] + t21 * v1[r] + t22 * v2[r];
    }
    for (r = nx; r < m; r++) { /* zr + r: Zr_1 at 3 nx + r - nx */
        zr[r] = t00 * work[r] + t01 * v1[r] + t02 * v2[r];
        zr[nzr + r] = t10 * work[r] + t11 * v1[r] + t12 * v2[r];
        zr[2 * nzr + r] = t20 * work[r] + t21 * v1[r] + t22 * v2[r];
    }
}
