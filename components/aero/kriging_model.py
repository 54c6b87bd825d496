"""Fast evaluation of the high-fidelity aerodynamic surrogates inside the emulator.

:func:`~daimyo_mdao.components.aero.surrogates.hf_force_torque` evaluates the six
kriging models of AVL's coefficients through the generic
:func:`~daimyo_mdao.surrogates.kriging.predict_many`, which forms every
difference ``x - x_i`` of the ``n`` states and the ``n_train`` training points
(``n x n_train x d`` numbers) before weighting them. Inside the closed-loop
simulation that is called eight times per control period for every flight, so
:class:`KrigingAeroModel` evaluates the same closed form with the squared
distances expanded,

    sum_d theta_d (x_d - x_id)^2 = sum_d theta_d x_d^2 - 2 sum_d theta_d x_d x_id
                                   + sum_d theta_d x_id^2,

so that the cross term of all six models is one matrix product
``(6 n_train x d) @ (d x n)`` and the last term is precomputed. The result is the
same prediction (``tests/components/test_emulator.py`` checks it against
``hf_force_torque`` to 1e-9 relative), in the emulator's component-first layout.
Where Numba is installed the sums over the training points run in the compiled
kernel of :mod:`~daimyo_mdao.components.aero.kriging_kernel` (the same expansion
fused into one loop with a vectorised exponential); ``kernel="numpy"`` keeps the
NumPy passes, the reference path of ``benchmarks/emulator.py --hf``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from daimyo_mdao.components.aero import kriging_kernel

__all__ = ["KrigingAeroModel"]


class KrigingAeroModel:
    """The HF surrogates as an emulator aerodynamic model (fast path of ``hf_force_torque``).

    Parameters
    ----------
    surrogates : AeroSurrogates
        The design's surrogates (``aero_avl.AeroSurrogates``): six models of
        the body-axis coefficients ``CX CY CZ Cl Cm Cn`` (DESIGN.md axes) over
        the features ``v/|v|, (delta1 + delta2) / 2, (delta1 - delta2) / 2, p b/2V, q c/2V,
        r b/2V`` (``avl_model.FEATURE_NAMES``).
    rho : float
        Air density [kg/m^3].
    kernel : {"auto", "compiled", "numpy"}
        How the kriging sums are evaluated: the compiled kernel
        (:mod:`~daimyo_mdao.components.aero.kriging_kernel`, several times faster,
        the same numbers to about 1e-8 relative), NumPy's passes (the reference
        path), or ``"auto"``: the compiled kernel where it applies (Numba
        installed, the six models sharing one normalisation of the 8 features).
    """

    def __init__(self, surrogates: Any, rho: float = 1.225, kernel: str = "auto"):
        self.surrogates = surrogates
        self.rho = float(rho)
        models = surrogates.models
        self._S, self._b, self._c = float(surrogates.S), float(surrogates.b), float(surrogates.c)
        xt = np.stack([m.x_train for m in models])            # (k, n_t, d)
        self._k, self._nt, self._d = xt.shape
        self._off = np.stack([m.x_offset for m in models])    # (k, d)
        self._scale = np.stack([m.x_scale for m in models])
        self._shared = bool(np.allclose(self._off, self._off[0])
                            and np.allclose(self._scale, self._scale[0]))
        theta = np.stack([m.theta for m in models])            # (k, d)
        self._theta = theta
        self._w = np.ascontiguousarray((theta[:, None, :] * xt).reshape(-1, self._d))
        self._c2 = np.sum(theta[:, None, :] * xt * xt, axis=2)  # (k, n_t)
        self._gamma = np.stack([m.gamma for m in models])[:, None, :]   # (k, 1, n_t)
        self._beta = np.stack([m.beta for m in models])        # (k, p)
        self._linear = models[0].trend == "linear"
        self._y_off = np.array([m.y_offset for m in models])[:, None]
        self._y_scale = np.array([m.y_scale for m in models])[:, None]
        if kernel not in ("auto", "compiled", "numpy"):
            raise ValueError(f"kernel must be 'auto', 'compiled' or 'numpy', not {kernel!r}")
        fits = kriging_kernel.AVAILABLE and self._shared and self._d == kriging_kernel.FEATURES
        if kernel == "compiled" and not fits:
            raise ValueError("the compiled kriging kernel needs numba and 8 shared features")
        self.kernel = "compiled" if kernel != "numpy" and fits else "numpy"
        if self.kernel == "compiled":
            self._w2 = np.ascontiguousarray(2.0 * theta[:, None, :] * xt)       # (k, n_t, d)
            self._gamma2 = np.ascontiguousarray(self._gamma[:, 0, :])         # (k, n_t)
            self._c2 = np.ascontiguousarray(self._c2)
            self._theta = np.ascontiguousarray(theta)
            self._gamma_c = self._gamma2 * np.exp(-self._c2)
            self._w_max = np.abs(self._w2).max(axis=1)

    #: Flights per block of the kernel evaluation (keeps the 6 x n_train x block array in cache).
    block = 128

    def coefficients_rows(self, features: np.ndarray) -> np.ndarray:
        """Coefficients ``(6, n)`` at features ``(d, n)``."""
        n = features.shape[1]
        if self.kernel == "compiled":
            xn = (features - self._off[0][:, None]) / self._scale[0][:, None]
            y = kriging_kernel.kriging_sums(xn, self._w2, self._c2, self._theta, self._gamma2,
                                            gamma_c=self._gamma_c, w_max=self._w_max)
            return self._finish(y, xn)
        if n <= self.block:
            return self._coefficients(features)
        out = np.empty((self._k, n))
        for j in range(0, n, self.block):
            out[:, j:j + self.block] = self._coefficients(features[:, j:j + self.block])
        return out

    def _coefficients(self, features: np.ndarray) -> np.ndarray:
        k, nt, n = self._k, self._nt, features.shape[1]
        if self._shared:
            xn = (features - self._off[0][:, None]) / self._scale[0][:, None]   # (d, n)
            cross = (self._w @ xn).reshape(k, nt, n)
            a = self._theta @ (xn * xn)                                        # (k, n)
            basis = xn
        else:
            xn_k = (features[None] - self._off[:, :, None]) / self._scale[:, :, None]
            w = self._w.reshape(k, nt, self._d)
            cross = np.matmul(w, xn_k)
            a = np.einsum("kd,kdn->kn", self._theta, xn_k * xn_k)
            basis = None
        arg = 2.0 * cross
        arg -= a[:, None, :]
        arg -= self._c2[:, :, None]
        np.exp(arg, out=arg)
        y = np.matmul(self._gamma, arg)[:, 0, :]                               # (k, n)
        if basis is not None:
            return self._finish(y, basis)
        y += self._beta[:, :1]
        if self._linear:
            y += np.einsum("kd,kdn->kn", self._beta[:, 1:], xn_k)
        return self._y_off + self._y_scale * y

    def _finish(self, y: np.ndarray, xn: np.ndarray) -> np.ndarray:
        """Coefficients from the kernel sums ``y (6, n)`` at shared normalised features."""
        y += self._beta[:, :1]
        if self._linear:
            y += self._beta[:, 1:] @ xn
        return self._y_off + self._y_scale * y

    def features_rows(self, v_local: np.ndarray, omega_local: np.ndarray,
                      delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Surrogate features ``(8, n)`` and airspeed ``(n,)`` of local states in rows."""
        vx, vy, vz = v_local[0], v_local[1], v_local[2]
        speed = np.sqrt(vx * vx + vy * vy + vz * vz)
        moving = speed > 1e-12
        safe = np.where(moving, speed, 1.0)
        inv = 1.0 / safe
        feat = np.empty((8, vx.size))
        feat[0] = np.where(moving, vx * inv, 1.0)
        feat[1] = vy * inv
        feat[2] = vz * inv
        feat[3] = 0.5 * (delta[0] + delta[1])
        feat[4] = 0.5 * (delta[0] - delta[1])
        half = 0.5 * inv
        feat[5] = omega_local[0] * (self._b * half)
        feat[6] = omega_local[1] * (self._c * half)
        feat[7] = omega_local[2] * (self._b * half)
        return feat, speed

    def loads_rows(self, coef: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force and moment ``(3, n)`` of coefficients ``(6, n)`` at airspeed ``(n,)``."""
        qs = (0.5 * self.rho * self._S) * speed * speed
        f = coef[0:3] * qs
        tau = coef[3:6] * qs
        tau[0] *= self._b
        tau[1] *= self._c
        tau[2] *= self._b
        return f, tau

    def force_torque_rows(self, v_local: np.ndarray, omega_local: np.ndarray,
                          delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Aerodynamic force and moment ``(3, n)`` from rows ``(3, n)``, ``(3, n)``, ``(2, n)``."""
        feat, speed = self.features_rows(v_local, omega_local, delta)
        return self.loads_rows(self.coefficients_rows(feat), speed)

    def force_torque(self, v_local: np.ndarray, omega_local: np.ndarray,
                     delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Emulator interface in ``(n, 3)`` layout (see ``emulator.AeroModel``)."""
        f, tau = self.force_torque_rows(np.asarray(v_local, float).T,
                                        np.asarray(omega_local, float).T,
                                        np.asarray(delta, float).T)
        return f.T, tau.T

