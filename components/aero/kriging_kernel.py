"""Compiled kernel of the HF kriging mean: one fused loop, vectorised exponentials.

:class:`~daimyo_mdao.components.aero.kriging_model.KrigingAeroModel` spends most of
an HF flight's time in ``sum_i gamma_i exp(s_i(x) - a(x) - c_i)`` over the training
points ``i`` of the six coefficient models, with the squared distance expanded:
``s_i = 2 sum_d theta_d x_d x_id``, ``a = sum_d theta_d x_d^2``,
``c_i = sum_d theta_d x_id^2``. NumPy evaluates it in passes (a matrix product,
three elementwise passes, ``exp``, a second product) through an ``n_train x n``
array, and its float64 ``exp`` is vectorised only with AVX-512; on AVX2 processors
it runs one number at a time. This kernel, compiled by Numba for the host
processor, fuses the passes into one loop over the flights per training point.

* **Short series.** The AVL surrogates have long correlation lengths (small
  ``theta`` in normalised features), so ``|s_i|`` stays small. Where a bound on
  it (``sum_d max_i |2 theta_d x_id| |x_d|``) is at most 0.2, each term is
  ``e^-a (gamma_i e^-c_i) e^s_i``: ``gamma_i e^-c_i`` is precomputed, ``e^-a`` is
  one exponential per state, and ``e^s`` is its Taylor series to degree 11
  (truncation below 1e-17 relative).
* **General exponential** for the other states (far outside the training data,
  e.g. rate features at near-zero airspeed), inlined as arithmetic the compiler
  vectorises: Cody-Waite reduction ``x = k ln 2 + r``, ``|r| <= ln 2 / 2`` (``k``
  rounded with the ``1.5 * 2^52`` trick, ``ln 2`` split in two parts so ``r`` is
  exact), the Taylor polynomial of ``e^r`` to degree 13 by Estrin's scheme, and
  ``2^-k`` built in the exponent bits. Below -700 the argument is clamped
  (``e^-700 = 1e-304``: the term vanishes against the others).

Against ``numpy.exp`` the exponentials are within a few units in the last place,
which the kriging's own cancellation between large weights ``gamma_i`` of both signs
(for coefficients of order 1) dwarfs: the
coefficients agree with the NumPy path to about 1e-8 relative
(``tests/components/test_kriging_kernel.py``); ``benchmarks/emulator.py --hf``
compares the flights of both paths and their speed. NaN and infinity propagate as
in NumPy, so a diverged flight stays visibly diverged.

Numba is a declared dependency; without it (or for surrogates the kernel does not
cover) :class:`KrigingAeroModel` keeps the NumPy path.
"""


from __future__ import annotations

import numpy as np

from daimyo_mdao.jit import AVAILABLE as _NUMBA
from daimyo_mdao.jit import cached_njit as _jit

try:  # pragma: no cover - exercised by the import itself
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic
except ImportError:  # pragma: no cover - numba is a declared dependency
    intrinsic = None

__all__ = ["AVAILABLE", "FEATURES", "exp_nonpositive", "kriging_sums"]

#: Number of surrogate features the kernel is written for (``avl_model.FEATURE_NAMES``).
FEATURES = 8

#: Whether Numba imported (the kernel exists).
AVAILABLE = intrinsic is not None and _NUMBA

_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01      # ln 2 to 32 bits: k * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10      # the rest of ln 2
_ROUND = 6755399441055744.0               # 1.5 * 2^52: adding it rounds to an integer
#: Floating-point licences of the kernel: fused multiply-adds only (the rounding
#: trick relies on the written order; NaN and infinity propagate as in NumPy).
_FASTMATH = {"contract"}
#: Largest |s| of the exponent's cross term ``s = w2 . x`` the short series takes.
_SMALL = 0.2


if AVAILABLE:
    @intrinsic
    def _bits_to_float(typingctx, bits):
        """Reinterpret an int64 as the float64 with the same bits."""
        sig = types.float64(types.int64)

        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], ir.DoubleType())

        return sig, codegen

    @_jit(fastmath=_FASTMATH, inline="always")
    def _exp_neg(x: float) -> float:
        if x < -700.0:                                         # NaN passes through
            x = -700.0
        kf = (-x * _LOG2E + _ROUND) - _ROUND                  # round(-x / ln 2)
        r = (x + kf * _LN2_HI) + kf * _LN2_LO                  # |r| <= ln 2 / 2
        r2 = r * r
        r4 = r2 * r2
        r8 = r4 * r4
        h0 = (1.0 + r) + r2 * (0.5 + r * (1.0 / 6.0))
        h1 = (1.0 / 24.0 + r * (1.0 / 120.0)) + r2 * (1.0 / 720.0 + r * (1.0 / 5040.0))
        h2 = ((1.0 / 40320.0 + r * (1.0 / 362880.0))
              + r2 * (1.0 / 3628800.0 + r * (1.0 / 39916800.0)))
        h3 = 1.0 / 479001600.0 + r * (1.0 / 6227020800.0)
        p = (h0 + r4 * h1) + r8 * (h2 + r4 * h3)
        k = np.int32(kf)
        return p * _bits_to_float(np.int64(1023 - k) << 52)

    @_jit(fastmath=_FASTMATH)
    def _exp_array(x: np.ndarray, out: np.ndarray) -> None:
        for j in range(x.size):
            out[j] = _exp_neg(x[j])

    @_jit(fastmath=_FASTMATH, inline="always")
    def _exp_small(s: float) -> float:
        # e^s for |s| <= _SMALL: Taylor to degree 11 (truncation below 1e-17 relative)
        p = 1.0 / 39916800.0
        p = p * s + 1.0 / 3628800.0
        p = p * s + 1.0 / 362880.0
        p = p * s + 1.0 / 40320.0
        p = p * s + 1.0 / 5040.0
        p = p * s + 1.0 / 720.0
        p = p * s + 1.0 / 120.0
        p = p * s + 1.0 / 24.0
        p = p * s + 1.0 / 6.0
        p = p * s + 0.5
        p = p * s + 1.0
        return p * s + 1.0

    @_jit(fastmath=_FASTMATH, inline="always")
    def _dot8(u, z0, z1, z2, z3, z4, z5, z6, z7):
        # the exponent's cross term w . x of one training point, in a fixed pairing
        return (((u[0] * z0 + u[1] * z1) + (u[2] * z2 + u[3] * z3))
                + ((u[4] * z4 + u[5] * z5) + (u[6] * z6 + u[7] * z7)))

    @_jit(fastmath=_FASTMATH)
    def _kriging_sums(xn, w2, c2, theta, gamma, gamma_c, w_max, out):
        k, nt = c2.shape
        n = xn.shape[1]
        x0, x1, x2, x3 = xn[0], xn[1], xn[2], xn[3]
        x4, x5, x6, x7 = xn[4], xn[5], xn[6], xn[7]
        a = np.empty(n)
        far = np.empty(n, dtype=np.bool_)
        xs = np.empty((8, n))              # the features the series loop sees
        fj = np.empty(n, dtype=np.int64)   # the far flights, their features, exponents, sums
        xf = np.empty((8, n))
        af = np.empty(n)
        accf = np.empty(n)
        for m in range(k):
            t = theta[m]
            wm = w_max[m]
            o = out[m]
            for j in range(n):
                a[j] = (t[0] * x0[j] * x0[j] + t[1] * x1[j] * x1[j]
                        + t[2] * x2[j] * x2[j] + t[3] * x3[j] * x3[j]
                        + t[4] * x4[j] * x4[j] + t[5] * x5[j] * x5[j]
                        + t[6] * x6[j] * x6[j] + t[7] * x7[j] * x7[j])
                bound = (wm[0] * abs(x0[j]) + wm[1] * abs(x1[j]) + wm[2] * abs(x2[j])
                         + wm[3] * abs(x3[j]) + wm[4] * abs(x4[j]) + wm[5] * abs(x5[j])
                         + wm[6] * abs(x6[j]) + wm[7] * abs(x7[j]))
                far[j] = not bound <= _SMALL           # NaN bounds count as far
                for d in range(8):
                    # a far flight enters the series loop at the origin (harmless, |s| = 0)
                    # and is redone below with the general exponential
                    xs[d, j] = 0.0 if far[j] else xn[d, j]
                o[j] = 0.0
            y0, y1, y2, y3 = xs[0], xs[1], xs[2], xs[3]
            y4, y5, y6, y7 = xs[4], xs[5], xs[6], xs[7]
            # e^(s - a - c) = e^-a (gamma e^-c) e^s with the series of e^s, four training
            # points per pass over the flights (each flight's features loaded once; four
            # independent series hide the latency of their multiply-add chains), then
            # two; the sum takes the pairs in order, so the grouping leaves every bit as
            # in a pass per pair
            i = 0
            while i + 3 < nt - nt % 2:
                u, v, p, r = w2[m, i], w2[m, i + 1], w2[m, i + 2], w2[m, i + 3]
                gu, gv = gamma_c[m, i], gamma_c[m, i + 1]
                gp, gr = gamma_c[m, i + 2], gamma_c[m, i + 3]
                for j in range(n):
                    z0, z1, z2, z3 = y0[j], y1[j], y2[j], y3[j]
                    z4, z5, z6, z7 = y4[j], y5[j], y6[j], y7[j]
                    su = _dot8(u, z0, z1, z2, z3, z4, z5, z6, z7)
                    sv = _dot8(v, z0, z1, z2, z3, z4, z5, z6, z7)
                    sp = _dot8(p, z0, z1, z2, z3, z4, z5, z6, z7)
                    sr = _dot8(r, z0, z1, z2, z3, z4, z5, z6, z7)
                    acc = o[j] + (gu * _exp_small(su) + gv * _exp_small(sv))
                    o[j] = acc + (gp * _exp_small(sp) + gr * _exp_small(sr))
                i += 4
            while i < nt - 1:
                u, v = w2[m, i], w2[m, i + 1]
                gu, gv = gamma_c[m, i], gamma_c[m, i + 1]
                for j in range(n):
                    z0, z1, z2, z3 = y0[j], y1[j], y2[j], y3[j]
                    z4, z5, z6, z7 = y4[j], y5[j], y6[j], y7[j]
                    su = _dot8(u, z0, z1, z2, z3, z4, z5, z6, z7)
                    sv = _dot8(v, z0, z1, z2, z3, z4, z5, z6, z7)
                    o[j] += gu * _exp_small(su) + gv * _exp_small(sv)
                i += 2
            if nt % 2 == 1:
                u = w2[m, nt - 1]
                gu = gamma_c[m, nt - 1]
                for j in range(n):
                    su = _dot8(u, y0[j], y1[j], y2[j], y3[j], y4[j], y5[j], y6[j], y7[j])
                    o[j] += gu * _exp_small(su)
            for j in range(n):
                o[j] *= _exp_neg(-a[j])
            # flights whose |s| may exceed _SMALL (far outside the training data): the
            # general exponential of the whole exponent, the far flights gathered so the
            # loop over them vectorises (each flight's sum in the training points' order)
            nf = 0
            for j in range(n):
                if far[j]:
                    fj[nf] = j
                    nf += 1
            if nf == 0:
                continue
            for q in range(nf):
                for d in range(8):
                    xf[d, q] = xn[d, fj[q]]
                af[q] = a[fj[q]]
                accf[q] = 0.0
            f0, f1, f2, f3 = xf[0], xf[1], xf[2], xf[3]
            f4, f5, f6, f7 = xf[4], xf[5], xf[6], xf[7]
            for i in range(nt):
                wi = w2[m, i]
                gi = gamma[m, i]
                ci = c2[m, i]
                for q in range(nf):
                    s = _dot8(wi, f0[q], f1[q], f2[q], f3[q], f4[q], f5[q], f6[q], f7[q])
                    accf[q] += gi * _exp_neg(s - af[q] - ci)
            for q in range(nf):
                o[fj[q]] = accf[q]


def exp_nonpositive(x: np.ndarray) -> np.ndarray:
    """Return the kernel's exponential of numbers ``<= 0`` (for tests and checks).

    Parameters
    ----------
    x : ndarray
        Arguments; values below -700 are treated as -700.

    Returns
    -------
    ndarray
        ``exp(x)``, to a few units in the last place.
    """
    if not AVAILABLE:
        raise ImportError("numba is not installed: the compiled kriging kernel is unavailable")
    x = np.ascontiguousarray(x, dtype=float).ravel()
    out = np.empty_like(x)
    _exp_array(x, out)
    return out


def kriging_sums(xn: np.ndarray, w2: np.ndarray, c2: np.ndarray, theta: np.ndarray,
                 gamma: np.ndarray, out: np.ndarray | None = None,
                 gamma_c: np.ndarray | None = None, w_max: np.ndarray | None = None,
                 ) -> np.ndarray:
    """Kernel sums ``sum_i gamma_ki exp(-sum_d theta_kd (x_dj - x_kid)^2)`` of ``k`` models.

    The squared distance is expanded as in
    :class:`~daimyo_mdao.components.aero.kriging_model.KrigingAeroModel`: the
    exponent is ``w2_ki . x_j - a_kj - c2_ki`` with ``w2 = 2 theta x_train``,
    ``a = theta . x^2`` and ``c2 = theta . x_train^2``.

    Parameters
    ----------
    xn : ndarray, shape (8, n)
        Normalised features of ``n`` states (C-contiguous rows).
    w2 : ndarray, shape (k, n_train, 8)
        Twice the scaled training points, ``2 theta_k x_train_k``.
    c2 : ndarray, shape (k, n_train)
        ``sum_d theta_kd x_train_kid^2``.
    theta : ndarray, shape (k, 8)
        Correlation parameters.
    gamma : ndarray, shape (k, n_train)
        Kriging weights.
    out : ndarray, shape (k, n), optional
        Output array.
    gamma_c, w_max : ndarray, shape (k, n_train) and (k, 8), optional
        ``gamma exp(-c2)`` and ``max_i |w2_ki|`` (computed when not given; a caller
        that evaluates the same models often passes them precomputed).

    Returns
    -------
    ndarray, shape (k, n)
    """
    if not AVAILABLE:
        raise ImportError("numba is not installed: the compiled kriging kernel is unavailable")
    if xn.shape[0] != FEATURES or w2.shape[2] != FEATURES:
        raise ValueError(f"the kriging kernel is written for {FEATURES} features")
    if out is None:
        out = np.empty((c2.shape[0], xn.shape[1]))
    if gamma_c is None:
        gamma_c = gamma * np.exp(-c2)
    if w_max is None:
        w_max = np.abs(w2).max(axis=1)
    _kriging_sums(np.ascontiguousarray(xn), w2, c2, theta, gamma, gamma_c, w_max, out)
    return out
