"""Flatness-based B-spline trajectory optimisation (paper Sec. Feedforward control design).

The flat output ``sigma(t) = (x, y, z, psi)`` is a clamped B-spline of degree 5
(sixth order) with 13 basis functions per flat output on uniformly spaced knots
over ``[0, T]``: 52 coefficients. The cost of Eq. (l_OCP),
``w1 |p''''|^2 + w2 |psi''|^2 + w3 (T1 + T2)`` with ``w1 = 1e-8``, ``w2 = 1e-6``,
``w3 = 1e-5`` (the paper prints "w_2" twice; the third weight is the thrust's), is
integrated with the trapezoidal rule on a uniform grid; the input limits are
imposed on the same grid and the boundary states (from the pre-problem,
:mod:`daimyo_mdao.components.trajectory.boundary_conditions`) as equality constraints. The
initial guess is the pre-problem's cubic projected onto the basis (end derivatives
0..3 matched exactly, interior samples in the least-squares sense), so it meets the
boundary states.

Boundary states: the end positions, velocities, yaw and yaw rate are linear in the
coefficients and involve only the first and last two of each flat output, so
``SplineCoefficientsComp`` sets those 16 coefficients exactly from the boundary
states and the OCP's design variables are the 36 interior ones; the remaining,
nonlinear boundary conditions (roll, pitch and their rates at both ends, which
with the yaw rate are equivalent to the body rates) are equality constraints.
This removes 16 trivially linear equality constraints and a third of the
derivative columns.

This module holds the components of one OCP: ``SplineCoefficientsComp``,
``FlatBSplineComp`` (coefficients to the flat output's derivatives; partials from the
basis matrices), ``FlatnessComp`` (flat maps; partials from CasADi), ``OCPCostComp``
and ``BoundaryDefectComp`` (analytic partials).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np
import openmdao.api as om

from daimyo_mdao.components.constants import G
from daimyo_mdao.components.trajectory.bspline import N_BASIS, BSplineBasis
from daimyo_mdao.components.trajectory.flat_casadi import evaluate_flat_map
from daimyo_mdao.components.trajectory.flat_maps import branch_for
from daimyo_mdao.components.trajectory.lf_model import MODEL_NAMES, LFCoefficients

#: Cost weights of Eq. (l_OCP): snap, yaw acceleration, thrust.
W_SNAP: float = 1e-8


W_YAW: float = 1e-6


W_THRUST: float = 1e-5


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


class FlatBSplineComp(om.ExplicitComponent):
    """B-spline coefficients to the flat output and its time derivatives on a grid.

    Output ``flat_derivs`` has shape (5, N, 4): ``flat_derivs[d, n, k]`` is the
    ``d``-th time derivative (0..4) of flat output ``k`` (x, y, z [m], psi [rad]) at
    node ``n`` (SI units of each derivative). One stacked output keeps the number
    of sub-Jacobians, and so the cost of OpenMDAO's total derivatives, small.
    """

    def initialize(self):
        """Declare options."""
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


class FlatnessComp(om.ExplicitComponent):
    """Flat maps on a grid: attitude, body rates, their derivative and the inputs.

    The roll is the continuous branch along the grid (wings level at the first
    node); the pitch is unwrapped. Partials are the exact CasADi Jacobians,
    node-wise blocks.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("num_nodes", types=int, desc="Grid nodes")

    def setup(self):
        """Declare inputs and outputs."""
        n = self.options["num_nodes"]
        self.add_input("flat_derivs", val=np.zeros((5, n, 4)),
                       desc="Flat output and its time derivatives (see FlatBSplineComp)")
        self.add_input("c", val=LFCoefficients.from_paper().to_array(),
                       desc="Low-fidelity coefficients " + " ".join(MODEL_NAMES) + " (SI)")
        self.add_output("q", val=np.zeros((n, 3)), units="rad", desc="Attitude (psi, phi, theta)")
        self.add_output("q_dot", val=np.zeros((n, 3)), units="rad/s",
                        desc="Attitude rates (psi_dot, phi_dot, theta_dot)")
        self.add_output("omega", val=np.zeros((n, 3)), units="rad/s", desc="Body rates (local)")
        self.add_output("omega_dot", val=np.zeros((n, 3)), units="rad/s**2",
                        desc="Body angular acceleration (local)")
        self.add_output("u", val=np.zeros((n, 4)), desc="Inputs T1 T2 [N] delta1 delta2 [rad]")

    def setup_partials(self):
        """Node-wise blocks: each output row depends on the 15 z entries of its node."""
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
        _, _, (out, jac, jac_c) = self._evaluate(inputs, with_jac=True)
        for o, so in _FLAT_OUT.items():
            partials[o, "flat_derivs"] = jac[:, so, :].ravel()
            partials[o, "c"] = jac_c[:, so, :].reshape(-1, jac_c.shape[2])


class OCPCostComp(om.ExplicitComponent):
    """Objective of Eq. (l_OCP) and the thrust integral (trapezoidal rule)."""

    def initialize(self):
        """Declare options."""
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


class SplineCoefficientsComp(om.ExplicitComponent):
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


class BoundaryDefectComp(om.ExplicitComponent):
    """Attitude boundary defects: ``(phi, theta, phi_dot, theta_dot)`` at both ends.

    Positions, velocities, yaw and yaw rate of the boundary states are met exactly
    by :class:`SplineCoefficientsComp`; with them, the end attitude and attitude
    rates are equivalent to the end attitude and body rates of ``xi`` (``omega =
    M(q) q_dot``). Angle defects are wrapped to ``[-pi, pi)``.
    """

    def initialize(self):
        """Declare options."""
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

    def setup(self):
        """Add the spline and flatness components."""
        n = self.options["num_nodes"]
        self.add_subsystem("spline", FlatBSplineComp(num_nodes=n), promotes=["*"])
        self.add_subsystem("flat", FlatnessComp(num_nodes=n), promotes=["*"])
