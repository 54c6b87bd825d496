"""Speed of the flat B-spline trajectory OCP: analytic vs finite differences vs Dymos.

One run, side by side, with the paper's baseline coefficients:

* the full solve per mission (pre-problem + OCP, ``solve_mission_full``): median
  wall time over repeats (goal: at most 0.3 s per mission);
* the same OCP (same boundary conditions, initial guess and driver) with
  (a) the analytic partials (basis matrices and CasADi), (b) every component's
  partials by forward differences (swapped in here by :func:`use_fd_partials`;
  the library has no such mode), (c) forward-difference total derivatives
  (``build_ocp_problem(derivatives="fd")``);
* Dymos (Radau collocation) of the same low-fidelity dynamics (states ``xi``,
  controls ``u``) and the same cost ``w1 |p''''|^2 + w2 |psi''|^2 + w3 (T1 + T2)``
  (snap and yaw acceleration from the exact chain rule through the dynamics and
  the control rates), same duration and boundary states, started from the same
  cubic, for cruise and turn;

printing time ratios against (a) and the cost differences. The machine is shared,
so timings are noisy: run it on a quiet machine, and compare ratios of one run.

Run: ``python benchmarks/trajectory.py [--repeats N] [--no-dymos]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
import openmdao.api as om  # noqa: E402

from daimyo_mdao.components.trajectory.boundary_conditions import solve_boundary_conditions  # noqa: E402
from daimyo_mdao.components.trajectory.bspline import N_BASIS  # noqa: E402
from daimyo_mdao.components.trajectory.flat_casadi import lf_dynamics_casadi  # noqa: E402
from daimyo_mdao.components.trajectory.initial_guess import initial_coefficients  # noqa: E402
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients  # noqa: E402
from daimyo_mdao.components.trajectory.mission_groups import OCP_NUM_NODES, build_ocp_problem  # noqa: E402
from daimyo_mdao.components.trajectory.missions import (  # noqa: E402
    DELTA_MAX,
    MISSION_NAMES,
    T_MAX,
    T_MIN,
    get_mission,
)
from daimyo_mdao.components.trajectory.ocp_comps import W_SNAP, W_THRUST, W_YAW  # noqa: E402
from daimyo_mdao.components.trajectory.solve import reference_from_coefficients, solve_mission_full  # noqa: E402

#: Forward-difference step of the finite-difference partials baseline.
FD_STEP = 1e-7


def use_fd_partials(prob: om.Problem, step: float = FD_STEP) -> int:
    """Replace every component's analytic partials by forward differences (the baseline).

    Call after ``prob.setup()`` and before the first run: OpenMDAO declares the
    partials in ``final_setup``, so each explicit component of the model (the
    independent variables aside) gets, on the instance, a ``setup_partials`` that
    declares all its partials ``method="fd"`` and a ``compute_partials`` that does
    nothing. Returns the number of components changed.
    """
    def fd_setup_partials(comp):
        comp.declare_partials("*", "*", method="fd", step=step)

    def no_compute_partials(comp, inputs, partials):
        pass

    n = 0
    for comp in prob.model.system_iter(recurse=True, typ=om.ExplicitComponent):
        if isinstance(comp, om.IndepVarComp):
            continue
        comp.setup_partials = fd_setup_partials.__get__(comp)
        comp.compute_partials = no_compute_partials.__get__(comp)
        n += 1
    if n == 0:
        raise RuntimeError("use_fd_partials: no component to change (call it after setup)")
    return n


def ocp_runs(c, bcs, derivatives, repeats, missions):
    """Time the OCP alone per mission; return {mission: (median_s, objective, thrust, it)}.

    ``derivatives``: ``"analytic"`` or ``"fd"`` (as :func:`build_ocp_problem`), or
    ``"fd-partials"`` (the analytic model with :func:`use_fd_partials`).
    """
    fd_partials = derivatives == "fd-partials"
    prob = build_ocp_problem(OCP_NUM_NODES,
                             derivatives="analytic" if fd_partials else derivatives)
    prob.setup()
    if fd_partials:
        use_fd_partials(prob)
    out = {}
    for m in missions:
        bc = bcs[m]
        free = np.array([bc.free[k] for k in get_mission(m).free_names])
        c0 = initial_coefficients(m, free)[2:N_BASIS - 2]
        times = []
        for _ in range(repeats):
            for k, v in (("T", bc.T), ("c", c.to_array()), ("xi_in", bc.xi_in),
                         ("xi_out", bc.xi_out), ("coeffs_free", c0)):
                prob.set_val(k, v)
            t0 = time.perf_counter()
            res = prob.run_driver()
            times.append(time.perf_counter() - t0)
        out[m] = (statistics.median(times), float(prob.get_val("objective")[0]),
                  float(prob.get_val("thrust_integral")[0]), res.iter_count, res.success)
    return out


# ----------------------------------------------------------------------------- Dymos peer

def _dymos_functions(n: int):
    xi = ca.SX.sym("xi", 12)
    u = ca.SX.sym("u", 4)
    ur = ca.SX.sym("ur", 4)
    ur2 = ca.SX.sym("ur2", 4)
    c = ca.SX.sym("c", 10)
    f = lf_dynamics_casadi()(xi, u, c)
    acc = f[6:9]
    jerk = ca.jtimes(acc, ca.vertcat(xi, u), ca.vertcat(f, ur))
    snap = ca.jtimes(jerk, ca.vertcat(xi, u, ur), ca.vertcat(f, ur, ur2))
    psidd = ca.jtimes(f[3], ca.vertcat(xi, u), ca.vertcat(f, ur))
    rate = W_SNAP * ca.sumsqr(snap) + W_YAW * psidd**2 + W_THRUST * (u[0] + u[1])
    out = ca.vertcat(f, rate)
    ins = ca.vertcat(xi, u, ur, ur2)
    fun = ca.Function("ode", [ins, c], [out, ca.jacobian(out, ins)])
    return fun.map(n, "serial")


class LFDynamicsODE(om.ExplicitComponent):
    """Low-fidelity dynamics and the OCP cost rate at Dymos nodes (CasADi Jacobians).

    The input ``u`` is split into the controls ``thrust`` (T1, T2) and ``delta``
    (delta1, delta2) so that Dymos can bound each with a scalar.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("num_nodes", types=int, desc="Nodes")
        self.options.declare("c", types=LFCoefficients, desc="Low-fidelity coefficients")

    def setup(self):
        """Declare xi, the controls and their rates in; xi_dot and the cost rate out."""
        n = self.options["num_nodes"]
        self.add_input("xi", shape=(n, 12), desc="State")
        # (name, units, columns of the stacked CasADi input)
        self._ins = [("xi", None, np.arange(12))]
        for k, (rate, unit) in enumerate((("", "N"), ("_rate", "N/s"), ("_rate2", "N/s**2"))):
            self._ins.append((f"thrust{rate}", unit, 12 + 4 * k + np.arange(2)))
        for k, (rate, unit) in enumerate((("", "rad"), ("_rate", "rad/s"),
                                          ("_rate2", "rad/s**2"))):
            self._ins.append((f"delta{rate}", unit, 14 + 4 * k + np.arange(2)))
        for name, unit, _ in self._ins[1:]:
            self.add_input(name, shape=(n, 2), units=unit, desc=name)
        self.add_output("xi_dot", shape=(n, 12), units="1/s", desc="State rate")
        self.add_output("cost_rate", shape=(n,), units="1/s", desc="l_OCP")
        self._fun = _dymos_functions(n)
        for o, wo in (("xi_dot", 12), ("cost_rate", 1)):
            for i, _, cols in self._ins:
                wi = cols.size
                node = np.repeat(np.arange(n), wo * wi)
                r = np.tile(np.repeat(np.arange(wo), wi), n)
                k = np.tile(np.tile(np.arange(wi), wo), n)
                self.declare_partials(o, i, rows=node * wo + r, cols=node * wi + k)

    def _eval(self, inputs):
        n = self.options["num_nodes"]
        ins = np.zeros((n, 24))
        for name, _, cols in self._ins:
            ins[:, cols] = inputs[name]
        carr = np.repeat(self.options["c"].to_array()[:, None], n, axis=1)
        out, jac = self._fun(ins.T, carr)
        return np.asarray(out).T, np.asarray(jac).reshape(13, n, 24).transpose(1, 0, 2)

    def compute(self, inputs, outputs):
        """Evaluate."""
        out, _ = self._eval(inputs)
        outputs["xi_dot"] = out[:, :12]
        outputs["cost_rate"] = out[:, 12]

    def compute_partials(self, inputs, partials):
        """Exact CasADi Jacobians."""
        _, jac = self._eval(inputs)
        for name, _, cols in self._ins:
            partials["xi_dot", name] = jac[:, :12, cols].ravel()
            partials["cost_rate", name] = jac[:, 12, cols].ravel()


def dymos_run(mission, bc, c, num_segments=10, order=3):
    """Solve the same OCP with Dymos Radau; return (seconds, objective, thrust integral)."""
    import dymos as dm

    prob = om.Problem(reports=False)
    tx = dm.Radau(num_segments=num_segments, order=order, compressed=True)
    phase = dm.Phase(ode_class=LFDynamicsODE, ode_init_kwargs={"c": c}, transcription=tx)
    traj = prob.model.add_subsystem("traj", dm.Trajectory())
    traj.add_phase("phase", phase)
    phase.set_time_options(fix_initial=True, fix_duration=True, units="s")
    phase.add_state("xi", shape=(12,), rate_source="xi_dot", targets=["xi"], fix_initial=True,
                    fix_final=True, units=None)
    phase.add_state("J", rate_source="cost_rate", fix_initial=True, units=None)
    phase.add_control("thrust", shape=(2,), units="N", targets=["thrust"],
                      rate_targets=["thrust_rate"], rate2_targets=["thrust_rate2"],
                      continuity=True, rate_continuity=True, lower=T_MIN, upper=T_MAX,
                      ref=T_MAX)
    phase.add_control("delta", shape=(2,), units="rad", targets=["delta"],
                      rate_targets=["delta_rate"], rate2_targets=["delta_rate2"],
                      continuity=True, rate_continuity=True, lower=-DELTA_MAX,
                      upper=DELTA_MAX, ref=DELTA_MAX)
    phase.add_objective("J", loc="final", ref=100.0 * W_THRUST)
    prob.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", maxiter=500, tol=1e-6, disp=False)
    prob.driver.declare_coloring(show_summary=False, show_sparsity=False)
    prob.setup()
    free = np.array([bc.free[k] for k in get_mission(mission).free_names])
    guess = reference_from_coefficients(mission, initial_coefficients(mission, free), bc.T, c)
    phase.set_time_val(initial=0.0, duration=bc.T)
    phase.set_state_val("xi", guess.xi, time_vals=guess.t)
    phase.set_state_val("J", [0.0, W_THRUST * guess.thrust_integral])
    phase.set_control_val("thrust", guess.u[:, :2], time_vals=guess.t)
    phase.set_control_val("delta", guess.u[:, 2:], time_vals=guess.t)
    t0 = time.perf_counter()
    res = prob.run_driver()
    dt = time.perf_counter() - t0
    tt = prob.get_val("traj.phase.timeseries.time").ravel()
    uu = prob.get_val("traj.phase.timeseries.thrust")
    thrust = float(np.trapezoid(uu[:, 0] + uu[:, 1], tt))
    obj = float(prob.get_val("traj.phase.timeseries.J")[-1, 0])
    return dt, obj, thrust, res.success


def main(argv=None):
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats per timing (median)")
    ap.add_argument("--fd-repeats", type=int, default=2, help="repeats of the FD runs")
    ap.add_argument("--no-dymos", action="store_true", help="skip the Dymos peer")
    args = ap.parse_args(argv)
    c = LFCoefficients.from_paper("baseline")

    print("full solve per mission (pre-problem + B-spline OCP), median of "
          f"{args.repeats}, baseline K's:")
    full = {}
    for m in MISSION_NAMES:
        sols = [solve_mission_full(m, c) for _ in range(args.repeats + 1)][1:]
        full[m] = sols[-1]
        tb = statistics.median(s.bc_time_s for s in sols)
        to = statistics.median(s.ocp_time_s for s in sols)
        print(f"  {m:<8} total {tb + to:6.3f} s  (pre-problem {tb:.3f} s, OCP {to:.3f} s)  "
              f"T {full[m].reference.T:.3f} s  thrust integral "
              f"{full[m].reference.thrust_integral:.3f} N s")
    med = statistics.median(s.bc_time_s + s.ocp_time_s for s in full.values())
    print(f"  median over missions: {med:.3f} s (goal <= 0.3 s)")

    bcs = {m: solve_boundary_conditions(m, c) for m in MISSION_NAMES}
    print("\nOCP alone, same boundary conditions, guess and driver (SLSQP):")
    runs = {"analytic": ocp_runs(c, bcs, "analytic", args.repeats, MISSION_NAMES),
            "fd-partials": ocp_runs(c, bcs, "fd-partials", args.fd_repeats, MISSION_NAMES),
            "fd-totals": ocp_runs(c, bcs, "fd", args.fd_repeats, MISSION_NAMES)}
    print(f"  {'mission':<8} {'method':<12} {'time [s]':>9} {'ratio':>7} {'objective':>11} "
          f"{'d obj':>8} {'iters':>6}")
    for m in MISSION_NAMES:
        a = runs["analytic"][m]
        for name, per in runs.items():
            r = per[m]
            d = (r[1] - a[1]) / a[1]
            print(f"  {m:<8} {name:<12} {r[0]:9.3f} {r[0] / a[0]:7.1f} {r[1]:11.5e} "
                  f"{100 * d:7.3f}% {r[3]:6d}{'' if r[4] else ' FAILED'}")
    if not args.no_dymos:
        print("\nDymos Radau (10 segments, order 3) of the same LF dynamics and cost:")
        for m in ("cruise", "turn"):
            a = runs["analytic"][m]
            dt, obj, thrust, ok = dymos_run(m, bcs[m], c)
            print(f"  {m:<8} dymos-radau  {dt:9.3f} {dt / a[0]:7.1f} {obj:11.5e} "
                  f"{100 * (obj - a[1]) / a[1]:7.3f}%  thrust integral {thrust:.3f} N s "
                  f"(flat OCP {a[2]:.3f}){'' if ok else ' FAILED'}")


if __name__ == "__main__":
    main()
