"""Flatness-based B-spline trajectory optimisation (paper Sec. Feedforward control design).

The flat output ``sigma(t) = (x, y, z, psi)`` is a clamped B-spline of degree 5
(sixth order) with 13 basis functions per flat output on uniformly spaced knots
over ``[0, T]``: 52 coefficients. The cost of Eq. (l_OCP),
``w1 |p''''|^2 + w2 |psi''|^2 + w3 (T1 + T2)`` with ``w1 = 1e-8``, ``w2 = 1e-6``,
``w3 = 1e-5`` (the paper prints "w_2" twice; the third weight is the thrust's), is
integrated with the trapezoidal rule on a uniform grid; the input limits are
imposed on the same grid and the boundary states (from the pre-problem,
:mod:`daimyo_mdao.components.boundary_conditions`) as equality constraints. The
initial guess is the pre-problem's cubic projected onto the basis (end derivatives
0..3 matched exactly, interior samples in the least-squares sense), so it meets the
boundary states.

Knots: 13 basis functions of degree 5 on a clamped knot vector need 7 interior
knots, i.e. 9 distinct knots (8 uniform intervals). The paper's "eight knots
equally spaced" is read as 8 knot intervals; the 13 basis functions and 52
coefficients it also states fix that reading.

Boundary states: the end positions, velocities, yaw and yaw rate are linear in the
coefficients and involve only the first and last two of each flat output, so
``SplineCoefficientsComp`` sets those 16 coefficients exactly from the boundary
states and the OCP's design variables are the 36 interior ones; the remaining,
nonlinear boundary conditions (roll, pitch and their rates at both ends, which
with the yaw rate are equivalent to the body rates) are equality constraints.
This removes 16 trivially linear equality constraints and a third of the
derivative columns.

OpenMDAO structure of one OCP (:func:`build_ocp_problem`): ``SplineCoefficientsComp``,
``FlatBSplineComp`` (coefficients to the flat output's derivatives; partials from the
basis matrices), ``FlatnessComp`` (flat maps of
:mod:`daimyo_mdao.components.flatness`; partials from CasADi), ``OCPCostComp`` and
``BoundaryDefectComp`` (analytic partials), driven by SLSQP (or IPOPT through
pyOptSparse when installed). :class:`MissionTrajectoryGroup` nests the pre-problem
and the OCP with :class:`daimyo_mdao.nesting.SubproblemComp` and evaluates the
reference trajectory on a fixed export grid of :data:`REF_NUM_NODES` nodes, fine
enough that integrating the low-fidelity model with the inputs interpolated
linearly between nodes reproduces the states to a few millimetres.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import openmdao.api as om
from scipy.interpolate import BSpline

from daimyo_mdao import mpi
from daimyo_mdao.components.boundary_conditions import (
    BC_NUM_NODES,
    BoundaryConditions,
    bc_subproblem_comp,
    build_bc_problem,
    default_driver,
    input_bounds,
    input_violation,
    sigma_casadi,
    solve_boundary_conditions,
)
from daimyo_mdao.components.flatness import (
    COEFF_NAMES,
    G,
    LFCoefficients,
    branch_for,
    evaluate_flat_map,
)
from daimyo_mdao.components.missions import MISSION_NAMES, MissionSpec, get_mission
from daimyo_mdao.nesting import SubproblemComp

#: B-spline degree (order 6).
DEGREE: int = 5
#: Basis functions per flat output.
N_BASIS: int = 13
#: Cost weights of Eq. (l_OCP): snap, yaw acceleration, thrust.
W_SNAP: float = 1e-8
W_YAW: float = 1e-6
W_THRUST: float = 1e-5
#: Nodes of the OCP's integration and constraint grid.
OCP_NUM_NODES: int = 41
#: Nodes of the exported reference trajectory (fixed for every mission).
REF_NUM_NODES: int = 801
#: Input-limit violation tolerated on the export grid, relative to the limit. The
#: limits are imposed on the OCP grid (as in the paper); between its nodes the
#: smooth inputs may overshoot slightly (measured at most 3.3e-4 of the limit).
EXPORT_TOLERANCE: float = 1e-2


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


# --------------------------------------------------------------------------------------
# OpenMDAO components of the OCP
# --------------------------------------------------------------------------------------

class _OCPComponent(om.ExplicitComponent):
    """Explicit component with an ``fd_partials`` switch (benchmark baseline only)."""

    def initialize(self):
        """Declare the common option."""
        self.options.declare("fd_partials", default=False, types=bool,
                             desc="Finite-difference partials instead of the analytic ones "
                                  "(only for the speed benchmark)")

    def _declare_fd(self) -> bool:
        if self.options["fd_partials"]:
            # benchmark baseline: the analytic partials replaced by forward differences
            self.declare_partials("*", "*", method="fd", step=1e-7)
            return True
        return False


def _block_rows_cols(n: int, wo: int, wi: int) -> tuple[np.ndarray, np.ndarray]:
    """Sparsity of a node-wise dense block (output width wo, input width wi)."""
    node = np.repeat(np.arange(n), wo * wi)
    r = np.tile(np.repeat(np.arange(wo), wi), n)
    k = np.tile(np.tile(np.arange(wi), wo), n)
    return node * wo + r, node * wi + k


def _trapz_weights(n: int) -> np.ndarray:
    w = np.full(n, 1.0 / (n - 1))
    w[0] = w[-1] = 0.5 / (n - 1)
    return w


def _flat_index(n_nodes: int, d: int, node: np.ndarray | int, k: np.ndarray | int):
    """Flat index of ``flat_derivs[d, node, k]`` (shape (5, N, 4), C order)."""
    return (d * n_nodes + np.asarray(node)) * 4 + np.asarray(k)


class FlatBSplineComp(_OCPComponent):
    """B-spline coefficients to the flat output and its time derivatives on a grid.

    Output ``flat_derivs`` has shape (5, N, 4): ``flat_derivs[d, n, k]`` is the
    ``d``-th time derivative (0..4) of flat output ``k`` (x, y, z [m], psi [rad]) at
    node ``n`` (SI units of each derivative). One stacked output keeps the number
    of sub-Jacobians, and so the cost of OpenMDAO's total derivatives, small.
    """

    def initialize(self):
        """Declare options."""
        super().initialize()
        self.options.declare("num_nodes", types=int, desc="Grid nodes (uniform in [0, T])")

    def setup(self):
        """Declare inputs and outputs."""
        n = self.options["num_nodes"]
        self._basis = BSplineBasis(np.linspace(0.0, 1.0, n))
        self.add_input("coeffs", val=np.zeros((N_BASIS, 4)),
                       desc="B-spline coefficients of x, y, z [m] and psi [rad]")
        self.add_input("T", val=1.0, units="s", desc="Mission duration")
        self.add_output("flat_derivs", val=np.zeros((5, n, 4)),
                        desc="d-th time derivative (d = 0..4) of x, y, z [m/s^d], psi [rad/s^d]")

    def setup_partials(self):
        """Sparse partials: the basis matrices (scaled by T) and the T derivative."""
        if self._declare_fd():
            return
        n = self.options["num_nodes"]
        dd, nn, ii, kk = np.meshgrid(np.arange(5), np.arange(n), np.arange(N_BASIS),
                                     np.arange(4), indexing="ij")
        self._rows = _flat_index(n, dd, nn, kk).ravel()
        cols = (ii * 4 + kk).ravel()
        self._bval = np.stack([m for m in self._basis.mats])[dd.ravel(), nn.ravel(), ii.ravel()]
        self._dpow = dd.ravel()
        self.declare_partials("flat_derivs", "coeffs", rows=self._rows, cols=cols)
        self.declare_partials("flat_derivs", "T", rows=np.arange(5 * n * 4),
                              cols=np.zeros(5 * n * 4, int))
        self._order = np.repeat(np.arange(5), n * 4)

    def _derivs(self, inputs) -> np.ndarray:
        return np.stack(self._basis.evaluate(inputs["coeffs"], float(inputs["T"][0])))

    def compute(self, inputs, outputs):
        """Evaluate the spline and its derivatives."""
        outputs["flat_derivs"] = self._derivs(inputs)

    def compute_partials(self, inputs, partials):
        """Basis matrices over ``T^d`` and ``d/dT = -d / T * value``."""
        if self.options["fd_partials"]:
            return
        T = float(inputs["T"][0])
        partials["flat_derivs", "coeffs"] = self._bval / T**self._dpow
        partials["flat_derivs", "T"] = -self._order / T * self._derivs(inputs).ravel()


#: Rows of the flat-map output used by :class:`FlatnessComp`.
_FLAT_OUT = {"q": [0, 1, 2], "q_dot": [22, 20, 21], "omega": [3, 4, 5],
             "omega_dot": [6, 7, 8], "u": [9, 10, 11, 12]}
#: (derivative order, flat output) of each entry of the flat-map input ``z``.
_Z_SOURCE = [(1, 0), (1, 1), (1, 2), (2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2),
             (4, 0), (4, 1), (4, 2), (0, 3), (1, 3), (2, 3)]


def _z_from_derivs(derivs: np.ndarray) -> np.ndarray:
    """Flat-map inputs (N, 15) from ``flat_derivs`` (5, N, 4)."""
    return np.stack([derivs[d, :, k] for d, k in _Z_SOURCE], axis=1)


class FlatnessComp(_OCPComponent):
    """Flat maps on a grid: attitude, body rates, their derivative and the inputs.

    The roll is the continuous branch along the grid (wings level at the first
    node); the pitch is unwrapped. Partials are the exact CasADi Jacobians,
    node-wise blocks.
    """

    def initialize(self):
        """Declare options."""
        super().initialize()
        self.options.declare("num_nodes", types=int, desc="Grid nodes")

    def setup(self):
        """Declare inputs and outputs."""
        n = self.options["num_nodes"]
        self.add_input("flat_derivs", val=np.zeros((5, n, 4)),
                       desc="Flat output and its time derivatives (see FlatBSplineComp)")
        self.add_input("c", val=LFCoefficients.from_paper().to_array(),
                       desc="Low-fidelity coefficients " + " ".join(COEFF_NAMES) + " (SI)")
        self.add_output("q", val=np.zeros((n, 3)), units="rad", desc="Attitude (psi, phi, theta)")
        self.add_output("q_dot", val=np.zeros((n, 3)), units="rad/s",
                        desc="Attitude rates (psi_dot, phi_dot, theta_dot)")
        self.add_output("omega", val=np.zeros((n, 3)), units="rad/s", desc="Body rates (local)")
        self.add_output("omega_dot", val=np.zeros((n, 3)), units="rad/s**2",
                        desc="Body angular acceleration (local)")
        self.add_output("u", val=np.zeros((n, 4)), desc="Inputs T1 T2 [N] delta1 delta2 [rad]")

    def setup_partials(self):
        """Node-wise blocks: each output row depends on the 15 z entries of its node."""
        if self._declare_fd():
            return
        n = self.options["num_nodes"]
        for o, so in _FLAT_OUT.items():
            wo = len(so)
            rows, zc = _block_rows_cols(n, wo, 15)
            node = zc // 15
            d = np.array([s[0] for s in _Z_SOURCE])[zc % 15]
            k = np.array([s[1] for s in _Z_SOURCE])[zc % 15]
            self.declare_partials(o, "flat_derivs", rows=rows, cols=_flat_index(n, d, node, k))
            self.declare_partials(o, "c")

    def _evaluate(self, inputs, with_jac: bool):
        c = np.asarray(inputs["c"], dtype=float)
        z = _z_from_derivs(inputs["flat_derivs"])
        f = c[0] * (z[:, 3:6] + np.array([0.0, 0.0, G]))
        phi_c, branch = branch_for(f, z[:, 12])
        res = evaluate_flat_map(z, c, branch, with_jac=with_jac)
        out = res[0] if with_jac else res
        q = out[:, 0:3].copy()
        q[:, 1] += 2.0 * np.pi * np.round((phi_c - q[:, 1]) / (2.0 * np.pi))
        q[:, 2] = np.unwrap(q[:, 2])
        return out, q, res

    def compute(self, inputs, outputs):
        """Evaluate the flat maps."""
        out, q, _ = self._evaluate(inputs, with_jac=False)
        outputs["q"] = q
        outputs["q_dot"] = out[:, _FLAT_OUT["q_dot"]]
        outputs["omega"] = out[:, 3:6]
        outputs["omega_dot"] = out[:, 6:9]
        outputs["u"] = out[:, 9:13]

    def compute_partials(self, inputs, partials):
        """Exact CasADi Jacobians."""
        if self.options["fd_partials"]:
            return
        _, _, (out, jac, jac_c) = self._evaluate(inputs, with_jac=True)
        for o, so in _FLAT_OUT.items():
            partials[o, "flat_derivs"] = jac[:, so, :].ravel()
            partials[o, "c"] = jac_c[:, so, :].reshape(-1, jac_c.shape[2])


class OCPCostComp(_OCPComponent):
    """Objective of Eq. (l_OCP) and the thrust integral (trapezoidal rule)."""

    def initialize(self):
        """Declare options."""
        super().initialize()
        self.options.declare("num_nodes", types=int, desc="Grid nodes")
        self.options.declare("weights", default=(W_SNAP, W_YAW, W_THRUST), types=tuple,
                             desc="(w1, w2, w3) of snap, yaw acceleration and thrust")

    def setup(self):
        """Declare inputs and outputs."""
        n = self.options["num_nodes"]
        self.add_input("flat_derivs", val=np.zeros((5, n, 4)),
                       desc="Flat output and its time derivatives (see FlatBSplineComp)")
        self.add_input("u", val=np.zeros((n, 4)), desc="Inputs T1 T2 [N] delta1 delta2 [rad]")
        self.add_input("T", val=1.0, units="s", desc="Mission duration")
        self.add_output("objective", val=0.0, desc="int l_OCP dt (paper weights, SI)")
        self.add_output("thrust_integral", val=0.0, units="N*s", desc="int (T1 + T2) dt")
        self._w = _trapz_weights(n)

    def setup_partials(self):
        """Snap of x, y, z and yaw acceleration; thrust only through T1 and T2."""
        if self._declare_fd():
            return
        n = self.options["num_nodes"]
        nodes = np.arange(n)
        self._snap_cols = np.concatenate([_flat_index(n, 4, nodes, k) for k in range(3)])
        self._yaw_cols = _flat_index(n, 2, nodes, 3)
        cols = np.concatenate([self._snap_cols, self._yaw_cols])
        self.declare_partials("objective", "flat_derivs", rows=np.zeros(cols.size, int),
                              cols=cols)
        self.declare_partials("objective", "T")
        ucols = np.column_stack([4 * nodes, 4 * nodes + 1]).ravel()
        self.declare_partials(["objective", "thrust_integral"], "u", rows=np.zeros(2 * n, int),
                              cols=ucols)
        self.declare_partials("thrust_integral", "T")

    def _terms(self, inputs):
        w1, w2, w3 = self.options["weights"]
        d = inputs["flat_derivs"]
        snap, psidd, u = d[4, :, :3], d[2, :, 3], inputs["u"]
        thrust = u[:, 0] + u[:, 1]
        rate = w1 * np.sum(snap**2, axis=1) + w2 * psidd**2 + w3 * thrust
        return snap, psidd, thrust, rate

    def compute(self, inputs, outputs):
        """Integrate."""
        T = float(inputs["T"][0])
        _, _, thrust, rate = self._terms(inputs)
        outputs["objective"] = T * self._w @ rate
        outputs["thrust_integral"] = T * self._w @ thrust

    def compute_partials(self, inputs, partials):
        """Analytic partials."""
        if self.options["fd_partials"]:
            return
        w1, w2, w3 = self.options["weights"]
        T = float(inputs["T"][0])
        snap, psidd, thrust, rate = self._terms(inputs)
        wt = T * self._w
        partials["objective", "flat_derivs"] = np.concatenate(
            [(2.0 * w1 * wt[:, None] * snap).T.ravel(), 2.0 * w2 * wt * psidd])
        partials["objective", "T"] = self._w @ rate
        partials["objective", "u"] = np.repeat(w3 * wt, 2)
        partials["thrust_integral", "u"] = np.repeat(wt, 2)
        partials["thrust_integral", "T"] = self._w @ thrust


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


@lru_cache(maxsize=None)
def _attitude_targets():
    """CasADi: ``xi`` (12) to ``(phi, theta, phi_dot, theta_dot, psi_dot)`` and Jacobian."""
    xi = ca.SX.sym("xi", 12)
    phi, theta = xi[4], xi[5]
    w = xi[9:12]
    psi_dot = (ca.cos(theta) * w[2] - ca.sin(theta) * w[0]) / ca.cos(phi)
    phi_dot = ca.cos(theta) * w[0] + ca.sin(theta) * w[2]
    theta_dot = w[1] - ca.sin(phi) * psi_dot
    out = ca.vertcat(phi, theta, phi_dot, theta_dot, psi_dot)
    return ca.Function("attitude_targets", [xi], [out, ca.jacobian(out, xi)])


def attitude_targets(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(phi, theta, phi_dot, theta_dot, psi_dot)`` of a state and its Jacobian (5, 12)."""
    out, jac = _attitude_targets()(np.asarray(xi, dtype=float))
    return np.asarray(out).ravel(), np.asarray(jac)


class SplineCoefficientsComp(_OCPComponent):
    """Full B-spline coefficients from the free (interior) ones and the boundary states.

    A clamped spline's value and first derivative at each end involve only its
    first (last) two coefficients, so the end positions, velocities, yaw and yaw
    rates of the boundary states fix coefficients 0, 1, 11, 12 of each flat output
    exactly (the linear part of the boundary conditions is eliminated); the yaw rate
    follows from the attitude and body rates of the state. The 9 interior
    coefficients per flat output are the OCP's design variables.
    """

    def setup(self):
        """Declare inputs and outputs."""
        self.add_input("coeffs_free", val=np.zeros((N_BASIS - 4, 4)),
                       desc="Interior B-spline coefficients x, y, z [m], psi [rad]")
        self.add_input("T", val=1.0, units="s", desc="Mission duration")
        self.add_input("xi_in", val=np.zeros(12), desc="Required initial state (SI)")
        self.add_input("xi_out", val=np.zeros(12), desc="Required final state (SI)")
        self.add_output("coeffs", val=np.zeros((N_BASIS, 4)),
                        desc="B-spline coefficients x, y, z [m], psi [rad]")
        ends = BSplineBasis(np.array([0.0, 1.0]))
        # value and tau-derivative at each end from coefficients (0, 1) resp. (11, 12)
        self._e_in = np.array([[ends.mats[0][0, 0], ends.mats[0][0, 1]],
                               [ends.mats[1][0, 0], ends.mats[1][0, 1]]])
        self._e_out = np.array([[ends.mats[0][1, 11], ends.mats[0][1, 12]],
                                [ends.mats[1][1, 11], ends.mats[1][1, 12]]])
        self._inv_in = np.linalg.inv(self._e_in)
        self._inv_out = np.linalg.inv(self._e_out)

    def setup_partials(self):
        """Identity for the interior, analytic for the ends."""
        if self._declare_fd():
            return
        rows = (np.arange(2, N_BASIS - 2)[:, None] * 4 + np.arange(4)).ravel()
        self.declare_partials("coeffs", "coeffs_free", rows=rows, cols=np.arange(rows.size),
                              val=1.0)
        self.declare_partials("coeffs", ["T", "xi_in", "xi_out"])

    def _ends(self, xi: np.ndarray, T: float, inv: np.ndarray):
        """Two end coefficients per flat output and their partials (T, xi)."""
        tg, tg_jac = attitude_targets(xi)
        val = np.concatenate([xi[0:3], [xi[3]]])  # x, y, z, psi
        der = np.concatenate([xi[6:9], [tg[4]]]) * T  # tau-derivatives
        coef = inv @ np.vstack([val, der])  # (2, 4)
        d_val = np.zeros((4, 12))
        d_val[[0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
        d_der = np.zeros((4, 12))
        d_der[[0, 1, 2], [6, 7, 8]] = T
        d_der[3] = T * tg_jac[4]
        d_dxi = np.einsum("ab,bkj->akj", inv, np.stack([d_val, d_der]))  # (2, 4, 12)
        d_dT = np.outer(inv[:, 1], np.concatenate([xi[6:9], [tg[4]]]))  # (2, 4)
        return coef, d_dxi, d_dT

    def compute(self, inputs, outputs):
        """Assemble."""
        T = float(inputs["T"][0])
        c = np.zeros((N_BASIS, 4))
        c[2:N_BASIS - 2] = inputs["coeffs_free"]
        c[0:2] = self._ends(inputs["xi_in"], T, self._inv_in)[0]
        c[N_BASIS - 2:] = self._ends(inputs["xi_out"], T, self._inv_out)[0]
        outputs["coeffs"] = c

    def compute_partials(self, inputs, partials):
        """Analytic partials of the end coefficients."""
        if self.options["fd_partials"]:
            return
        T = float(inputs["T"][0])
        d_t = np.zeros((N_BASIS, 4))
        for name, sl, inv in (("xi_in", slice(0, 2), self._inv_in),
                              ("xi_out", slice(N_BASIS - 2, N_BASIS), self._inv_out)):
            _, d_dxi, d_dT = self._ends(inputs[name], T, inv)
            full = np.zeros((N_BASIS, 4, 12))
            full[sl] = d_dxi
            partials["coeffs", name] = full.reshape(N_BASIS * 4, 12)
            d_t[sl] = d_dT
        partials["coeffs", "T"] = d_t.reshape(-1, 1)


class BoundaryDefectComp(_OCPComponent):
    """Attitude boundary defects: ``(phi, theta, phi_dot, theta_dot)`` at both ends.

    Positions, velocities, yaw and yaw rate of the boundary states are met exactly
    by :class:`SplineCoefficientsComp`; with them, the end attitude and attitude
    rates are equivalent to the end attitude and body rates of ``xi`` (``omega =
    M(q) q_dot``). Angle defects are wrapped to ``[-pi, pi)``.
    """

    def initialize(self):
        """Declare options."""
        super().initialize()
        self.options.declare("num_nodes", types=int, desc="Grid nodes")

    def setup(self):
        """Declare inputs and outputs."""
        n = self.options["num_nodes"]
        self.add_input("q", val=np.zeros((n, 3)), units="rad", desc="Attitude")
        self.add_input("q_dot", val=np.zeros((n, 3)), units="rad/s", desc="Attitude rates")
        self.add_input("xi_in", val=np.zeros(12), desc="Required initial state (SI)")
        self.add_input("xi_out", val=np.zeros(12), desc="Required final state (SI)")
        self.add_output("defect_in", val=np.zeros(4),
                        desc="(phi, theta, phi_dot, theta_dot)(0) minus target (SI)")
        self.add_output("defect_out", val=np.zeros(4),
                        desc="(phi, theta, phi_dot, theta_dot)(T) minus target (SI)")

    def setup_partials(self):
        """Constant selections and the targets' Jacobian."""
        if self._declare_fd():
            return
        n = self.options["num_nodes"]
        for out, node, tgt in (("defect_in", 0, "xi_in"), ("defect_out", n - 1, "xi_out")):
            self.declare_partials(out, "q", rows=[0, 1], cols=3 * node + np.array([1, 2]),
                                  val=1.0)
            self.declare_partials(out, "q_dot", rows=[2, 3], cols=3 * node + np.array([1, 2]),
                                  val=1.0)
            self.declare_partials(out, tgt)

    def compute(self, inputs, outputs):
        """Differences of the end attitudes and rates."""
        for out, node, tgt in (("defect_in", 0, "xi_in"), ("defect_out", -1, "xi_out")):
            target, _ = attitude_targets(inputs[tgt])
            val = np.concatenate([inputs["q"][node, 1:3], inputs["q_dot"][node, 1:3]])
            dif = val - target[:4]
            dif[0:2] = wrap_angle(dif[0:2])
            outputs[out] = dif

    def compute_partials(self, inputs, partials):
        """Minus the targets' Jacobian."""
        if self.options["fd_partials"]:
            return
        for out, tgt in (("defect_in", "xi_in"), ("defect_out", "xi_out")):
            partials[out, tgt] = -attitude_targets(inputs[tgt])[1][:4]


class StateAssemblyComp(om.ExplicitComponent):
    """Stack ``xi = (p, q, v, omega)``, the acceleration and the time nodes on a grid."""

    def initialize(self):
        """Declare options."""
        self.options.declare("num_nodes", types=int, desc="Grid nodes")

    def setup(self):
        """Declare inputs and outputs."""
        n = self.options["num_nodes"]
        self.add_input("T", val=1.0, units="s", desc="Mission duration")
        self.add_input("flat_derivs", val=np.zeros((5, n, 4)),
                       desc="Flat output and its time derivatives (see FlatBSplineComp)")
        self.add_input("q", val=np.zeros((n, 3)), units="rad", desc="Attitude")
        self.add_input("omega", val=np.zeros((n, 3)), units="rad/s", desc="Body rates")
        self.add_output("t", val=np.zeros(n), units="s", desc="Time nodes")
        self.add_output("xi", val=np.zeros((n, 12)), desc="State (p, q, v, omega) SI")
        self.add_output("acc", val=np.zeros((n, 3)), units="m/s**2",
                        desc="Acceleration (global)")
        self._tau = np.linspace(0.0, 1.0, n)

    def setup_partials(self):
        """Constant selections."""
        n = self.options["num_nodes"]
        nodes = np.arange(n)
        self.declare_partials("t", "T", rows=nodes, cols=np.zeros(n, int), val=self._tau)
        r = (nodes[:, None] * 12 + np.arange(3)).ravel()
        kk = np.tile(np.arange(3), n)
        nn = np.repeat(nodes, 3)
        self.declare_partials("xi", "flat_derivs", rows=np.concatenate([r, r + 6]),
                              cols=np.concatenate([_flat_index(n, 0, nn, kk),
                                                   _flat_index(n, 1, nn, kk)]), val=1.0)
        self.declare_partials("xi", "q", rows=r + 3, cols=np.arange(3 * n), val=1.0)
        self.declare_partials("xi", "omega", rows=r + 9, cols=np.arange(3 * n), val=1.0)
        self.declare_partials("acc", "flat_derivs", rows=np.arange(3 * n),
                              cols=_flat_index(n, 2, nn, kk), val=1.0)

    def compute(self, inputs, outputs):
        """Stack."""
        d = inputs["flat_derivs"]
        outputs["t"] = self._tau * inputs["T"][0]
        outputs["xi"] = np.concatenate([d[0, :, :3], inputs["q"], d[1, :, :3], inputs["omega"]],
                                       axis=1)
        outputs["acc"] = d[2, :, :3]


class FlatTrajectoryGroup(om.Group):
    """B-spline plus flat maps on a grid: coefficients to ``sigma``-derivatives, ``q``, ``u``."""

    def initialize(self):
        """Declare options."""
        self.options.declare("num_nodes", types=int, desc="Grid nodes")
        self.options.declare("fd_partials", default=False, types=bool,
                             desc="Finite-difference partials (benchmark baseline only)")

    def setup(self):
        """Add the spline and flatness components."""
        n = self.options["num_nodes"]
        fd = self.options["fd_partials"]
        self.add_subsystem("spline", FlatBSplineComp(num_nodes=n, fd_partials=fd),
                           promotes=["*"])
        self.add_subsystem("flat", FlatnessComp(num_nodes=n, fd_partials=fd), promotes=["*"])


# --------------------------------------------------------------------------------------
# Initial guess: the pre-problem's cubic projected onto the basis
# --------------------------------------------------------------------------------------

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
def _guess_functions(mission_name: str):
    mission = get_mission(mission_name)
    x = ca.SX.sym("x", len(mission.free))
    sig = sigma_casadi(mission.name)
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
    flat, _ = _guess_functions(mission.name)(np.asarray(free, dtype=float))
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
        _, jac = _guess_functions(mission.name)(self._x(inputs))
        jac = np.asarray(jac)[8:4 * (N_BASIS - 2)]
        for k, f in enumerate(mission.free):
            partials["coeffs_free0", f.name] = jac[:, k:k + 1]


# --------------------------------------------------------------------------------------
# The OCP problem, the reference trajectory and the nested mission group
# --------------------------------------------------------------------------------------

def build_ocp_problem(
    num_nodes: int = OCP_NUM_NODES,
    optimizer: str | None = None,
    derivatives: str = "analytic",
    maxiter: int = 200,
    tol: float = 1e-5,
    coeff_ref: tuple[float, float, float, float] = (10.0, 10.0, 10.0, 1.0),
    objective_ref: float = 100.0 * W_THRUST,
    defect_ref: float = 0.01,
) -> om.Problem:
    """Un-setup B-spline OCP (any mission: T, boundary states and guess are inputs).

    Parameters
    ----------
    num_nodes : int
        Nodes of the integration and constraint grid.
    optimizer : str, optional
        Passed to :func:`~daimyo_mdao.components.boundary_conditions.default_driver`.
    derivatives : str
        ``"analytic"`` (default); ``"fd-partials"``: every component's analytic partials
        replaced by forward differences; ``"fd"``: forward-difference total derivatives
        of the whole model (the last two are benchmark baselines only).
    maxiter, tol : int, float
        Driver settings. With the default scaling the objective is about
        ``thrust_integral / 100``, so ``tol = 1e-5`` stops at a relative change of about
        ``1e-5..1e-4`` of the thrust integral (measured: within 0.07 % of the objective
        at ``tol = 3e-6``, at a fraction of the iterations).
    coeff_ref, objective_ref, defect_ref : float
        Scaling references of the coefficients (per flat output), the objective and
        the boundary defects.

    Returns
    -------
    om.Problem
        Inputs to set: ``T``, ``c``, ``xi_in``, ``xi_out`` and the initial
        ``coeffs_free`` (interior coefficients, rows 2..10 of the full (13, 4) array).
    """
    n = num_nodes
    prob = om.Problem(comm=mpi.self_comm(), reports=False)
    model = prob.model
    ivc = om.IndepVarComp()
    ivc.add_output("coeffs_free", val=np.zeros((N_BASIS - 4, 4)),
                   desc="Interior B-spline coefficients x, y, z [m], psi [rad]")
    ivc.add_output("T", val=1.0, units="s", desc="Mission duration")
    ivc.add_output("c", val=LFCoefficients.from_paper().to_array(),
                   desc="Low-fidelity coefficients (SI)")
    ivc.add_output("xi_in", val=np.zeros(12), desc="Required initial state (SI)")
    ivc.add_output("xi_out", val=np.zeros(12), desc="Required final state (SI)")
    model.add_subsystem("ivc", ivc, promotes=["*"])
    if derivatives not in ("analytic", "fd", "fd-partials"):
        raise ValueError(f"derivatives must be analytic, fd or fd-partials, got {derivatives!r}")
    fd = derivatives == "fd-partials"
    model.add_subsystem("ends", SplineCoefficientsComp(fd_partials=fd), promotes=["*"])
    model.add_subsystem("traj", FlatTrajectoryGroup(num_nodes=n, fd_partials=fd),
                        promotes=["*"])
    model.add_subsystem("cost", OCPCostComp(num_nodes=n, fd_partials=fd), promotes=["*"])
    model.add_subsystem("bnd", BoundaryDefectComp(num_nodes=n, fd_partials=fd), promotes=["*"])
    model.add_design_var("coeffs_free", ref=np.tile(coeff_ref, (N_BASIS - 4, 1)))
    model.add_objective("objective", ref=objective_ref)
    lower, upper, ref = input_bounds(n)
    model.add_constraint("u", lower=lower, upper=upper, ref=ref)
    model.add_constraint("defect_in", equals=0.0, ref=defect_ref)
    model.add_constraint("defect_out", equals=0.0, ref=defect_ref)
    if derivatives == "fd":
        # benchmark baseline: finite-difference totals instead of the analytic partials
        model.approx_totals(method="fd", step=1e-7)
    prob.driver = default_driver(maxiter=maxiter, tol=tol, optimizer=optimizer)
    return prob


def _ocp_check(prob: om.Problem) -> None:
    viol = input_violation(prob.get_val("u"), scaled=True)
    defect = max(np.abs(prob.get_val("defect_in")).max(), np.abs(prob.get_val("defect_out")).max())
    if viol > 1e-4 or defect > 1e-5:
        raise om.AnalysisError(
            f"trajectory OCP infeasible (input violation {viol:.3g}, boundary defect {defect:.3g})"
        )


def ocp_subproblem_comp(num_nodes: int = OCP_NUM_NODES, optimizer: str | None = None
                        ) -> SubproblemComp:
    """Return the OCP as a nested subproblem: inputs ``T c xi_in xi_out coeffs_free0``."""
    return SubproblemComp(
        problem_factory=lambda: build_ocp_problem(num_nodes, optimizer=optimizer),
        inputs={"T": "T", "c": "c", "xi_in": "xi_in", "xi_out": "xi_out",
                "coeffs_free0": "coeffs_free"},
        outputs={"coeffs": "coeffs", "objective": "objective",
                 "ocp_thrust_integral": "thrust_integral"},
        check=_ocp_check,
    )


class ReferenceComp(om.ExplicitComponent):
    """Thrust integral of the reference on the export grid and the feasibility flag."""

    def initialize(self):
        """Declare options."""
        self.options.declare("num_nodes", types=int, desc="Export grid nodes")

    def setup(self):
        """Declare inputs and outputs."""
        n = self.options["num_nodes"]
        self.add_input("u", val=np.zeros((n, 4)), desc="Inputs on the export grid")
        self.add_input("T", val=1.0, units="s", desc="Mission duration")
        self.add_output("thrust_integral", val=0.0, units="N*s",
                        desc="int (T1 + T2) dt on the export grid")
        self.add_output("feasible", val=1.0, desc="1 if the inputs respect the limits, else 0")
        self._w = _trapz_weights(n)

    def setup_partials(self):
        """Analytic partials (the flag is piecewise constant: zero partials)."""
        n = self.options["num_nodes"]
        cols = np.column_stack([4 * np.arange(n), 4 * np.arange(n) + 1]).ravel()
        self.declare_partials("thrust_integral", "u", rows=np.zeros(2 * n, int), cols=cols)
        self.declare_partials("thrust_integral", "T")

    def compute(self, inputs, outputs):
        """Integrate and check the limits."""
        u = inputs["u"]
        outputs["thrust_integral"] = inputs["T"][0] * self._w @ (u[:, 0] + u[:, 1])
        ok = input_violation(u, scaled=True) <= EXPORT_TOLERANCE
        outputs["feasible"] = 1.0 if ok else 0.0

    def compute_partials(self, inputs, partials):
        """Analytic partials."""
        u = inputs["u"]
        partials["thrust_integral", "u"] = np.repeat(inputs["T"][0] * self._w, 2)
        partials["thrust_integral", "T"] = self._w @ (u[:, 0] + u[:, 1])


class MissionBCGroup(om.Group):
    """One mission's boundary-condition pre-problem (nested) and the OCP's initial guess.

    Input ``c``; outputs ``T``, ``xi_in``, ``xi_out``, ``bc_thrust_integral``, the
    chosen free entries ``free_<name>`` and ``coeffs_free0`` (the cubic projected
    onto the B-spline basis).
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("mission", types=(MissionSpec, str), desc="Mission (spec or name)")
        self.options.declare("bc_nodes", default=BC_NUM_NODES, types=int,
                             desc="Pre-problem grid")
        self.options.declare("optimizer", default=None, allow_none=True,
                             desc="Inner optimizer (None: IPOPT if available, else SLSQP)")

    def setup(self):
        """Pre-problem (nested) then the cubic projected onto the B-spline basis."""
        mission = get_mission(self.options["mission"])
        free = [f.name for f in mission.free if f.name != "T"]
        self.add_subsystem(
            "pre", bc_subproblem_comp(mission, self.options["bc_nodes"], self.options["optimizer"]),
            promotes_inputs=["c"],
            promotes_outputs=["T", "xi_in", "xi_out", "bc_thrust_integral"]
            + [f"free_{n}" for n in free],
        )
        self.add_subsystem(
            "guess", InitialGuessComp(mission=mission),
            promotes_inputs=["T"] + [(n, f"free_{n}") for n in free],
            promotes_outputs=["coeffs_free0"],
        )


class MissionOCPGroup(om.Group):
    """One mission's B-spline flat OCP (nested) and its reference on the export grid.

    Inputs ``T``, ``c``, ``xi_in``, ``xi_out``, ``coeffs_free0``; outputs ``coeffs``,
    ``objective``, ``ocp_thrust_integral``, ``thrust_integral``, ``feasible`` and the
    reference ``t`` (N,), ``xi`` (N, 12), ``u`` (N, 4), ``acc`` (N, 3),
    ``omega_dot`` (N, 3) on ``ref_nodes`` nodes.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("ocp_nodes", default=OCP_NUM_NODES, types=int, desc="OCP grid")
        self.options.declare("ref_nodes", default=REF_NUM_NODES, types=int,
                             desc="Export grid of the reference trajectory")
        self.options.declare("optimizer", default=None, allow_none=True,
                             desc="Inner optimizer (None: IPOPT if available, else SLSQP)")

    def setup(self):
        """OCP subproblem, flat maps on the export grid, thrust integral."""
        self.add_subsystem(
            "solve", ocp_subproblem_comp(self.options["ocp_nodes"], self.options["optimizer"]),
            promotes_inputs=["T", "c", "xi_in", "xi_out", "coeffs_free0"],
            promotes_outputs=["coeffs", "objective", "ocp_thrust_integral"],
        )
        n = self.options["ref_nodes"]
        self.add_subsystem("ref", FlatTrajectoryGroup(num_nodes=n),
                           promotes_inputs=["coeffs", "T", "c"],
                           promotes_outputs=["q", "omega", "omega_dot", "u", "flat_derivs"])
        self.add_subsystem("state", StateAssemblyComp(num_nodes=n),
                           promotes_inputs=["T", "q", "omega", "flat_derivs"],
                           promotes_outputs=["t", "xi", "acc"])
        self.add_subsystem("integral", ReferenceComp(num_nodes=n),
                           promotes_inputs=["u", "T"],
                           promotes_outputs=["thrust_integral", "feasible"])


class MissionTrajectoryGroup(om.Group):
    """One mission: :class:`MissionBCGroup` then :class:`MissionOCPGroup`, all promoted.

    Inputs: ``c`` (low-fidelity coefficients). Outputs (promoted): ``T``, ``xi_in``,
    ``xi_out``, ``coeffs``, ``objective``, ``thrust_integral``, ``feasible`` and the
    reference ``t`` (N,), ``xi`` (N, 12), ``u`` (N, 4), ``acc`` (N, 3),
    ``omega_dot`` (N, 3) on the fixed export grid of ``ref_nodes`` nodes.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("mission", types=MissionSpec, desc="Mission specification")
        self.options.declare("bc_nodes", default=BC_NUM_NODES, types=int,
                             desc="Pre-problem grid")
        self.options.declare("ocp_nodes", default=OCP_NUM_NODES, types=int, desc="OCP grid")
        self.options.declare("ref_nodes", default=REF_NUM_NODES, types=int,
                             desc="Export grid of the reference trajectory")
        self.options.declare("optimizer", default=None, allow_none=True,
                             desc="Inner optimizer (None: IPOPT if available, else SLSQP)")

    def setup(self):
        """Wire the two stages."""
        opt = self.options["optimizer"]
        self.add_subsystem("bc", MissionBCGroup(mission=self.options["mission"],
                                                bc_nodes=self.options["bc_nodes"],
                                                optimizer=opt), promotes=["*"])
        self.add_subsystem("ocp", MissionOCPGroup(ocp_nodes=self.options["ocp_nodes"],
                                                  ref_nodes=self.options["ref_nodes"],
                                                  optimizer=opt), promotes=["*"])


class TrajectoryGroup(om.Group):
    """The four missions for one design (outer model block); input ``c``."""

    def initialize(self):
        """Declare options."""
        self.options.declare("missions", default=MISSION_NAMES, types=tuple,
                             desc="Mission names")
        self.options.declare("ref_nodes", default=REF_NUM_NODES, types=int,
                             desc="Export grid nodes")
        self.options.declare("optimizer", default=None, allow_none=True, desc="Inner optimizer")

    def setup(self):
        """One :class:`MissionTrajectoryGroup` per mission, all fed by ``c``."""
        for name in self.options["missions"]:
            self.add_subsystem(
                name,
                MissionTrajectoryGroup(mission=get_mission(name),
                                       ref_nodes=self.options["ref_nodes"],
                                       optimizer=self.options["optimizer"]),
                promotes_inputs=["c"],
            )


# --------------------------------------------------------------------------------------
# Plain-Python entry point
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ReferenceTrajectory:
    """Reference (feedforward) trajectory of one mission on a fixed node grid.

    Attributes
    ----------
    mission : str
        Mission name.
    t : ndarray, shape (N,)
        Time nodes [s], uniform on ``[0, T]``.
    xi : ndarray, shape (N, 12)
        State ``(p, q, v_global, omega_local)`` (SI, rad); roll and pitch continuous.
    u : ndarray, shape (N, 4)
        Input ``(T1, T2, delta1, delta2)`` [N, N, rad, rad].
    acc : ndarray, shape (N, 3)
        Reference acceleration (global) [m/s^2].
    omega_dot : ndarray, shape (N, 3)
        Reference body angular acceleration [rad/s^2].
    T : float
        Duration [s].
    thrust_integral : float
        ``int (T1 + T2) dt`` on the node grid [N s].
    objective : float
        OCP objective ``int l_OCP dt`` (paper weights).
    feasible : bool
        Solved and within the input limits and boundary states.
    solve_time_s : float
        Wall time of the pre-problem plus the OCP [s].
    """

    mission: str
    t: np.ndarray
    xi: np.ndarray
    u: np.ndarray
    acc: np.ndarray
    omega_dot: np.ndarray
    T: float
    thrust_integral: float
    objective: float = float("nan")
    feasible: bool = True
    solve_time_s: float = float("nan")

    _ARRAYS = ("t", "xi", "u", "acc", "omega_dot")

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Fixed-shape numeric arrays (``T``, ``thrust_integral``, ... as shape (1,))."""
        d = {k: np.asarray(getattr(self, k), dtype=float) for k in self._ARRAYS}
        d["T"] = np.array([self.T])
        d["thrust_integral"] = np.array([self.thrust_integral])
        d["objective"] = np.array([self.objective])
        d["feasible"] = np.array([1.0 if self.feasible else 0.0])
        d["solve_time_s"] = np.array([self.solve_time_s])
        return d

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray], mission: str = "") -> "ReferenceTrajectory":
        """Inverse of :meth:`to_arrays`."""
        def scalar(k, default=float("nan")):
            return float(np.asarray(d[k]).ravel()[0]) if k in d else default

        return cls(
            mission=mission,
            **{k: np.asarray(d[k], dtype=float) for k in cls._ARRAYS},
            T=scalar("T"), thrust_integral=scalar("thrust_integral"),
            objective=scalar("objective"), feasible=bool(scalar("feasible", 1.0) > 0.5),
            solve_time_s=scalar("solve_time_s"),
        )

    @property
    def xi_in(self) -> np.ndarray:
        """Initial state."""
        return self.xi[0]

    @property
    def xi_out(self) -> np.ndarray:
        """Final state."""
        return self.xi[-1]


@dataclass
class _Solvers:
    bc: dict
    ocp: om.Problem | None = None


_SOLVER_CACHE: dict[tuple, _Solvers] = {}


def _solvers(mission: str, bc_nodes: int, ocp_nodes: int, optimizer: str | None) -> _Solvers:
    key = (bc_nodes, ocp_nodes, optimizer)
    s = _SOLVER_CACHE.get(key)
    if s is None:
        s = _SOLVER_CACHE[key] = _Solvers(bc={})
    if mission not in s.bc:
        p = build_bc_problem(mission, num_nodes=bc_nodes, optimizer=optimizer)
        p.setup()
        s.bc[mission] = p
    if s.ocp is None:
        s.ocp = build_ocp_problem(ocp_nodes, optimizer=optimizer)
        s.ocp.setup()
    return s


def reference_from_coefficients(
    mission: str, coeffs: np.ndarray, T: float, c: LFCoefficients,
    num_nodes: int = REF_NUM_NODES, **extra
) -> ReferenceTrajectory:
    """Evaluate a B-spline flat trajectory on the export grid.

    Parameters
    ----------
    mission : str
        Mission name.
    coeffs : ndarray, shape (13, 4)
        B-spline coefficients.
    T : float
        Duration [s].
    c : LFCoefficients
        Low-fidelity coefficients.
    num_nodes : int
        Export grid size.
    **extra
        ``objective``, ``feasible``, ``solve_time_s``.

    Returns
    -------
    ReferenceTrajectory
        The reference.
    """
    from daimyo_mdao.components.flatness import flat_to_state_input

    basis = BSplineBasis(np.linspace(0.0, 1.0, num_nodes))
    d = basis.evaluate(coeffs, T)
    xi, u, ex = flat_to_state_input(d[0][:, :3], d[1][:, :3], d[2][:, :3], d[3][:, :3],
                                    d[4][:, :3], d[0][:, 3], d[1][:, 3], d[2][:, 3], c, full=True)
    t = basis.tau * T
    w = _trapz_weights(num_nodes)
    return ReferenceTrajectory(
        mission=mission, t=t, xi=xi, u=u, acc=d[2][:, :3], omega_dot=ex["omega_dot"], T=T,
        thrust_integral=float(T * w @ (u[:, 0] + u[:, 1])), **extra,
    )


@dataclass(frozen=True)
class MissionSolution:
    """Everything :func:`solve_mission_full` computes for one mission."""

    reference: ReferenceTrajectory
    bc: BoundaryConditions
    coeffs: np.ndarray
    coeffs0: np.ndarray
    objective: float
    ocp_thrust_integral: float
    success: bool
    message: str
    bc_time_s: float
    ocp_time_s: float
    iterations: int


def solve_mission_full(
    mission: MissionSpec | str,
    coeffs: LFCoefficients,
    bc_nodes: int = BC_NUM_NODES,
    ocp_nodes: int = OCP_NUM_NODES,
    ref_nodes: int = REF_NUM_NODES,
    optimizer: str | None = None,
    raise_on_failure: bool = True,
) -> MissionSolution:
    """Pre-problem and B-spline OCP of one mission (cached, set-up problems).

    Parameters
    ----------
    mission : MissionSpec or str
        The mission.
    coeffs : LFCoefficients
        Low-fidelity coefficients of the design.
    bc_nodes, ocp_nodes, ref_nodes : int
        Grid sizes of the pre-problem, the OCP and the exported reference.
    optimizer : str, optional
        Inner optimizer (default: IPOPT if pyoptsparse is installed, else SLSQP).
    raise_on_failure : bool
        Raise :class:`om.AnalysisError` when a solve fails (default); otherwise
        return the last iterate with ``success=False``.

    Returns
    -------
    MissionSolution
        Reference trajectory, boundary conditions, coefficients and timings.
    """
    mission = get_mission(mission)
    solvers = _solvers(mission.name, bc_nodes, ocp_nodes, optimizer)
    t0 = time.perf_counter()
    bc = solve_boundary_conditions(mission, coeffs, bc_nodes, prob=solvers.bc[mission.name])
    t1 = time.perf_counter()
    free = np.array([bc.free[n] for n in mission.free_names])
    c0 = initial_coefficients(mission, free)
    prob = solvers.ocp
    prob.set_val("T", bc.T)
    prob.set_val("c", coeffs.to_array())
    prob.set_val("xi_in", bc.xi_in)
    prob.set_val("xi_out", bc.xi_out)
    prob.set_val("coeffs_free", c0[2:N_BASIS - 2])
    result = prob.run_driver()
    t2 = time.perf_counter()
    success = bool(result.success)
    message = str(getattr(result, "message", ""))
    try:
        _ocp_check(prob)
    except om.AnalysisError as exc:
        success, message = False, str(exc)
    if not success and raise_on_failure:
        raise om.AnalysisError(f"trajectory OCP of {mission.name} failed: {message}")
    sol_coeffs = np.array(prob.get_val("coeffs"))
    ref = reference_from_coefficients(mission.name, sol_coeffs, bc.T, coeffs, ref_nodes)
    if success and input_violation(ref.u, scaled=True) > EXPORT_TOLERANCE:
        success, message = False, "input limits violated between the OCP nodes"
        if raise_on_failure:
            raise om.AnalysisError(f"trajectory OCP of {mission.name} failed: {message}")
    ref = dataclasses.replace(ref, objective=float(prob.get_val("objective")[0]),
                              feasible=success, solve_time_s=t2 - t0)
    return MissionSolution(
        reference=ref, bc=bc, coeffs=sol_coeffs, coeffs0=c0,
        objective=float(prob.get_val("objective")[0]),
        ocp_thrust_integral=float(prob.get_val("thrust_integral")[0]), success=success,
        message=message, bc_time_s=t1 - t0, ocp_time_s=t2 - t1,
        iterations=int(getattr(result, "iter_count", -1) or -1),
    )


def solve_mission(mission: MissionSpec | str, coeffs: LFCoefficients) -> ReferenceTrajectory:
    """Solve one mission and return its reference trajectory.

    Parameters
    ----------
    mission : MissionSpec or str
        ``cruise``, ``turn``, ``takeoff`` or ``landing``.
    coeffs : LFCoefficients
        Low-fidelity coefficients of the design.

    Returns
    -------
    ReferenceTrajectory
        On the fixed export grid of :data:`REF_NUM_NODES` nodes.

    Raises
    ------
    om.AnalysisError
        The pre-problem or the OCP failed or is infeasible.
    """
    return solve_mission_full(mission, coeffs).reference


def lf_coefficients_for_design(
    design: dict[str, float], mass_model: str = "physical"
) -> LFCoefficients:
    """Low-fidelity coefficients of a design from the project's geometry and aero blocks.

    Mass, inertia and ``lT_y`` come from
    :func:`daimyo_mdao.components.geometry.geometry_and_mass`, the ``K``'s from
    :func:`daimyo_mdao.components.aero.analysis.aero_analysis` (AVL, a few seconds).

    Parameters
    ----------
    design : dict
        The 12 design variables (m, deg, -).
    mass_model : str
        Inertia convention of the geometry block.

    Returns
    -------
    LFCoefficients
        Validated coefficients.
    """
    from daimyo_mdao.components.aero.analysis import aero_analysis
    from daimyo_mdao.components.geometry import geometry_and_mass

    geom = geometry_and_mass(design, mass_model=mass_model)
    aero = aero_analysis(design, mass_model=mass_model)
    values = {n: float(geom[n]) for n in ("m", "I_xx", "I_yy", "I_zz", "lT_y")}
    values.update(aero.lf_coefficients_mapping())
    return LFCoefficients.from_mapping(values)
