/* radau_linear.c: dense LU and RADAU5's transformed stage solve (see radau_linear.h). */
#include "radau_linear.h"

#include <math.h>

int lu_factor(double *a, int n, double *pivots) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int p = k;
        double max = fabs(a[k + k * n]);
        for (i = k + 1; i < n; i++)
            if (fabs(a[i + k * n]) > max) { max = fabs(a[i + k * n]); p = i; }
        if (!(max > 0.0) || !isfinite(max)) return -1;
        pivots[k] = (double)p;
        if (p != k)
            for (j = 0; j < n; j++) { double t = a[k + j * n]; a[k + j * n] = a[p + j * n]; a[p + j * n] = t; }
        for (i = k + 1; i < n; i++) {
            double factor = a[i + k * n] /= a[k + k * n];
            for (j = k + 1; j < n; j++) a[i + j * n] -= factor * a[k + j * n];
        }
    }
    return 0;
}

/* Column-oriented substitutions: contiguous in the column-major factors. */
void lu_solve(const double *restrict a, int n, const double *restrict pivots, double *restrict b) {
    int i, j;
    for (i = 0; i < n; i++) {
        int p = (int)pivots[i];
        double t = b[p]; b[p] = b[i]; b[i] = t;
    }
    for (j = 0; j < n; j++) {
        const double *column = a + j * n, x = b[j];
        for (i = j + 1; i < n; i++) b[i] -= column[i] * x;
    }
    for (j = n - 1; j >= 0; j--) {
        const double *column = a + j * n, x = b[j] /= column[j];
        for (i = 0; i < j; i++) b[i] -= column[i] * x;
    }
}

/* The complex LU: the real parts re and imaginary parts im of an n x n matrix, pivoting on
 * |re| + |im| (LAPACK's choice for complex matrices). */
static int complex_lu_factor(double *re, double *im, int n, double *pivots) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int p = k;
        double max = fabs(re[k + k * n]) + fabs(im[k + k * n]), inverse_re, inverse_im, size;
        for (i = k + 1; i < n; i++)
            if (fabs(re[i + k * n]) + fabs(im[i + k * n]) > max) { max = fabs(re[i + k * n]) + fabs(im[i + k * n]); p = i; }
        if (!(max > 0.0) || !isfinite(max)) return -1;
        pivots[k] = (double)p;
        if (p != k)
            for (j = 0; j < n; j++) {
                double t = re[k + j * n]; re[k + j * n] = re[p + j * n]; re[p + j * n] = t;
                t = im[k + j * n]; im[k + j * n] = im[p + j * n]; im[p + j * n] = t;
            }
        size = re[k + k * n] * re[k + k * n] + im[k + k * n] * im[k + k * n];
        inverse_re = re[k + k * n] / size;
        inverse_im = -im[k + k * n] / size;
        for (i = k + 1; i < n; i++) {
            const double factor_re = re[i + k * n] * inverse_re - im[i + k * n] * inverse_im;
            const double factor_im = re[i + k * n] * inverse_im + im[i + k * n] * inverse_re;
            re[i + k * n] = factor_re;
            im[i + k * n] = factor_im;
            for (j = k + 1; j < n; j++) {
                re[i + j * n] -= factor_re * re[k + j * n] - factor_im * im[k + j * n];
                im[i + j * n] -= factor_re * im[k + j * n] + factor_im * re[k + j * n];
            }
        }
    }
    return 0;
}

/* Solves (LU) x = b in place for b = b_re + i b_im (column-oriented, as lu_solve). */
static void complex_lu_solve(const double *restrict re, const double *restrict im, int n, const double *restrict pivots,
                             double *restrict b_re, double *restrict b_im) {
    int i, j;
    for (i = 0; i < n; i++) {
        int p = (int)pivots[i];
        double t = b_re[p]; b_re[p] = b_re[i]; b_re[i] = t;
        t = b_im[p]; b_im[p] = b_im[i]; b_im[i] = t;
    }
    for (j = 0; j < n; j++) {
        const double *column_re = re + j * n, *column_im = im + j * n, x_re = b_re[j], x_im = b_im[j];
        for (i = j + 1; i < n; i++) {
            b_re[i] -= column_re[i] * x_re - column_im[i] * x_im;
            b_im[i] -= column_re[i] * x_im + column_im[i] * x_re;
        }
    }
    for (j = n - 1; j >= 0; j--) {
        const double *column_re = re + j * n, *column_im = im + j * n;
        const double size = column_re[j] * column_re[j] + column_im[j] * column_im[j];
        const double x_re = (b_re[j] * column_re[j] + b_im[j] * column_im[j]) / size;
        const double x_im = (b_im[j] * column_re[j] - b_re[j] * column_im[j]) / size;
        b_re[j] = x_re;
        b_im[j] = x_im;
        for (i = 0; i < j; i++) {
            b_re[i] -= column_re[i] * x_re - column_im[i] * x_im;
            b_im[i] -= column_re[i] * x_im + column_im[i] * x_re;
        }
    }
}

int radau_factorise(const RadauTransform *tr, const double *dfv, const double *dfx, int m, int nx, double h,
                    double *real_lu, double *real_pivots, double *complex_lu, double *complex_pivots) {
    double *complex_im = complex_lu + m * m;
    int r, c;
    for (c = 0; c < m; c++)
        for (r = 0; r < m; r++) {
            const double p = dfv[r + c * m], q = c < nx ? dfx[r + c * m] : 0.0;
            real_lu[r + c * m] = p + h * tr->gamma0 * q;
            complex_lu[r + c * m] = p + h * tr->alpha * q;
            complex_im[r + c * m] = -h * tr->beta * q;
        }
    if (lu_factor(real_lu, m, real_pivots) != 0) return -1;
    return complex_lu_factor(complex_lu, complex_im, m, complex_pivots);
}

void radau_solve(const RadauTransform *tr, int m, int nx, const double *real_lu, const double *real_pivots,
                 const double *complex_lu, const double *complex_pivots, const double *restrict g, double *restrict dw,
                 double *restrict work) {
    const double *t = tr->t, *t_inverse = tr->t_inverse;
    const int nzr = m - nx;
    int i, k, r;
    for (k = 0; k < 3; k++) /* the right-hand side -(T^-1 (x) I) G */
        for (r = 0; r < m; r++)
            work[k * m + r] = -(t_inverse[k * 3] * g[r] + t_inverse[k * 3 + 1] * g[m + r] + t_inverse[k * 3 + 2] * g[2 * m + r]);
    lu_solve(real_lu, m, real_pivots, work);
    complex_lu_solve(complex_lu, complex_lu + m * m, m, complex_pivots, work + m, work + 2 * m);
    for (i = 0; i < 3; i++) { /* dW = (T (x) I) v, into the unknowns' layout */
        for (r = 0; r < nx; r++) dw[i * nx + r] = t[i * 3] * work[r] + t[i * 3 + 1] * work[m + r] + t[i * 3 + 2] * work[2 * m + r];
        for (r = nx; r < m; r++)
            dw[3 * nx + i * nzr + r - nx] = t[i * 3] * work[r] + t[i * 3 + 1] * work[m + r] + t[i * 3 + 2] * work[2 * m + r];
    }
}
