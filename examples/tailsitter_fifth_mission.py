"""Example 1: the paper's tail-sitter with a fifth mission, a 200 m cruise.

A problem is data (:class:`~daimyo_mdao.problems.problem_spec.ProblemSpec`): here the
paper's problem with one more :class:`~daimyo_mdao.components.trajectory.missions.MissionSpec`
appended. Every design then flies five missions in the reality emulator; the model, the
XDSM and the N2 hold a fifth pair of ``bc_``/``ocp_`` blocks.

    python examples/tailsitter_fifth_mission.py [--budget tiny|quick|paper] [--out DIR]
    openmdao n2 examples/tailsitter_fifth_mission.py      # the outer problem's N2

The same problem as a file: ``daimyo problem --write p.toml``, add a
``[missions.cruise200]`` table (and its ``free`` entries), then
``daimyo run --problem p.toml``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import openmdao.api as om

from daimyo_mdao.components.trajectory.missions import FreeVariable, MissionSpec
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.daimyo_tailsitter import build_problem as build_daimyo
from daimyo_mdao.problems.problem_spec import ProblemSpec

#: A 200 m level flight at 100 m altitude at a free constant speed.
CRUISE_200 = MissionSpec(
    name="cruise200", description="200 m level flight at 100 m altitude", path="hermite",
    p_in=(0.0, 0.0, 100.0), v_in=(20.0, 0.0, 0.0), p_out=(200.0, 0.0, 100.0),
    v_out=(20.0, 0.0, 0.0),
    free=(FreeVariable("V", 10.0, 45.0, 20.0, "m/s", "Speed at both ends"),
          FreeVariable("T", 2.0, 40.0, 10.0, "s", "Mission duration")),
)


def problem() -> ProblemSpec:
    """Return the paper's problem with the 200 m cruise as a fifth mission."""
    paper = ProblemSpec.paper()
    return paper.replace(name="tailsitter_five_missions",
                         missions=(*paper.missions, CRUISE_200))


def build_problem(budget: Budget | None = None, seed: int = 0) -> om.Problem:
    """Assemble the DAIMYO outer problem of the five-mission tail-sitter (not set up)."""
    return build_daimyo(budget or Budget.tiny(), seed, problem=problem(), verbose=False)


def main(argv: list[str] | None = None) -> int:
    """Run the co-design into a run folder (``cases.sql``, ``summary.json``, plots)."""
    from daimyo_mdao.problems.run import script_main

    return script_main(problem(), Path("out") / "five-missions", __doc__.splitlines()[0], argv)


if __name__ == "__main__":
    sys.exit(main())
