"""Central finite differences for the Jacobian checks of the tests (a test helper)."""

from __future__ import annotations

from typing import Callable

import numpy as np


def central_jacobian(fun: Callable[[np.ndarray], np.ndarray], x: np.ndarray,
                     steps: np.ndarray | float) -> np.ndarray:
    """Return ``d fun / d x`` by central differences, one column per entry of ``x``.

    Parameters
    ----------
    fun : callable
        ``fun(x)`` of a 1-D array, any array-like result (flattened).
    x : ndarray
        The point.
    steps : float or ndarray
        Step per entry (a scalar: the same for all).
    """
    x = np.asarray(x, dtype=float)
    h = np.broadcast_to(np.asarray(steps, dtype=float), x.shape)
    cols = []
    for k in range(x.size):
        dx = np.zeros_like(x)
        dx[k] = h[k]
        cols.append((np.asarray(fun(x + dx)).ravel() - np.asarray(fun(x - dx)).ravel())
                    / (2.0 * h[k]))
    return np.stack(cols, axis=1)
