"""Example 2: another airframe, a 1.5 m span drone with a heavier payload and a NACA 0012.

The design space is the paper's with the half span widened to 0.65..0.80 m (spans of
1.3 to 1.6 m) and the tip chord to 0.10..0.25 m; the avionics weigh 1.0 kg instead
of 0.5 kg, the propellers give up to 30 N each, the elevons deflect 20 deg, and the
wing carries the symmetric NACA 0012 (``examples/data/naca0012.dat``) instead of the
reflexed MH45. The missions are the paper's four.

    python examples/big_drone.py [--budget tiny|quick|paper] [--out DIR]
    openmdao n2 examples/big_drone.py
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import openmdao.api as om

from daimyo_mdao.components.constants import ActuatorLimits
from daimyo_mdao.components.geometry.mass import MassParameters
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.daimyo_tailsitter import build_problem as build_daimyo
from daimyo_mdao.problems.problem_spec import ProblemSpec

AIRFOIL = Path(__file__).with_name("data") / "naca0012.dat"
#: Bounds that differ from the paper's (m).
WIDER = {"y_tip": (0.65, 0.80), "c_tip": (0.10, 0.25)}


def problem() -> ProblemSpec:
    """Return the 1.5 m drone's co-design problem."""
    paper = ProblemSpec.paper()
    variables = tuple(dataclasses.replace(v, lower=WIDER[v.name][0], upper=WIDER[v.name][1])
                      if v.name in WIDER else v for v in paper.variables)
    return paper.replace(
        name="big_drone", variables=variables,
        mass=dataclasses.replace(MassParameters(), avionics_mass=1.0),
        limits=ActuatorLimits(thrust_max=30.0, elevon=math.radians(20.0)),
        airfoil_file=str(AIRFOIL),
        baseline=tuple({**paper.baseline_design, "y_tip": 0.72, "c_tip": 0.16}.items()))


def build_problem(budget: Budget | None = None, seed: int = 0) -> om.Problem:
    """Assemble the DAIMYO outer problem of the 1.5 m drone (not set up)."""
    return build_daimyo(budget or Budget.tiny(), seed, problem=problem(), verbose=False)


def main(argv: list[str] | None = None) -> int:
    """Run the co-design into a run folder (``cases.sql``, ``summary.json``, plots)."""
    from daimyo_mdao.problems.run import script_main

    return script_main(problem(), Path("out") / "big-drone", __doc__.splitlines()[0], argv)


if __name__ == "__main__":
    sys.exit(main())
