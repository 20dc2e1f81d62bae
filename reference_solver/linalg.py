"""Small dense solves for the compiled constrained dynamics (n <= 10 rows): written
out so numba keeps them allocation-free inside the integrator's inner loop."""
import math

from .jit import njit


@njit(cache=True, inline="always")
def cholesky_factor(A, n, rel=0.0):
    """Overwrite the lower triangle of A's leading n x n block (symmetric positive
    definite) with its Cholesky factor. False when a pivot falls to ``rel`` times its
    diagonal entry or below (rel > 0: A is taken as singular where roundoff alone keeps
    it positive)."""
    for j in range(n):
        d = A[j, j]
        a = d
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if d <= rel * a:
            return False
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    return True


@njit(cache=True, inline="always")
def substitute(L, rhs, out, n):
    """Solve L L^T out = rhs, L the Cholesky factor in the lower triangle of the
    leading n x n block of ``L``."""
    for i in range(n):
        s = rhs[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@njit(cache=True)
def cholesky_solve(A, rhs, out, rel=0.0):
    """Solve A out = rhs for symmetric positive definite A (A is overwritten by its
    Cholesky factor). False as for ``cholesky_factor``."""
    n = A.shape[0]
    if not cholesky_factor(A, n, rel):
        return False
    substitute(A, rhs, out, n)
    return True


@njit(cache=True)
def cholesky_substitute(L, rhs, out):
    """Solve L L^T out = rhs, L the Cholesky factor in the lower triangle of ``L``."""
    substitute(L, rhs, out, L.shape[0])
