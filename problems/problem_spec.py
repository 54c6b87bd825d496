"""A whole co-design problem as one frozen dataclass: the paper's tail-sitter, or your drone.

:class:`ProblemSpec` holds everything that defines a DAIMYO problem apart from the
code: the design variables with their bounds (and which are held fixed), what the
airframe is made of and carries, its actuator limits and airfoil, the missions (any
number, each a full :class:`~daimyo_mdao.components.trajectory.missions.MissionSpec`),
the emulator's stochasticity, the controller gains' bounds and a default budget.
:meth:`ProblemSpec.paper` is the paper's tail-sitter; ``problems/problem_file.py``
reads and writes the same as a TOML file (``daimyo problem --write FILE``), and every
command takes ``--problem FILE``.

The design evaluation (:mod:`~daimyo_mdao.problems.evaluation`), the outer problem
(:mod:`~daimyo_mdao.problems.daimyo_tailsitter`), the XDSM and the N2 are built from a
spec, so a fifth mission in the file is a fifth pair of blocks everywhere.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from daimyo_mdao.components.aero.prop_wash import PropWash
from daimyo_mdao.components.constants import PAPER_LIMITS, ActuatorLimits
from daimyo_mdao.components.design import (
    DESIGN_VARIABLE_NAMES,
    DESIGN_VARIABLES,
    GAIN_NAMES,
    GAINS,
    VariableSpec,
    preset_design,
    validate_design,
)
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.geometry.mass import MASS_MODELS, PAPER_MASS, MassParameters
from daimyo_mdao.components.trajectory.missions import (
    MISSION_NAMES,
    MISSIONS,
    MissionSpec,
    mission_stream_ids,
)
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.budget import Budget

__all__ = ["ProblemSpec", "problem_for"]

#: Free boundary entries a mission may leave to the pre-problem (see ``MissionSpec.boundary``).
FREE_ENTRIES: tuple[str, ...] = ("T", "V", "x_out", "z_out", "s_out")


def _check_spec_bounds(kind: str, spec: VariableSpec) -> None:
    if not (math.isfinite(spec.lower) and math.isfinite(spec.upper) and spec.lower < spec.upper):
        raise BadInputError(f"{kind} {spec.name}: bounds must be finite with lower < upper, got "
                            f"[{spec.lower:g}, {spec.upper:g}]")


def _check_mission(m: MissionSpec) -> None:
    if not m.name.isidentifier():
        raise BadInputError(f"mission name {m.name!r} must be an identifier (letters, digits, _)")
    if m.path not in ("hermite", "arc"):
        raise BadInputError(f"mission {m.name}: path must be 'hermite' or 'arc', got {m.path!r}")
    names = m.free_names
    if "T" not in names:
        raise BadInputError(f"mission {m.name}: the duration T must be a free entry")
    if len(set(names)) != len(names):
        raise BadInputError(f"mission {m.name}: a free entry is listed twice")
    bad = sorted(set(names) - set(FREE_ENTRIES))
    if bad:
        raise BadInputError(f"mission {m.name}: unknown free entr(y/ies) {', '.join(bad)}; "
                            f"choose from {', '.join(FREE_ENTRIES)}")
    if m.path == "arc" and (m.bank is None or "V" not in names):
        raise BadInputError(f"mission {m.name}: an arc needs a bank angle and a free speed V")
    for f in m.free:
        if not (math.isfinite(f.lower) and math.isfinite(f.upper) and f.lower < f.upper
                and f.lower <= f.initial <= f.upper):
            raise BadInputError(f"mission {m.name}: free entry {f.name} needs finite "
                                f"lower < upper and an initial value between them")
        if f.name == "T" and f.lower <= 0.0:
            raise BadInputError(f"mission {m.name}: the duration's lower bound must be > 0")
    for key in ("p_in", "v_in", "p_out", "v_out"):
        vals = getattr(m, key)
        if len(vals) != 3 or not all(math.isfinite(float(v)) for v in vals):
            raise BadInputError(f"mission {m.name}: {key} must be three finite numbers")


@dataclass(frozen=True)
class ProblemSpec:
    """A DAIMYO co-design problem (see the module notes).

    Parameters
    ----------
    name : str
        Problem name: the OpenMDAO problem's name (recorder folder ``<name>_out/``)
        and ``run.json``'s ``problem``.
    variables : tuple of VariableSpec
        The 12 design variables with their bounds (m, deg, -), in
        :data:`~daimyo_mdao.components.design.DESIGN_VARIABLE_NAMES` order.
    fixed : tuple of (str, float)
        Design variables held at a value (not optimised).
    mass_model : {"physical", "paper"}
        Inertia convention (see :mod:`~daimyo_mdao.components.geometry.mass`).
    mass : MassParameters
        Foam density, section area ratio and fixed masses.
    limits : ActuatorLimits
        Thrust and elevon limits.
    airfoil_file : str or None
        Airfoil coordinates (Selig format); None: the packaged MH45.
    missions : tuple of MissionSpec
        The missions every design flies, in order.
    disturbances : Disturbances
        Stochasticity of the reality emulator.
    gains : tuple of VariableSpec
        The six controller gains with the tuning's bounds.
    budget : Budget
        The default budget of a run of this problem (``--budget`` overrides it).
    baseline : tuple of (str, float)
        The reference design every run evaluates first and compares its Pareto designs
        with (default: the paper's baseline); within the bounds.
    prop_wash : PropWash
        The switch and the parameters of the propellers' slipstream over the elevons
        (:mod:`~daimyo_mdao.components.aero.prop_wash`; default off: the paper's model).
    stall : bool
        The stall model (:mod:`~daimyo_mdao.components.aero.stall`): leading-edge suction
        below the stall in the low-fidelity model, its loss beyond the stall in the
        reality emulator (default off: the paper's models). Its landings climb higher to
        brake: the paper's landing then needs ``z_out`` up to about 40 m
        (:meth:`with_stall`).
    """

    name: str = "daimyo_tailsitter"
    variables: tuple[VariableSpec, ...] = tuple(DESIGN_VARIABLES[n] for n in DESIGN_VARIABLE_NAMES)
    fixed: tuple[tuple[str, float], ...] = ()
    mass_model: str = "physical"
    mass: MassParameters = PAPER_MASS
    limits: ActuatorLimits = PAPER_LIMITS
    airfoil_file: str | None = None
    missions: tuple[MissionSpec, ...] = tuple(MISSIONS[n] for n in MISSION_NAMES)
    disturbances: Disturbances = field(default_factory=Disturbances)
    gains: tuple[VariableSpec, ...] = tuple(GAINS[n] for n in GAIN_NAMES)
    budget: Budget = field(default_factory=Budget.quick)
    baseline: tuple[tuple[str, float], ...] = tuple(preset_design("baseline").items())
    prop_wash: PropWash = PropWash()
    stall: bool = False

    def __post_init__(self) -> None:
        """Validate the whole problem (one ``BadInputError`` naming the first fault)."""
        if not self.name or not self.name.replace("-", "_").isidentifier():
            raise BadInputError(f"problem name {self.name!r} must be an identifier")
        if tuple(v.name for v in self.variables) != DESIGN_VARIABLE_NAMES:
            raise BadInputError("the design variables must be the 12 of the planform, "
                                f"in order: {', '.join(DESIGN_VARIABLE_NAMES)}")
        for v in self.variables:
            _check_spec_bounds("design variable", v)
        var = self.variable_map
        for n, value in self.fixed:
            if n not in var:
                raise BadInputError(f"fixed design variable {n!r} is not a design variable")
            s = var[n]
            if not (math.isfinite(value) and s.lower <= value <= s.upper):
                raise BadInputError(f"fixed design variable {n}={value:g} lies outside its "
                                    f"bounds [{s.lower:g}, {s.upper:g}]")
        if len(self.free_variables) == 0:
            raise BadInputError("every design variable is fixed: nothing to optimise")
        if self.mass_model not in MASS_MODELS:
            raise BadInputError(f"unknown mass model {self.mass_model!r}; choose "
                                f"{' or '.join(MASS_MODELS)}")
        if not self.missions:
            raise BadInputError("a problem needs at least one mission")
        names = [m.name for m in self.missions]
        if len(set(names)) != len(names):
            raise BadInputError(f"mission names must be unique, got {', '.join(names)}")
        for m in self.missions:
            _check_mission(m)
        base = dict(self.baseline)
        if sorted(base) != sorted(DESIGN_VARIABLE_NAMES):
            raise BadInputError("the baseline design needs the 12 design variables, "
                                f"{', '.join(DESIGN_VARIABLE_NAMES)}")
        try:
            self.validate_design(self.with_design(base))
        except BadInputError as exc:
            raise BadInputError(f"baseline design: {exc}") from None
        if not isinstance(self.prop_wash, PropWash):
            raise BadInputError("ProblemSpec.prop_wash must be a PropWash")
        if not isinstance(self.stall, bool):
            raise BadInputError("ProblemSpec.stall must be true or false")
        if tuple(g.name for g in self.gains) != GAIN_NAMES:
            raise BadInputError(f"the gains must be the six of the controller, in order: "
                                f"{', '.join(GAIN_NAMES)}")
        for g in self.gains:
            _check_spec_bounds("gain", g)
            if g.lower < 0.0:
                raise BadInputError(f"gain {g.name}: a negative lower bound makes the loop "
                                    "unstable (the gains multiply negative feedback)")

    # ---------------------------------------------------------------------- views
    @classmethod
    def paper(cls) -> "ProblemSpec":
        """Return the paper's tail-sitter (bounds, masses, limits, the four missions)."""
        return cls()

    @property
    def variable_map(self) -> dict[str, VariableSpec]:
        """Design variables by name."""
        return {v.name: v for v in self.variables}

    @property
    def fixed_values(self) -> dict[str, float]:
        """Fixed design variables by name."""
        return {n: float(v) for n, v in self.fixed}

    @property
    def free_variables(self) -> tuple[VariableSpec, ...]:
        """Design variables the optimiser moves."""
        fixed = self.fixed_values
        return tuple(v for v in self.variables if v.name not in fixed)

    @property
    def baseline_design(self) -> dict[str, float]:
        """The baseline design (the 12 variables, fixed ones imposed)."""
        return self.with_design(dict(self.baseline))

    @property
    def gain_bounds(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Lower and upper bounds of the six gains."""
        return tuple(g.lower for g in self.gains), tuple(g.upper for g in self.gains)

    @property
    def mission_names(self) -> tuple[str, ...]:
        """Names of the missions, in order."""
        return tuple(m.name for m in self.missions)

    @property
    def mission_ids(self) -> tuple[int, ...]:
        """Common-random-number keys of the missions (:func:`mission_stream_ids`)."""
        return mission_stream_ids(self.missions)

    def validate_design(self, design: Mapping[str, float], check_bounds: bool = True) -> None:
        """Refuse a design outside this problem's bounds or geometrically impossible."""
        validate_design(design, check_bounds=check_bounds, variables=self.variable_map)

    def with_design(self, design: Mapping[str, float]) -> dict[str, float]:
        """Return ``design`` with the fixed variables set to their values."""
        out = {n: float(design[n]) for n in DESIGN_VARIABLE_NAMES if n in design}
        out.update(self.fixed_values)
        return out

    def with_missions(self, names: Sequence[str]) -> "ProblemSpec":
        """Return the problem flying only these of its missions (in the given order)."""
        known = {m.name: m for m in self.missions}
        missing = [n for n in names if n not in known]
        if missing:
            raise BadInputError(f"unknown mission(s) {', '.join(missing)}; the problem has "
                                f"{', '.join(known)}")
        return self.replace(missions=tuple(known[n] for n in names))

    def with_prop_wash(self, enabled: bool | None) -> "ProblemSpec":
        """Return the problem with the prop-wash switch set (None: unchanged)."""
        if enabled is None or bool(enabled) == self.prop_wash.enabled:
            return self
        return self.replace(prop_wash=self.prop_wash.switched(bool(enabled)))

    def with_stall(self, enabled: bool | None, landing_height: float | None = 40.0
                   ) -> "ProblemSpec":
        """Return the problem with the stall model's switch set (None: unchanged).

        Parameters
        ----------
        enabled : bool or None
            The switch.
        landing_height : float or None
            With the stall model on, raise the upper bound of the ``landing`` mission's
            free ``z_out`` to at least this [m] (None: leave the missions as they are).
            With the leading-edge suction of attached flow the vehicle brakes less before
            the stall and sheds its speed by climbing: the paper's baseline's landing
            climbs 28.0 m (33.2 m when it ends near hover), beyond the paper's 20 m, and has
            no reference within it.

        Returns
        -------
        ProblemSpec
        """
        if enabled is None:
            return self
        out = self if bool(enabled) == self.stall else self.replace(stall=bool(enabled))
        if not (enabled and landing_height is not None):
            return out
        missions = []
        for m in out.missions:
            if m.name == "landing":
                free = tuple(dataclasses.replace(f, upper=max(f.upper, float(landing_height)))
                             if f.name == "z_out" else f for f in m.free)
                m = dataclasses.replace(m, free=free)
            missions.append(m)
        return out.replace(missions=tuple(missions))

    def replace(self, **changes: Any) -> "ProblemSpec":
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def problem_for(problem: ProblemSpec | None = None,
                missions: Sequence[str] | None = None) -> ProblemSpec:
    """Return ``problem`` (default: the paper's), flying only ``missions`` if given."""
    problem = ProblemSpec.paper() if problem is None else problem
    return problem if missions is None else problem.with_missions(missions)
