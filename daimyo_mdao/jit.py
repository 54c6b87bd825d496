"""One way to compile the project's Numba loops: ``numba.njit`` with its on-disk cache.

Numba keeps compiled loops next to the source or in the user's cache folder, so a
process after the first starts without compiling. Where neither can be written (a
read-only installation without a home folder) Numba refuses ``cache=True`` when the
decorator runs; the loop is then compiled once per process instead. Without Numba
(a declared dependency, so only in a broken environment) the decorated function stays
plain Python and the callers keep their NumPy paths (each module's ``AVAILABLE``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

try:  # pragma: no cover - exercised by the import itself
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    njit = None

__all__ = ["AVAILABLE", "cached_njit"]

#: Whether Numba imported.
AVAILABLE = njit is not None


def cached_njit(**options: Any) -> Callable[[Callable], Callable]:
    """Return a decorator: ``numba.njit(cache=True, **options)``, uncached where it must be.

    Parameters
    ----------
    **options
        Options of ``numba.njit`` (``fastmath``, ``error_model``, ``inline``, ...).

    Returns
    -------
    callable
        The decorator; without Numba it returns the function unchanged.
    """
    def decorate(func: Callable) -> Callable:
        if njit is None:  # pragma: no cover
            return func
        try:
            return njit(cache=True, **options)(func)
        except RuntimeError:               # "cannot cache function ...: no locator available"
            return njit(cache=False, **options)(func)
    return decorate
