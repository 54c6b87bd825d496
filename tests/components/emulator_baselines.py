"""Baselines of the emulator tests and of ``benchmarks/emulator.py`` (not library code).

* :class:`SolveIVPEmulator`: the emulator with each control period integrated flight
  by flight by ``scipy.integrate.solve_ivp`` (adaptive RK45) instead of the batched
  RK4 -- a reference for accuracy checks and the benchmark's per-flight loop; it
  overrides :meth:`Emulator.integrate_period` and nothing else.
* :class:`OpenLoopController`: plays the reference inputs back (no feedback), an
  object of the emulator's ``Controller`` interface.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from daimyo_mdao.components.flight.emulator import Emulator


class SolveIVPEmulator(Emulator):
    """The emulator with ``solve_ivp`` (RK45, ``rtol``; ``atol = rtol * 1e-3``) per flight.

    Takes the :class:`Emulator` arguments and ``rtol`` (keyword, default 1e-8).
    """

    def __init__(self, *args, rtol: float = 1e-8, **kwargs):
        super().__init__(*args, **kwargs)
        self.rtol = float(rtol)

    def integrate_period(self, x, u0, du, g0, dg, fraction, plant):
        """Integrate one control period flight by flight with ``solve_ivp``."""
        dt = self.settings.dt
        length = fraction * dt
        out = np.empty_like(x)
        rtol = self.rtol
        for j in range(x.shape[1]):
            pj = plant.select(slice(j, j + 1))
            uj, duj, gj, dgj = u0[:, j:j + 1], du[:, j:j + 1], g0[:, j:j + 1], dg[:, j:j + 1]

            def fun(t, y, pj=pj, uj=uj, duj=duj, gj=gj, dgj=dgj):
                s = t / dt
                return self.state_derivative(y[:, None], uj + s * duj, gj + s * dgj, pj)[:, 0]

            sol = solve_ivp(fun, (0.0, float(length[j])), x[:, j], method="RK45", rtol=rtol,
                            atol=rtol * 1e-3)
            y = sol.y[:, -1]
            y[3:7] /= np.linalg.norm(y[3:7])
            out[:, j] = y
        return out


class OpenLoopController:
    """Plays back the reference inputs (no feedback); for tests and as a baseline."""

    def reset(self, gains, ref):
        """No state."""
        return {}

    def command(self, meas, ref, ref_next, gains, state):
        """Return the reference input at the next sample (reached there by the hold)."""
        return ref_next.u.copy()
