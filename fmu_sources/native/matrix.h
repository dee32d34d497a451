/* Small dense matrices: the C twin of shiftact/matrix.py (what the estimator
 * needs at initialization: products, an inverse, expm, a Riccati solution).
 * Header only (static functions). The same loops in the same order as the
 * Python: a sum() of products is 0.0 + p_1 + p_2 + ... (CPython 3.11's float
 * sum(); 3.12 compensates, docs/validation.md), max() keeps the first of equal
 * values. Functions that Python lets raise return 1 with the exception's text. */
#ifndef MATRIX_H
#define MATRIX_H

#include "model.h"   /* first: its pragma turns contraction off for what follows */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "pyfloat.h"

#define MX_MAX 8

typedef struct {
    int r, c;
    double a[MX_MAX][MX_MAX];
} Mat;

static Mat mx_zeros(int r, int c)
{
    Mat m;
    memset(&m, 0, sizeof m);   /* all bits zero is 0.0 */
    m.r = r;
    m.c = c;
    return m;
}

/* 0 if a is r x c, else 1 and its size (model_validate of a restored state:
 * the loops run to a->r and a->c, inside MX_MAX only for these sizes) */
static int mx_check_size(const char *name, const Mat *a, int r, int c, char *msg, size_t n)
{
    if (a->r == r && a->c == c)
        return 0;
    snprintf(msg, n, "matrix %s is %d x %d, where this state needs %d x %d", name, a->r, a->c,
             r, c);
    return 1;
}

static Mat mx_identity(int n)
{
    Mat m = mx_zeros(n, n);
    int k;
    for (k = 0; k < n; k++)
        m.a[k][k] = 1.0;
    return m;
}

static Mat mx_transpose(const Mat *a)
{
    Mat t = mx_zeros(a->c, a->r);
    int i, j;
    for (i = 0; i < a->r; i++)
        for (j = 0; j < a->c; j++)
            t.a[j][i] = a->a[i][j];
    return t;
}

static Mat mx_add(const Mat *a, const Mat *b)
{
    Mat s = *a;
    int i, j;
    for (i = 0; i < a->r; i++)
        for (j = 0; j < a->c; j++)
            s.a[i][j] = a->a[i][j] + b->a[i][j];
    return s;
}

static Mat mx_sub(const Mat *a, const Mat *b)
{
    Mat s = *a;
    int i, j;
    for (i = 0; i < a->r; i++)
        for (j = 0; j < a->c; j++)
            s.a[i][j] = a->a[i][j] - b->a[i][j];
    return s;
}

static Mat mx_scale(const Mat *a, double f)
{
    Mat s = *a;
    int i, j;
    for (i = 0; i < a->r; i++)
        for (j = 0; j < a->c; j++)
            s.a[i][j] = a->a[i][j] * f;
    return s;
}

static Mat mx_mul(const Mat *a, const Mat *b)
{
    Mat p = mx_zeros(a->r, b->c);
    int i, j, k;
    for (i = 0; i < a->r; i++)
        for (j = 0; j < b->c; j++) {
            double acc = 0.0;
            for (k = 0; k < a->c; k++)
                acc += a->a[i][k] * b->a[k][j];
            p.a[i][j] = acc;
        }
    return p;
}

/* mul_vec(a, v) into out */
static void mx_mul_vec(const Mat *a, const double *v, double *out)
{
    int i, k;
    for (i = 0; i < a->r; i++) {
        double acc = 0.0;
        for (k = 0; k < a->c; k++)
            acc += a->a[i][k] * v[k];
        out[i] = acc;
    }
}

/* Gauss-Jordan elimination with partial pivoting */
static int mx_inverse(const Mat *a, Mat *inv, char *msg, size_t n)
{
    double m[MX_MAX][2 * MX_MAX], row[2 * MX_MAX];
    int size = a->r, w = 2 * a->r, i, j, c, r;
    for (i = 0; i < size; i++)
        for (j = 0; j < w; j++)
            m[i][j] = j < size ? a->a[i][j] : (j - size == i ? 1.0 : 0.0);
    for (c = 0; c < size; c++) {
        int p = c;
        double best = fabs(m[c][c]), pivot;
        for (r = c + 1; r < size; r++)
            if (fabs(m[r][c]) > best) {
                best = fabs(m[r][c]);
                p = r;
            }
        if (m[p][c] == 0.0) {
            snprintf(msg, n, "ZeroDivisionError: singular matrix");
            return 1;
        }
        memcpy(row, m[p], sizeof row);
        memcpy(m[p], m[c], sizeof row);
        memcpy(m[c], row, sizeof row);
        pivot = m[c][c];
        for (j = 0; j < w; j++)
            m[c][j] = m[c][j] / pivot;
        for (r = 0; r < size; r++)
            if (r != c && m[r][c] != 0.0) {
                double f = m[r][c];
                for (j = 0; j < w; j++)
                    m[r][j] = m[r][j] - f * m[c][j];
            }
    }
    *inv = mx_zeros(size, size);
    for (i = 0; i < size; i++)
        for (j = 0; j < size; j++)
            inv->a[i][j] = m[i][size + j];
    return 0;
}

static double mx_norm1(const Mat *a)
{
    double best = 0.0;
    int i, j;
    for (j = 0; j < a->c; j++) {
        double s = 0.0;
        for (i = 0; i < a->r; i++)
            s += fabs(a->a[i][j]);
        if (j == 0 || s > best)
            best = s;
    }
    return best;
}

/* scaling and squaring with a degree-18 Taylor polynomial */
static int mx_expm(const Mat *a, Mat *out, char *msg, size_t n)
{
    int s = 0, k;
    double norm = mx_norm1(a);
    Mat x, term, result;
    if (isinf(norm)) {
        snprintf(msg, n, "ArithmeticError: the matrix exponential needs a finite matrix");
        return 1;
    }
    while (norm > 0.5) {
        norm *= 0.5;
        s += 1;
    }
    x = mx_scale(a, py_pow(0.5, (double)s, NULL));
    result = mx_identity(a->r);
    term = mx_identity(a->r);
    for (k = 1; k < 19; k++) {
        Mat t = mx_mul(&term, &x);
        term = mx_scale(&t, 1.0 / k);
        result = mx_add(&result, &term);
    }
    for (k = 0; k < s; k++)
        result = mx_mul(&result, &result);
    *out = result;
    return 0;
}

/* X = a^T X (I + g X)^-1 a + h by the structured doubling algorithm */
static int mx_dare(Mat a, Mat g, Mat h, Mat *out, char *msg, size_t n)
{
    const double tol = 1e-13;
    Mat eye = mx_identity(a.r);
    int it;
    for (it = 0; it < 100; it++) {
        Mat gh = mx_mul(&g, &h), sum = mx_add(&eye, &gh), w, aw, at, ath, wa, p, h_next, awg,
            d;
        double change;
        if (mx_inverse(&sum, &w, msg, n))
            return 1;
        aw = mx_mul(&a, &w);
        at = mx_transpose(&a);
        ath = mx_mul(&at, &h);
        wa = mx_mul(&w, &a);
        p = mx_mul(&ath, &wa);
        h_next = mx_add(&h, &p);
        awg = mx_mul(&aw, &g);
        p = mx_mul(&awg, &at);
        g = mx_add(&g, &p);
        a = mx_mul(&aw, &a);
        d = mx_sub(&h_next, &h);
        change = mx_norm1(&d);
        h = h_next;
        if (change <= tol * mx_norm1(&h)) {
            *out = h;
            return 0;
        }
    }
    snprintf(msg, n, "ArithmeticError: the Riccati iteration did not converge");
    return 1;
}

#endif /* MATRIX_H */
