"""DAIMYO end to end: the nested co-design of the tail-sitter (the paper's XDSM).

The outer problem's driver is the multi-objective :class:`DaimyoBODriver`
(conceptual design problem, Eq. CDP) over the 12 design variables with the
paper's bounds. Its model holds one subsystem per XDSM block, named by
:func:`~daimyo_mdao.problems.tailsitter_architecture.outer_subsystem_names` so
that the diagram (``xdsm/``) and the model cannot drift apart:

``geometry``
    :class:`GeometryMassComp`: planform, mass, cog, inertia, lever arms.
``aero``
    :class:`AVLAeroComp` (AVL through OptVL: trimmed operating point, polar,
    phi-theory K's, kriging surrogates as arrays) and the assembly of the
    low-fidelity coefficient vector the inner loops use.
``bc_<mission>``, ``ocp_<mission>``
    Per mission: the boundary-condition pre-problem (nested SLSQP) and the
    B-spline flat OCP (nested SLSQP), then the reference trajectory on the
    export grid.
``tuning``
    The feedback control problem: a nested single-objective BO over the six
    gains, each candidate flown in the emulator over ``tuning_samples``
    Monte Carlo samples (common random numbers).
``flight``
    The tuned gains flown in the reality emulator, all missions times
    ``n_samples`` samples (common random numbers: the same disturbances for
    every design).
``up``
    Monte Carlo uncertainty propagation (Eq. UP): mean and variance of the
    summed thrust integral, the two objectives (Eq. l_CDP).

A failed trajectory, tuning or propagation raises ``om.AnalysisError``, which
the BO records as a failed design for its classifier.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import openmdao.api as om

from daimyo_mdao import mpi
from daimyo_mdao.components.design import GAIN_NAMES
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.drivers import DaimyoBODriver
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.evaluation import OBJECTIVES, DesignEvaluationGroup
from daimyo_mdao.problems.problem_spec import ProblemSpec


def add_design_variables(model: om.Group, problem: ProblemSpec | None = None) -> None:
    """Declare the free design variables with the problem's bounds (m, deg, -)."""
    problem = ProblemSpec.paper() if problem is None else problem
    for spec in problem.free_variables:
        model.add_design_var(spec.name, lower=spec.lower, upper=spec.upper, units=spec.units)


def set_design(prob: om.Problem, design: dict[str, float],
               problem: ProblemSpec | None = None) -> None:
    """Set the 12 design variables (m, deg, -) of a set-up problem."""
    problem = ProblemSpec.paper() if problem is None else problem
    spec = problem.variable_map
    for n, v in problem.with_design(design).items():
        prob.set_val(n, v, units=spec[n].units)


def build_problem(
    budget: Budget | None = None,
    seed: int = 0,
    *,
    problem: ProblemSpec | None = None,
    disturbances: Disturbances | None = None,
    aero: str = "hf",
    verbose: bool = True,
    reference_thrust: bool = False,
    name: str | None = None,
) -> om.Problem:
    """Assemble the DAIMYO outer loop around the inner subproblems.

    Parameters
    ----------
    budget : Budget, optional
        Run budget (default: the problem's, :meth:`Budget.quick` for the paper's).
    seed : int
        Seed of the outer BO, the inner BO and the common random numbers.
    problem : ProblemSpec, optional
        The co-design problem (default: the paper's tail-sitter).
    disturbances : Disturbances, optional
        Emulator stochasticity (default: the problem's).
    aero : {"hf", "lf"}
        Emulator plant (``"lf"``: the ablation without the reality emulator).
    verbose : bool
        Progress of the outer BO on stderr.
    reference_thrust : bool
        Also compute and record ``reference_thrust``, the sum of the references'
        thrust integrals (the low-fidelity ablation's comparison).
    name : str, optional
        OpenMDAO problem name (default: the problem's).

    Returns
    -------
    om.Problem
        Not set up; the driver is a two-objective :class:`DaimyoBODriver`; the model
        is the :class:`~daimyo_mdao.problems.evaluation.DesignEvaluationGroup`.
    """
    problem = ProblemSpec.paper() if problem is None else problem
    budget = problem.budget if budget is None else budget
    model = DesignEvaluationGroup(problem=problem, budget=budget, seed=seed, aero=aero,
                                  disturbances=disturbances, reference_thrust=reference_thrust)
    model.set_fixed_design()
    prob = om.Problem(model, comm=mpi.default_comm(), reports=False, name=name or problem.name)
    add_design_variables(prob.model, problem)
    for obj in OBJECTIVES:
        prob.model.add_objective(obj)
    prob.driver = DaimyoBODriver(
        n_initial=budget.n_initial, max_iterations=budget.max_iterations,
        stop_fraction=budget.stop_fraction, q=budget.batch_size, seed=seed, verbose=verbose,
    )
    prob.driver.recording_options["includes"] = (["tuning.gains", "tuning.fcp_mean"]
                                                 + ["reference_thrust"] * reference_thrust)
    prob.driver.recording_options["record_desvars"] = True
    prob.driver.recording_options["record_objectives"] = True
    return prob


def gains_of(prob: om.Problem) -> dict[str, float]:
    """Return the tuned gains currently in the model."""
    return {n: float(v) for n, v in zip(GAIN_NAMES, prob.get_val("tuning.gains"))}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of the run script (same as ``daimyo run``)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", default="quick", help="quick, paper, tiny or a TOML file")
    p.add_argument("--problem", default=None, help="problem file (default: the paper's)")
    p.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed")
    p.add_argument("--resume", action="store_true", help="continue a killed run in --out")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the whole architecture (``python problems/daimyo_tailsitter.py``)."""
    from daimyo_mdao.problems.problem_file import load_problem
    from daimyo_mdao.problems.run import run_daimyo

    args = parse_args(argv)
    problem = None if args.problem is None else load_problem(args.problem)
    return run_daimyo(args.budget, args.out, seed=args.seed, resume=args.resume,
                      problem=problem)


if __name__ == "__main__":
    sys.exit(main())
