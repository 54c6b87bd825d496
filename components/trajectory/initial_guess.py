"""The OCP's initial guess: the pre-problem's cubic projected onto the B-spline basis.

End derivatives 0..3 are matched exactly, interior samples in the least-squares sense,
so the guess meets the boundary states.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np
import openmdao.api as om

from daimyo_mdao.components.trajectory.boundary_conditions import (
    sigma_casadi,
)
from daimyo_mdao.components.trajectory.bspline import N_BASIS, BSplineBasis
from daimyo_mdao.components.trajectory.missions import MissionSpec, get_mission

_N_PROJ = 41


@lru_cache(maxsize=None)
def _projection_matrix() -> np.ndarray:
    """Linear map from end derivatives (tau units) and interior samples to coefficients.

    Minimises the squared error at interior samples subject to matching derivatives
    0..3 at both ends exactly (KKT system).
    """
    tau_int = np.linspace(0.0, 1.0, _N_PROJ)[1:-1]
    b_int = BSplineBasis(tau_int).mats[0]
    ends = BSplineBasis(np.array([0.0, 1.0]))
    e = np.vstack([ends.mats[d][j] for j in range(2) for d in range(4)])  # (8, 13)
    kkt = np.block([[2 * b_int.T @ b_int, e.T], [e, np.zeros((8, 8))]])
    rhs = np.block([[2 * b_int.T, np.zeros((N_BASIS, 8))], [np.zeros((8, b_int.shape[0])),
                                                              np.eye(8)]])
    sol = np.linalg.solve(kkt, rhs)[:N_BASIS]  # (13, n_int + 8): [samples, ends]
    return sol


@lru_cache(maxsize=None)
def _guess_functions(mission: MissionSpec | str):
    mission = get_mission(mission)
    x = ca.SX.sym("x", len(mission.free))
    sig = sigma_casadi(mission)
    taus = np.linspace(0.0, 1.0, _N_PROJ)
    cols = [sig(x, float(tk)) for tk in taus]
    T = cols[0][19]

    def derivs(col, d):
        # layout of sigma_casadi: pos, vel, acc, jerk, snap (3 each), psi and 3 derivatives
        return ca.vertcat(col[3 * d], col[3 * d + 1], col[3 * d + 2], col[15 + d])

    samples = ca.horzcat(*[derivs(col, 0) for col in cols[1:-1]]).T  # (n_int, 4)
    end_rows = []
    for col in (cols[0], cols[-1]):
        for d in range(4):
            end_rows.append((derivs(col, d) * T**d).T)
    ends = ca.vertcat(*end_rows)  # (8, 4)
    proj = _projection_matrix()
    coeffs = ca.mtimes(ca.DM(proj), ca.vertcat(samples, ends))  # (13, 4)
    flat = ca.reshape(coeffs.T, -1, 1)
    return ca.Function("guess", [x], [flat, ca.jacobian(flat, x)], ["x"], ["coeffs", "jac"])


def initial_coefficients(mission: MissionSpec | str, free: np.ndarray) -> np.ndarray:
    """Projection of the pre-problem's cubic onto the B-spline basis, shape (13, 4)."""
    mission = get_mission(mission)
    flat, _ = _guess_functions(mission)(np.asarray(free, dtype=float))
    return np.asarray(flat).reshape(N_BASIS, 4)


class InitialGuessComp(om.ExplicitComponent):
    """B-spline coefficients of the pre-problem's cubic (initial guess of the OCP)."""

    def initialize(self):
        """Declare options."""
        self.options.declare("mission", types=MissionSpec, desc="Mission specification")

    def setup(self):
        """One input per free entry."""
        mission = self.options["mission"]
        for f in mission.free:
            self.add_input(f.name, val=f.initial, units=f.units, desc=f.desc)
        self.add_output("coeffs_free0", val=np.zeros((N_BASIS - 4, 4)),
                        desc="Initial interior B-spline coefficients x, y, z [m], psi [rad]")

    def setup_partials(self):
        """Dense partials (CasADi)."""
        self.declare_partials("coeffs_free0", [f.name for f in self.options["mission"].free])

    def _x(self, inputs):
        return np.array([float(inputs[f.name][0]) for f in self.options["mission"].free])

    def compute(self, inputs, outputs):
        """Project."""
        outputs["coeffs_free0"] = initial_coefficients(self.options["mission"],
                                                       self._x(inputs))[2:N_BASIS - 2]

    def compute_partials(self, inputs, partials):
        """Exact Jacobian of the linear projection of the cubic."""
        mission = self.options["mission"]
        _, jac = _guess_functions(mission)(self._x(inputs))
        jac = np.asarray(jac)[8:4 * (N_BASIS - 2)]
        for k, f in enumerate(mission.free):
            partials["coeffs_free0", f.name] = jac[:, k:k + 1]
