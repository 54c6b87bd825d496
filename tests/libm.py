"""Whether NumPy's elementary functions are the C library's on this processor.

The compiled loops (controller, Matérn kernels) call the C library's ``exp``, ``sin``,
``cos`` and ``atan2``; NumPy calls the same functions on processors without AVX-512,
and its own vectorised versions (a unit in the last place apart) on AVX-512 ones. The
bit-for-bit tests compare bit patterns where the two agree and fall back to a
closeness check where they do not, so the suite holds on either kind of processor.
"""

from __future__ import annotations

import math

import numpy as np

_PAIRS = {"exp": (np.exp, math.exp), "sin": (np.sin, math.sin), "cos": (np.cos, math.cos)}


def numpy_matches_libm(*names: str) -> bool:
    """Whether ``np.<name>`` equals ``math.<name>`` bit for bit on 20,000 random arguments."""
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-30.0, 5.0, 10_000), rng.normal(0.0, 3.0, 10_000)])
    for name in names:
        if name == "atan2":
            y = rng.normal(size=x.size)
            ref = np.array([math.atan2(a, b) for a, b in zip(y, x)])
            got = np.arctan2(y, x)
        else:
            npf, mf = _PAIRS[name]
            ref = np.array([mf(v) for v in x])
            got = npf(x)
        if not np.array_equal(ref.view(np.int64), got.view(np.int64)):
            return False
    return True


def assert_same(actual: np.ndarray, desired: np.ndarray, exact: bool, err_msg: str = "",
                rtol: float = 1e-10) -> None:
    """Bit patterns equal where ``exact``, else equal to ``rtol`` (NaNs in the same places)."""
    a = np.ascontiguousarray(actual, dtype=np.float64)
    b = np.ascontiguousarray(desired, dtype=np.float64)
    if exact:
        np.testing.assert_array_equal(a.view(np.int64), b.view(np.int64), err_msg=err_msg)
    else:
        np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * max(1.0, float(
            np.nanmax(np.abs(b), initial=0.0))), equal_nan=True, err_msg=err_msg)
