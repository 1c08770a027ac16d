"""The matrix exponential of many small matrices at once: the zero-order holds of a
plant family (:mod:`hydrosize.qft.discretise`) and its sampled step responses
(:mod:`hydrosize.qft.analysis`)."""
import numba
import numpy as np

__all__ = ["expm_stack"]


@numba.njit(cache=True)
def expm_stack(a):
    """e^{A} for a stack of small matrices (n, k, k): scaling and squaring with a
    degree-16 Taylor polynomial (scaled norm below 1/2: error below 1e-20), each
    matrix on its own (scipy's stacked expm took 4 ms per 3 x 3 matrix here).

    Parameters
    ----------
    a : ndarray of float, shape (n, k, k)
        The matrices (real; the callers' augmented ``[[A dt, B dt], [0, 0]]`` blocks).

    Returns
    -------
    ndarray, shape (n, k, k)
        ``e^{a[i]}`` for each i.
    """
    n, k = a.shape[0], a.shape[1]
    out = np.empty_like(a)
    for i in range(n):
        norm = 0.0
        for c in range(k):
            col = 0.0
            for r in range(k):
                col += abs(a[i, r, c])
            norm = max(norm, col)
        squarings = 0
        while norm > 0.5:
            norm *= 0.5
            squarings += 1
        m = a[i] / (2.0 ** squarings)
        term = np.eye(k)
        total = np.eye(k)
        for order in range(1, 17):
            term = term @ m / order
            total += term
        for _ in range(squarings):
            total = total @ total
        out[i] = total
    return out
