"""Small dense matrices as lists of rows: what the state estimator needs to
discretise its model and compute its gains at initialization (a few 4 x 4
products, an inverse, a matrix exponential, a Riccati solution), checked
against scipy in tests/test_estimator.py.

Sums are plain left-to-right loops (_dot), not sum(): CPython 3.12 made sum() of
floats compensated, and the C twin (fmu_sources/native/matrix.h) must repeat
the same operations whatever the Python version.

Standard library only: this module ships inside the FMU's resources.
"""

import math


def zeros(n, m):
    return [[0.0] * m for _ in range(n)]


def identity(n):
    return [[1.0 if r == c else 0.0 for c in range(n)] for r in range(n)]


def transpose(a):
    return [list(col) for col in zip(*a, strict=True)]


def add(a, b):
    return [[x + y for x, y in zip(ra, rb, strict=True)] for ra, rb in zip(a, b, strict=True)]


def sub(a, b):
    return [[x - y for x, y in zip(ra, rb, strict=True)] for ra, rb in zip(a, b, strict=True)]


def scale(a, s):
    return [[x * s for x in row] for row in a]


def _dot(xs, ys):
    acc = 0.0
    for x, y in zip(xs, ys, strict=True):
        acc += x * y
    return acc


def _abs_sum(xs):
    acc = 0.0
    for x in xs:
        acc += abs(x)
    return acc


def mul(a, b):
    bt = transpose(b)
    return [[_dot(row, col) for col in bt] for row in a]


def mul_vec(a, v):
    return [_dot(row, v) for row in a]


def inverse(a):
    """Gauss-Jordan elimination with partial pivoting; ZeroDivisionError if singular."""
    n = len(a)
    m = [list(row) + e for row, e in zip(a, identity(n), strict=True)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(m[r][c]))
        if m[p][c] == 0.0:
            raise ZeroDivisionError("singular matrix")
        m[c], m[p] = m[p], m[c]
        pivot = m[c][c]
        m[c] = [x / pivot for x in m[c]]
        for r in range(n):
            if r != c and m[r][c] != 0.0:
                f = m[r][c]
                m[r] = [x - f * y for x, y in zip(m[r], m[c], strict=True)]
    return [row[n:] for row in m]


def _norm1(a):
    return max(_abs_sum(a[r][c] for r in range(len(a))) for c in range(len(a[0])))


def expm(a):
    """exp(a) by scaling and squaring with a degree-18 Taylor polynomial (the
    scaled matrix has norm <= 1/2, so the truncation error is below 1e-22)."""
    s = 0
    norm = _norm1(a)
    if math.isinf(norm):   # the halving below would never end
        raise ArithmeticError("the matrix exponential needs a finite matrix")
    while norm > 0.5:
        norm *= 0.5
        s += 1
    x = scale(a, 0.5 ** s)
    n = len(a)
    result = identity(n)
    term = identity(n)
    for k in range(1, 19):
        term = scale(mul(term, x), 1.0 / k)
        result = add(result, term)
    for _ in range(s):
        result = mul(result, result)
    return result


def block(rows):
    """Assemble a matrix from a list of rows of blocks."""
    out = []
    for blocks in rows:
        for r in range(len(blocks[0])):
            out.append([x for b in blocks for x in b[r]])
    return out


def dare(a, g, h, tol=1e-13, max_iter=100):
    """X = a^T X (I + g X)^-1 a + h by the structured doubling algorithm (quadratic
    convergence; g = b r^-1 b^T, h = q of the usual form, both symmetric)."""
    n = len(a)
    eye = identity(n)
    for _ in range(max_iter):
        w = inverse(add(eye, mul(g, h)))
        aw = mul(a, w)
        h_next = add(h, mul(mul(transpose(a), h), mul(w, a)))
        g = add(g, mul(mul(aw, g), transpose(a)))
        a = mul(aw, a)
        change = _norm1(sub(h_next, h))
        h = h_next
        if change <= tol * _norm1(h):
            return h
    raise ArithmeticError("the Riccati iteration did not converge")
