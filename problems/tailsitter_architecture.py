r"""The DAIMYO architecture of the tail-sitter as data: the paper's XDSM (Fig. XDSM2).

:data:`TAILSITTER_ARCHITECTURE` lists the blocks, the data passed between them
and the process order of the nested co-design. The outer model of
``problems/daimyo_tailsitter.py`` names its top-level subsystems with
:func:`outer_subsystem_names` (and the BO driver is the block ``bo``), and
``xdsm/make_xdsm.py`` draws the XDSM from the same object, so a test can check
that the model and the diagram hold the same blocks.

Process (step numbers as in the block labels):

0. ``bo``: outer multi-objective Bayesian optimisation of the conceptual design
   problem (CDP) over the 12 design variables (Sobol DoE first); the mean and
   variance objectives and the failure probability are modelled with Gaussian
   processes (hence the hats, as in the paper's caption).
1. ``geometry``: planform, mass, centre of gravity, inertia, lever arms.
2. ``aero``: AVL analysis: phi-theory coefficients K of the low-fidelity model
   at the trimmed best-L/D point, and the kriging (GPI) surrogates
   :math:`\hat C` of the six pi-theory coefficients for the emulator.
3. ``bc_<mission>``: boundary-condition pre-problem of each mission (time span,
   end velocities and rates of a cubic flat output of least thrust).
4. ``ocp_<mission>``: flatness-based trajectory OCP of each mission on the
   low-fidelity model: reference state and input.
   The four missions are independent (steps 3-4 run side by side).
5. ``tuning``: feedback control problem (FCP): an inner single-objective BO
   over the six gains, each candidate flown in the emulator over Monte Carlo
   disturbance samples (emulator and UP inside the block).
6. ``flight``: the tuned gains flown closed loop in the emulator, all missions
   times all disturbance samples: per-sample thrust integrals.
7. ``up``: uncertainty propagation: sample mean and variance of the summed
   thrust integral, the two CDP objectives, back to ``bo`` (step 8).

A failure in any of steps 3-7 (no feasible trajectory, no gains that fly,
non-finite integrals) raises ``om.AnalysisError`` and the BO records a failed
design for its classifier; the diagram shows it on the ``up -> bo`` flow.
"""

from __future__ import annotations

from typing import Sequence

from daimyo_mdao.architecture import Architecture, Block, DataFlow
from daimyo_mdao.components.trajectory.missions import MISSION_NAMES

_MISSION_TEXT = {"cruise": "cruise", "turn": "turn", "takeoff": "take-off", "landing": "landing"}

#: Name of the block standing for the outer driver.
DRIVER_BLOCK = "bo"
#: Class name the outer problem's driver has.
DRIVER_CLASS = "DaimyoBODriver"


def mission_subsystem_names(mission: str, missions: Sequence[str] = MISSION_NAMES
                            ) -> tuple[str, str]:
    """Return the names of the BC pre-problem and the OCP subsystems of one mission.

    Parameters
    ----------
    mission : str
        One of ``missions``.
    missions : sequence of str
        The problem's missions (default: the paper's four).

    Returns
    -------
    tuple of str
        ``("bc_<mission>", "ocp_<mission>")``.

    Raises
    ------
    KeyError
        For an unknown mission name.
    """
    if mission not in missions:
        raise KeyError(f"unknown mission {mission!r}; choose one of {', '.join(missions)}")
    return f"bc_{mission}", f"ocp_{mission}"


_LF_COEFFS = r"K_\text{L}, K_\text{D}, K_\phi, K_\theta, K_\psi"
_MASS_PROPS = r"m, \mathbf{I}, l^\text{T}_y"
_SURROGATES = (
    r"\hat{C}_\text{X}, \hat{C}_\text{Y}, \hat{C}_\text{Z},",
    r"\hat{C}_\phi, \hat{C}_\theta, \hat{C}_\psi,",
    _LF_COEFFS,
)
_SAMPLES = r"\boldsymbol{\epsilon}_i,\ i = 1 \ldots N"


def _reference(mission: str) -> str:
    sup = _MISSION_TEXT.get(mission, mission.replace("_", " "))
    return (
        rf"\boldsymbol{{\xi}}^\text{{{sup}}}_*, \boldsymbol{{\upsilon}}^\text{{{sup}}}_*"
    )


def architecture_for(missions: Sequence[str] = MISSION_NAMES) -> Architecture:
    """Return the DAIMYO architecture of a problem with these missions (its XDSM and model).

    Parameters
    ----------
    missions : sequence of str
        Mission names, in order (a problem file's ``[missions.<name>]`` tables).

    Returns
    -------
    Architecture
        One BC and one OCP block per mission, the rest as in the paper.
    """
    missions = tuple(missions)
    blocks = [
        Block(DRIVER_BLOCK, (r"0, 8 \to 1:", r"\text{Outer BO (CDP)}",
                             r"\hat{\mathbb{E}}, \hat{\mathbb{V}}, \hat{p}_\text{fail}"),
              "optimization"),
        Block("geometry", (r"1:", r"\text{Geometry and mass}"), "function"),
        Block("aero", (r"2:", r"\text{AVL aerodynamics}",
                       r"\phi\text{-theory fit, GPI surrogates}"), "function"),
    ]
    for mission in missions:
        bc, ocp = mission_subsystem_names(mission, missions)
        text = _MISSION_TEXT.get(mission, mission.replace("_", " "))
        blocks.append(Block(bc, (r"3:", r"\text{BC pre-problem,}", rf"\text{{{text}}}"),
                            "suboptimization"))
        blocks.append(Block(ocp, (r"4:", r"\text{Flat OCP,}", rf"\text{{{text}}}"),
                            "suboptimization"))
    blocks += [
        Block("tuning", (r"5:", r"\text{Control tuning (FCP)}",
                         r"\text{BO over } \mathbf{k}\text{: emulator + UP}"),
              "suboptimization"),
        Block("flight", (r"6:", r"\text{Emulator flights}",
                         r"\mathcal{F}_\text{HF}, \boldsymbol{\pi}(\cdot|\mathbf{k}_*)"),
              "function"),
        Block("up", (r"7:", r"\text{UP (Monte Carlo)}"), "function"),
    ]

    flows = [
        DataFlow(None, DRIVER_BLOCK, r"\mathbf{D}^{(0)} \subset \mathcal{D}"),
        DataFlow(DRIVER_BLOCK, "geometry", r"\mathbf{d}"),
        DataFlow(DRIVER_BLOCK, "aero", r"f_\text{con}"),
        DataFlow("geometry", "aero", (r"x, y, z, c, \gamma \text{ of the sections}",
                                      r"S, b, c, x_\text{cog}")),
        DataFlow(DRIVER_BLOCK, None, (r"\mathbf{D}_*, \mathcal{P}",)),
    ]
    for mission in missions:
        bc, ocp = mission_subsystem_names(mission, missions)
        flows += [
            DataFlow(None, bc, (r"\mathbf{p}_\text{in}, \mathbf{q}_\text{in},",
                                r"\mathbf{p}_\text{out}, \mathbf{q}_\text{out}")),
            DataFlow("geometry", bc, _MASS_PROPS),
            DataFlow("geometry", ocp, _MASS_PROPS),
            DataFlow("aero", bc, _LF_COEFFS),
            DataFlow("aero", ocp, _LF_COEFFS),
            DataFlow(bc, ocp, (r"T, \mathbf{v}_\text{in}, \mathbf{v}_\text{out},",
                               r"\boldsymbol{\Omega}_\text{in}, \boldsymbol{\Omega}_\text{out}")),
            DataFlow(ocp, "tuning", _reference(mission)),
            DataFlow(ocp, "flight", _reference(mission)),
            DataFlow(ocp, None, _reference(mission)),
        ]
    flows += [
        DataFlow(None, "tuning", (_SAMPLES, r"\mathbf{k} \in \mathcal{K}")),
        DataFlow(None, "flight", _SAMPLES),
        DataFlow("geometry", "tuning", _MASS_PROPS),
        DataFlow("geometry", "flight", _MASS_PROPS),
        DataFlow("aero", "tuning", _SURROGATES),
        DataFlow("aero", "flight", _SURROGATES),
        DataFlow("tuning", "flight", r"\mathbf{k}_*"),
        DataFlow("tuning", None, r"\mathbf{k}_*"),
        DataFlow("flight", "up", (r"L(\mathbf{d}|\boldsymbol{\epsilon}_i) = "
                                  r"\int_0^T l_\text{CDP}\, \mathrm{d}t,",
                                  r"\text{all missions}, i = 1 \ldots N")),
        DataFlow("up", DRIVER_BLOCK, (r"\mathbb{E}_{\boldsymbol{\epsilon}}[L], "
                                      r"\mathbb{V}_{\boldsymbol{\epsilon}}[L]",
                                      r"\text{(or failed design)}")),
    ]

    chains: list[tuple[str, ...]] = [(DRIVER_BLOCK, "geometry", "aero")]
    for mission in missions:
        bc, ocp = mission_subsystem_names(mission, missions)
        chains.append(("aero", bc, ocp, "tuning"))
    chains.append(("tuning", "flight", "up", DRIVER_BLOCK))

    return Architecture(
        blocks=tuple(blocks), flows=tuple(flows), process_chains=tuple(chains),
        driver=DRIVER_BLOCK, driver_class=DRIVER_CLASS,
        title="DAIMYO first-time-right dynamic design of a tail-sitter",
    )


#: The DAIMYO tail-sitter architecture (blocks in execution order).
TAILSITTER_ARCHITECTURE: Architecture = architecture_for(MISSION_NAMES)


def outer_subsystem_names(missions: Sequence[str] = MISSION_NAMES) -> tuple[str, ...]:
    """Return the names of the outer model's top-level subsystems, in execution order.

    ``build_problem`` adds its subsystems under exactly these names (the driver
    block ``bo`` is the problem's driver, not a subsystem).

    Parameters
    ----------
    missions : sequence of str
        The problem's missions (default: the paper's four).

    Returns
    -------
    tuple of str
        ``geometry, aero, bc_cruise, ocp_cruise, ..., ocp_landing, tuning, flight, up``.
    """
    return architecture_for(missions).subsystem_names
