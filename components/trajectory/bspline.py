"""The clamped B-spline basis of the flat outputs (degree 5, 13 basis functions).

Knots: 13 basis functions of degree 5 on a clamped knot vector need 7 interior
knots, i.e. 9 distinct knots (8 uniform intervals). The paper's "eight knots
equally spaced" is read as 8 knot intervals; the 13 basis functions and 52
coefficients it also states fix that reading.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline

#: B-spline degree (order 6).
DEGREE: int = 5


#: Basis functions per flat output.
N_BASIS: int = 13


def knot_vector(n_basis: int = N_BASIS, degree: int = DEGREE) -> np.ndarray:
    """Clamped uniform knot vector on ``[0, 1]`` (normalised time ``tau = t / T``)."""
    inner = np.linspace(0.0, 1.0, n_basis - degree + 1)
    return np.concatenate([np.zeros(degree), inner, np.ones(degree)])


class BSplineBasis:
    """Basis matrices of the flat-output B-spline and its derivatives on a grid.

    Parameters
    ----------
    tau : array_like, shape (N,)
        Normalised times in ``[0, 1]``.
    n_basis, degree : int
        Basis size and degree.

    Attributes
    ----------
    mats : list of ndarray, shape (N, n_basis)
        ``mats[d][n, i] = d^d B_i / d tau^d (tau_n)`` for ``d = 0..4`` (scipy's
        :class:`~scipy.interpolate.BSpline` with identity coefficients).
    """

    def __init__(self, tau: np.ndarray, n_basis: int = N_BASIS, degree: int = DEGREE):
        self.tau = np.asarray(tau, dtype=float)
        self.n_basis = n_basis
        self.degree = degree
        spl = BSpline(knot_vector(n_basis, degree), np.eye(n_basis), degree)
        self.mats = [spl(self.tau)] + [spl.derivative(d)(self.tau) for d in range(1, 5)]

    def evaluate(self, coeffs: np.ndarray, T: float) -> list[np.ndarray]:
        """Flat output and its first four time derivatives, each (N, 4)."""
        coeffs = np.asarray(coeffs, dtype=float).reshape(self.n_basis, 4)
        return [m @ coeffs / T**d for d, m in enumerate(self.mats)]
