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
from typing import Sequence

import numpy as np
import openmdao.api as om

from daimyo_mdao import mpi
from daimyo_mdao.components.aero.comp import AVLAeroComp
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.aero.surrogates import surrogate_array_shapes
from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, DESIGN_VARIABLES, GAIN_NAMES
from daimyo_mdao.components.flight.controller import TRIM_INPUTS
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.flight.emulator_comp import REFERENCE_KEYS, EmulatorComp
from daimyo_mdao.components.flight.tuning import TuningSettings, tuning_subproblem
from daimyo_mdao.components.geometry.comp import GeometryMassComp
from daimyo_mdao.components.trajectory.lf_model import COEFF_NAMES, LFCoefficients
from daimyo_mdao.components.trajectory.mission_groups import MissionBCGroup, MissionOCPGroup
from daimyo_mdao.drivers import DaimyoBODriver
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.tailsitter_architecture import (
    MISSION_NAMES,
    mission_subsystem_names,
    outer_subsystem_names,
)
from daimyo_mdao.uncertainty import MonteCarloUPComp

#: Promoted names of the two objectives.
OBJECTIVES: tuple[str, str] = ("thrust_mean", "thrust_variance")


class LFCoefficientsComp(om.ExplicitComponent):
    """Assemble the low-fidelity coefficient vector (``COEFF_NAMES`` order) of a design.

    Mass properties come from the geometry block, the phi-theory K's from AVL.
    """

    _UNITS = {"m": "kg", "I_xx": "kg*m**2", "I_yy": "kg*m**2", "I_zz": "kg*m**2",
              "lT_y": "m", "K_L": "kg/m", "K_D": "kg/m", "K_phi": "kg", "K_theta": "kg",
              "K_psi": "kg"}

    def setup(self):
        """Declare one input per coefficient and the stacked vector."""
        for n in COEFF_NAMES:
            self.add_input(n, val=1.0, units=self._UNITS[n], desc=f"Low-fidelity coefficient {n}")
        self.add_output("lf_coefficients", val=np.ones(len(COEFF_NAMES)),
                        desc="m I_xx I_yy I_zz lT_y K_L K_D K_phi K_theta K_psi (SI)")
        for i, n in enumerate(COEFF_NAMES):
            self.declare_partials("lf_coefficients", n, rows=[i], cols=[0], val=1.0)

    def compute(self, inputs, outputs):
        """Stack the inputs; a non-physical set (no control authority) fails the design."""
        values = {n: float(inputs[n][0]) for n in COEFF_NAMES}
        try:
            LFCoefficients.from_mapping(values)
        except BadInputError as exc:
            raise om.AnalysisError(
                f"{self.pathname}: the design's low-fidelity model is not physical ({exc}); "
                "e.g. an elevon without pitch or roll authority"
            ) from None
        outputs["lf_coefficients"] = [values[n] for n in COEFF_NAMES]


def tuning_settings(budget: Budget, seed: int, disturbances: Disturbances,
                    aero: str = "hf") -> TuningSettings:
    """Return the FCP settings a budget implies (inner BO budget, samples, seeds)."""
    return TuningSettings(
        n_samples=budget.tuning_samples, seed=seed, aero=aero, disturbances=disturbances,
        n_initial=budget.tuning_initial, max_iterations=budget.tuning_iterations,
        stop_fraction=budget.stop_fraction, bo_seed=seed,
    )


def add_design_blocks(
    model: om.Group,
    budget: Budget,
    seed: int = 0,
    missions: Sequence[str] = MISSION_NAMES,
    disturbances: Disturbances | None = None,
    aero: str = "hf",
) -> None:
    """Add the inner loops of one design evaluation (all XDSM blocks but the driver).

    Parameters
    ----------
    model : om.Group
        The model to populate (normally ``prob.model``).
    budget : Budget
        Samples, tuning budget, aero DoE size, node counts.
    seed : int
        Seed of the common random numbers and of the inner BO.
    missions : sequence of str
        Missions flown (default: all four).
    disturbances : Disturbances, optional
        Stochasticity of the emulator (default: the documented defaults).
    aero : {"hf", "lf"}
        Plant of the emulator: the AVL surrogates (the reality emulator) or the
        low-fidelity model itself (ablation without the emulator).
    """
    missions = tuple(missions)
    disturbances = Disturbances() if disturbances is None else disturbances
    n_nodes = budget.trajectory_nodes
    aero_options = AeroOptions(n_doe=budget.aero_doe, seed=seed)
    shapes = surrogate_array_shapes(aero_options) if aero == "hf" else None

    model.add_subsystem("geometry", GeometryMassComp(), promotes_inputs=list(DESIGN_VARIABLE_NAMES))

    aero_grp = model.add_subsystem("aero", om.Group())
    aero_grp.add_subsystem("avl", AVLAeroComp(aero_options=aero_options),
                           promotes_outputs=["*"])
    aero_grp.add_subsystem("lf", LFCoefficientsComp(), promotes_outputs=["lf_coefficients"])
    for n in ("x_le", "y_le", "z_le", "chord", "twist", "S", "b", "c", "x_cog", "z_cog",
              "ldelta_x", "ldelta_y"):
        model.connect(f"geometry.{n}", f"aero.avl.{n}")
    model.connect("f_con", "aero.avl.f_con")
    for n in ("m", "I_xx", "I_yy", "I_zz", "lT_y"):
        model.connect(f"geometry.{n}", f"aero.lf.{n}")
    for n in ("K_L", "K_D", "K_phi", "K_theta", "K_psi"):
        model.connect(f"aero.{n}", f"aero.lf.{n}")

    for m in missions:
        bc_name, ocp_name = mission_subsystem_names(m)
        model.add_subsystem(bc_name, MissionBCGroup(mission=m))
        model.add_subsystem(ocp_name, MissionOCPGroup(ref_nodes=n_nodes))
        model.connect("aero.lf_coefficients", [f"{bc_name}.c", f"{ocp_name}.c"])
        for n in ("T", "xi_in", "xi_out", "coeffs_free0"):
            model.connect(f"{bc_name}.{n}", f"{ocp_name}.{n}")

    settings = tuning_settings(budget, seed, disturbances, aero)
    model.add_subsystem("tuning", tuning_subproblem(n_nodes, settings, missions, shapes))
    # the same disturbance streams per mission as the tuning's (common random numbers)
    ids = tuple(MISSION_NAMES.index(m) if m in MISSION_NAMES else 10 + i
                for i, m in enumerate(missions))
    model.add_subsystem("flight", EmulatorComp(
        missions=missions, mission_ids=ids, n_nodes=n_nodes, n_samples=budget.n_samples,
        seed=seed,
        aero=aero, surrogate_shapes=shapes, disturbances=disturbances))
    model.add_subsystem("up", MonteCarloUPComp(n_samples=budget.n_samples, units="N*s"),
                        promotes_outputs=[("mean", OBJECTIVES[0]),
                                          ("variance", OBJECTIVES[1])])
    for target in ("tuning", "flight"):
        model.connect("aero.lf_coefficients", f"{target}.lf_coefficients")
        model.connect("geometry.m", f"{target}.mass")
        model.connect("geometry.inertia", f"{target}.inertia")
        model.connect("geometry.lT_y", f"{target}.lT_y")
        for name in TRIM_INPUTS:
            model.connect(f"aero.{name}", f"{target}.{name}")
        for key in shapes or {}:
            model.connect(f"aero.surr_{key}", f"{target}.surr_{key}")
        for m in missions:
            _, ocp_name = mission_subsystem_names(m)
            for key in REFERENCE_KEYS:
                model.connect(f"{ocp_name}.{key}", f"{target}.ref_{m}_{key}")
    model.connect("tuning.gains", "flight.gains")
    model.connect("flight.thrust_samples", "up.values")
    model.connect("flight.sample_success", "up.success")


def add_design_variables(model: om.Group) -> None:
    """Declare the 12 design variables with the paper's bounds (m, deg, -)."""
    for n in DESIGN_VARIABLE_NAMES:
        spec = DESIGN_VARIABLES[n]
        model.add_design_var(n, lower=spec.lower, upper=spec.upper, units=spec.units)


def set_design(prob: om.Problem, design: dict[str, float]) -> None:
    """Set the 12 design variables (m, deg, -) of a set-up problem."""
    for n in DESIGN_VARIABLE_NAMES:
        prob.set_val(n, design[n], units=DESIGN_VARIABLES[n].units)


def build_problem(
    budget: Budget | None = None,
    seed: int = 0,
    *,
    missions: Sequence[str] = MISSION_NAMES,
    disturbances: Disturbances | None = None,
    aero: str = "hf",
    verbose: bool = True,
) -> om.Problem:
    """Assemble the DAIMYO outer loop around the inner subproblems.

    Parameters
    ----------
    budget : Budget, optional
        Run budget (default :meth:`Budget.quick`).
    seed : int
        Seed of the outer BO, the inner BO and the common random numbers.
    missions : sequence of str
        Missions flown (default: all four).
    disturbances : Disturbances, optional
        Emulator stochasticity (default: the documented defaults).
    aero : {"hf", "lf"}
        Emulator plant (``"lf"``: the ablation without the reality emulator).
    verbose : bool
        Progress of the outer BO on stderr.

    Returns
    -------
    om.Problem
        Not set up; the driver is a two-objective :class:`DaimyoBODriver`.
    """
    budget = Budget.quick() if budget is None else budget
    prob = om.Problem(comm=mpi.default_comm(), reports=False, name="daimyo_tailsitter")
    add_design_blocks(prob.model, budget, seed, missions, disturbances, aero)
    add_design_variables(prob.model)
    for obj in OBJECTIVES:
        prob.model.add_objective(obj)
    prob.driver = DaimyoBODriver(
        n_initial=budget.n_initial, max_iterations=budget.max_iterations,
        stop_fraction=budget.stop_fraction, q=budget.batch_size, seed=seed, verbose=verbose,
    )
    prob.driver.recording_options["includes"] = ["tuning.gains", "tuning.fcp_mean"]
    prob.driver.recording_options["record_desvars"] = True
    prob.driver.recording_options["record_objectives"] = True
    assert set(outer_subsystem_names()) >= {"geometry", "aero", "tuning", "flight", "up"}
    return prob


def gains_of(prob: om.Problem) -> dict[str, float]:
    """Return the tuned gains currently in the model."""
    return {n: float(v) for n, v in zip(GAIN_NAMES, prob.get_val("tuning.gains"))}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of the run script (same as ``daimyo run``)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", default="quick", help="quick, paper or a TOML file")
    p.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed")
    p.add_argument("--resume", action="store_true", help="continue a killed run in --out")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the whole architecture (``python problems/daimyo_tailsitter.py``)."""
    from daimyo_mdao.problems.run import run_daimyo

    args = parse_args(argv)
    return run_daimyo(args.budget, args.out, seed=args.seed, resume=args.resume)


if __name__ == "__main__":
    sys.exit(main())
