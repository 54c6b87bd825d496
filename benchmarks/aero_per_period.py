"""Aerodynamic coefficients once per control period: how far the flights move.

Question (issue 14's first lever): the HF emulator evaluates the six kriging models at
each of the four Runge-Kutta stages of a 10 ms control period, and the kriging is most
of a flight's time. Would evaluating them once per period (at its start) keep the
flights? Two forms, side by side with the default in the same run:

* ``hold``: the coefficients of the period's start at all four stages (the loads still
  follow the dynamic pressure of each stage);
* ``linear``: the coefficients and their exact Jacobian with respect to the surrogate
  features at the period's start, ``C(f) = C(f0) + J (f - f0)`` at the later stages
  (a kriging gradient costs a fraction of an evaluation).

Both fly the issue's physics check: 128 flights (4 missions x 8 samples x 4 gain sets)
each of the baseline and of the paper run's first Sobol design, compared flight by
flight with the default path (thrust integral, state-error integral, crash set; the
issue asks for the thrust integral within 0.1 %). The script also prints how far the
features move within a period (normalised units): the elevons ramp over each period
from the previous command to the new one (first-order hold), up to their full travel
when the controller saturates them, and the surrogates are not linear over that range.

    python benchmarks/aero_per_period.py [--samples 8] [--gain-sets 4]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
from daimyo_mdao.components.flight.controller import CascadedController, trim_kwargs
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator import Emulator
from daimyo_mdao.components.flight.emulator_types import Airframe
from daimyo_mdao.components.flight.plant import _derivative

sys.path.insert(0, str(Path(__file__).resolve().parent))
from emulator import GAINS, _hf_design  # noqa: E402


class PeriodCoefficients(KrigingAeroModel):
    """The HF surrogates with the coefficients evaluated at the period's start only."""

    def __init__(self, surrogates, mode: str):
        super().__init__(surrogates, kernel="numpy")
        self.mode = mode
        self.anchor = True
        self.moves: list[np.ndarray] = []

    def _normalised(self, features: np.ndarray) -> np.ndarray:
        return (features - self._off[0][:, None]) / self._scale[0][:, None]

    def _jacobian(self, xn: np.ndarray) -> np.ndarray:
        """Jacobian of the coefficients in the normalised features, ``(6, 8, n)`` (closed form)."""
        xt = np.stack([m.x_train for m in self.surrogates.models])
        w2 = 2.0 * self._theta[:, None, :] * xt
        arg = (np.einsum("kid,dn->kin", w2, xn) - (self._theta @ (xn * xn))[:, None, :]
               - self._c2[:, :, None])
        terms = self._gamma[:, 0, :, None] * np.exp(arg)                    # (k, nt, n)
        y = terms.sum(axis=1)
        grad = (np.einsum("kin,kid->kdn", terms, w2)
                - 2.0 * self._theta[:, :, None] * xn[None] * y[:, None, :])
        return self._y_scale[:, :, None] * (grad + self._beta[:, 1:, None])

    def coefficients_rows(self, features: np.ndarray) -> np.ndarray:
        """Exact at the period's start, then held or linearised (``mode``)."""
        xn = self._normalised(features)
        if self.anchor:
            self._c0 = super().coefficients_rows(features)
            self._x0 = xn
            if self.mode == "linear":
                self._j0 = self._jacobian(xn)
            return self._c0
        self.moves.append(np.abs(xn - self._x0))
        if self.mode == "hold":
            return self._c0
        return self._c0 + np.einsum("kdn,dn->kn", self._j0, xn - self._x0)


class PeriodEmulator(Emulator):
    """RK4 over the period as the default, the aerodynamic model told which stage is first."""

    def integrate_period(self, x, u0, du, g0, dg, fraction, plant):
        """One RK4 step of the period, the first stage marked as the anchor."""
        h = fraction * self.settings.dt if np.any(fraction < 1.0) else self.settings.dt
        wk = fraction if np.any(fraction < 1.0) else 1.0
        ua, um, ub = u0, u0 + (0.5 * wk) * du, u0 + wk * du
        ga, gm, gb = g0, g0 + (0.5 * wk) * dg, g0 + wk * dg
        aero = self.aero
        aero.anchor = True
        k1 = _derivative(x, ua, ga, aero, plant)
        aero.anchor = False
        k2 = _derivative(x + (0.5 * h) * k1, um, gm, aero, plant)
        k3 = _derivative(x + (0.5 * h) * k2, um, gm, aero, plant)
        k4 = _derivative(x + h * k3, ub, gb, aero, plant)
        xs = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        xs[3:7] /= np.sqrt(np.sum(xs[3:7] * xs[3:7], axis=0))
        return xs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=8)
    p.add_argument("--gain-sets", type=int, default=4)
    args = p.parse_args(argv)
    gains = (np.repeat(GAINS[None], args.gain_sets, axis=0)
             * np.linspace(0.8, 1.0, args.gain_sets)[:, None])
    for name in ("baseline", "sobol0"):
        print(f"{name}: AVL surrogates and references ...")
        aero, geo, coeffs, refs = _hf_design(name)
        ctrl = CascadedController(coeffs, **trim_kwargs(aero))
        frame = Airframe.from_geometry(geo)
        ref = Emulator(KrigingAeroModel(aero.surrogates, kernel="numpy"), frame, ctrl,
                       Disturbances()).fly(refs, gains, args.samples)
        for mode in ("hold", "linear"):
            model = PeriodCoefficients(aero.surrogates, mode)
            res = PeriodEmulator(model, frame, ctrl, Disturbances()).fly(refs, gains,
                                                                         args.samples)
            both = ref.success & res.success
            thrust = np.abs(res.thrust_integral[both] / ref.thrust_integral[both] - 1.0)
            state = np.abs(res.state_error_integral[both] / ref.state_error_integral[both]
                           - 1.0)
            moves = np.concatenate(model.moves, axis=1)
            print(f"  {mode:>6}: {ref.success.size} flights, {int(ref.success.sum())} and "
                  f"{int(res.success.sum())} flew, same crash set: "
                  f"{bool(np.array_equal(ref.success, res.success))}; thrust integral "
                  f"differs by at most {thrust.max():.2%} (median {np.median(thrust):.3%}), "
                  f"state-error integral by at most {state.max():.1%}")
        q = np.quantile(moves, [0.5, 0.99, 1.0], axis=1)
        print("  move of each feature from the period's start to a later stage, all flights "
              "(normalised units; median, 99th percentile, max):")
        for k, label in enumerate(("vx", "vy", "vz", "sym", "anti", "p", "q", "r")):
            print(f"    {label:>4}: {q[0, k]:.3g} {q[1, k]:.3g} {q[2, k]:.3g}")
    print("goal: thrust integral within 0.1 % of the default path and the same crash set")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
