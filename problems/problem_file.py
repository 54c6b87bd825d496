"""The problem file: a :class:`~daimyo_mdao.problems.problem_spec.ProblemSpec` as TOML.

``daimyo problem --write FILE`` writes the paper's tail-sitter; edit it and pass
``--problem FILE`` to any command. Layout (angles in degrees, everything else SI)::

    [problem]                  name, mass_model ("physical" or "paper"), airfoil ("" = MH45)
    [design_variables.<name>]  lower, upper and, to hold it, fixed = <value>  (12 tables)
    [vehicle]                  foam_density, section_area_ratio, avionics_mass,
                               propulsion_mass, thrust_min, thrust_max, elevon_limit,
                               prop_wash (true/false), propeller_diameter,
                               immersed_span_fraction, wake_factor, stall (true/false:
                               the stall model; without a [missions.landing] table it
                               also lets the landing climb to 40 m)
    [missions.<name>]          description, path ("hermite" or "arc"), p_in, v_in,
                               p_out, v_out, psi_in, psi_out, bank, altitude
    [missions.<name>.free.<entry>]  lower, upper, initial, units, desc
                               (entries: T always; V, x_out, z_out, s_out as needed)
    [disturbances]             the fields of ``Disturbances``
    [gains.<name>]             lower, upper  (the six gains)
    [budget]                   the fields of ``Budget``
    [baseline]                 the reference design every run evaluates (12 values)

A bad file is refused with one :class:`~daimyo_mdao.errors.BadInputError` naming the
table and the key (the command line prints ``error: ...`` and exits 2, nothing is
written).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

from daimyo_mdao.components.aero.prop_wash import PropWash
from daimyo_mdao.components.constants import ActuatorLimits
from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, GAIN_NAMES, VariableSpec
from daimyo_mdao.components.flight.disturbances import Disturbances
from daimyo_mdao.components.geometry.mass import MassParameters
from daimyo_mdao.components.trajectory.missions import FreeVariable, MissionSpec
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.problems.budget import Budget
from daimyo_mdao.problems.problem_spec import ProblemSpec

__all__ = ["load_problem", "problem_from_dict", "problem_to_dict", "to_toml", "write_problem"]

_TOP = ("problem", "design_variables", "vehicle", "missions", "disturbances", "gains", "budget",
        "baseline")
_MASS = ("foam_density", "section_area_ratio", "avionics_mass", "propulsion_mass")
#: ``[vehicle]`` keys of the prop wash (``PropWash`` fields; the switch is ``prop_wash``).
_PROP_WASH = ("propeller_diameter", "immersed_span_fraction", "wake_factor")
_MISSION_ANGLES = ("psi_in", "psi_out", "bank")
_ANGLE_DISTURBANCES = ("initial_attitude", "noise_attitude")


# ------------------------------------------------------------------------------ write
def _deg(rad: float) -> float:
    """Degrees rounded to 12 digits (a file shows 15.0, not 14.999999999999998)."""
    return float(f"{math.degrees(rad):.12g}")


def problem_to_dict(spec: ProblemSpec) -> dict[str, Any]:
    """Return the problem as the nested tables of the file (degrees for angles)."""
    fixed = spec.fixed_values
    dvs = {}
    for v in spec.variables:
        t: dict[str, Any] = {"lower": v.lower, "upper": v.upper}
        if v.name in fixed:
            t["fixed"] = fixed[v.name]
        dvs[v.name] = t
    missions = {}
    for m in spec.missions:
        t = {"description": m.description, "path": m.path, "p_in": list(m.p_in),
             "v_in": list(m.v_in), "p_out": list(m.p_out), "v_out": list(m.v_out),
             "psi_in": _deg(m.psi_in), "psi_out": _deg(m.psi_out),
             "altitude": m.altitude}
        if m.bank is not None:
            t["bank"] = _deg(m.bank)
        t["free"] = {f.name: {"lower": f.lower, "upper": f.upper, "initial": f.initial,
                              "units": f.units, "desc": f.desc} for f in m.free}
        missions[m.name] = t
    dist = dataclasses.asdict(spec.disturbances)
    for k in _ANGLE_DISTURBANCES:
        dist[k] = _deg(dist[k])
    dist["cog_offset"] = list(dist["cog_offset"])
    return {
        "problem": {"name": spec.name, "mass_model": spec.mass_model,
                    "airfoil": spec.airfoil_file or ""},
        "design_variables": dvs,
        "vehicle": {**{k: getattr(spec.mass, k) for k in _MASS},
                    "thrust_min": spec.limits.thrust_min, "thrust_max": spec.limits.thrust_max,
                    "elevon_limit": _deg(spec.limits.elevon),
                    "prop_wash": spec.prop_wash.enabled,
                    **{k: getattr(spec.prop_wash, k) for k in _PROP_WASH},
                    "stall": spec.stall},
        "missions": missions,
        "disturbances": dist,
        "gains": {g.name: {"lower": g.lower, "upper": g.upper} for g in spec.gains},
        "budget": spec.budget.to_dict(),
        "baseline": dict(spec.baseline),
    }


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(tables: dict[str, Any], header: str = "") -> str:
    """Write nested dictionaries of scalars and lists as TOML (tables for nested dicts)."""
    lines = [f"# {ln}" for ln in header.splitlines()]

    def emit(prefix: str, table: dict[str, Any]) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in table.items() if isinstance(v, dict)}
        if scalars or not subs:
            lines.append("")
            lines.append(f"[{prefix}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in subs.items():
            emit(f"{prefix}.{k}", v)

    for k, v in tables.items():
        emit(k, v)
    return "\n".join(lines).lstrip("\n") + "\n"


def write_problem(spec: ProblemSpec, path: str | Path) -> Path:
    """Write a problem file (see the module notes); return its path."""
    path = Path(path)
    header = (f"DAIMYO problem file: {spec.name}. Angles in degrees, everything else SI.\n"
              "Edit and pass to any command with --problem FILE (daimyo problem --help).")
    path.write_text(to_toml(problem_to_dict(spec), header))
    return path


# ------------------------------------------------------------------------------- read
def _table(data: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    v = data.get(key, {})
    if not isinstance(v, dict):
        raise BadInputError(f"problem file: [{where}] must be a table")
    return v


def _keys(table: dict[str, Any], allowed: tuple[str, ...] | set[str], where: str) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise BadInputError(f"problem file: unknown key(s) in [{where}]: {', '.join(unknown)}; "
                            f"known: {', '.join(sorted(allowed))}")


def _num(table: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    if key not in table:
        if default is None:
            raise BadInputError(f"problem file: [{where}] needs {key}")
        return float(default)
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise BadInputError(f"problem file: [{where}] {key} must be a finite number, got {v!r}")
    return float(v)


def _vec(table: dict[str, Any], key: str, where: str, default) -> tuple[float, float, float]:
    v = table.get(key, list(default))
    if (not isinstance(v, list) or len(v) != 3
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v)):
        raise BadInputError(f"problem file: [{where}] {key} must be a list of 3 numbers")
    return tuple(float(x) for x in v)


def _str(table: dict[str, Any], key: str, where: str, default: str) -> str:
    v = table.get(key, default)
    if not isinstance(v, str):
        raise BadInputError(f"problem file: [{where}] {key} must be a string, got {v!r}")
    return v


def _bounded(section: dict[str, Any], defaults: tuple[VariableSpec, ...], kind: str,
             allow_fixed: bool) -> tuple[tuple[VariableSpec, ...], tuple[tuple[str, float], ...]]:
    names = [d.name for d in defaults]
    _keys(section, set(names), kind)
    out, fixed = [], []
    for d in defaults:
        t = section.get(d.name, {})
        where = f"{kind}.{d.name}"
        if not isinstance(t, dict):
            raise BadInputError(f"problem file: [{where}] must be a table")
        _keys(t, ("lower", "upper", "fixed") if allow_fixed else ("lower", "upper"), where)
        out.append(dataclasses.replace(d, lower=_num(t, "lower", where, d.lower),
                                       upper=_num(t, "upper", where, d.upper)))
        if "fixed" in t:
            fixed.append((d.name, _num(t, "fixed", where)))
    return tuple(out), tuple(fixed)


def _mission(name: str, t: Any, base: MissionSpec | None) -> MissionSpec:
    where = f"missions.{name}"
    if not isinstance(t, dict):
        raise BadInputError(f"problem file: [{where}] must be a table")
    _keys(t, ("description", "path", "p_in", "v_in", "p_out", "v_out", "psi_in", "psi_out",
              "bank", "altitude", "free"), where)
    zero = (0.0, 0.0, 0.0)

    def get(attr, default):
        return getattr(base, attr) if base is not None else default

    free_t = t.get("free", None)
    if free_t is None:
        if base is None:
            raise BadInputError(f"problem file: [{where}] needs [{where}.free] tables (T at "
                                "least)")
        free = base.free
    else:
        if not isinstance(free_t, dict):
            raise BadInputError(f"problem file: [{where}.free] must be a table")
        free = []
        for fname, ft in free_t.items():
            fw = f"{where}.free.{fname}"
            if not isinstance(ft, dict):
                raise BadInputError(f"problem file: [{fw}] must be a table")
            _keys(ft, ("lower", "upper", "initial", "units", "desc"), fw)
            lo, hi = _num(ft, "lower", fw), _num(ft, "upper", fw)
            free.append(FreeVariable(fname, lo, hi, _num(ft, "initial", fw, 0.5 * (lo + hi)),
                                     _str(ft, "units", fw, "s" if fname == "T" else ""),
                                     _str(ft, "desc", fw, fname)))
        free = tuple(free)
    bank = t.get("bank", None if get("bank", None) is None else math.degrees(base.bank))
    if bank is not None:
        bank = math.radians(_num({"bank": bank}, "bank", where))
    return MissionSpec(
        name=name, description=_str(t, "description", where, get("description", name)),
        path=_str(t, "path", where, get("path", "hermite")),
        p_in=_vec(t, "p_in", where, get("p_in", zero)), v_in=_vec(t, "v_in", where,
                                                                  get("v_in", zero)),
        p_out=_vec(t, "p_out", where, get("p_out", zero)),
        v_out=_vec(t, "v_out", where, get("v_out", zero)),
        psi_in=math.radians(_num(t, "psi_in", where, math.degrees(get("psi_in", 0.0)))),
        psi_out=math.radians(_num(t, "psi_out", where, math.degrees(get("psi_out", 0.0)))),
        free=free, bank=bank, altitude=_num(t, "altitude", where, get("altitude", 0.0)))


def _prop_wash(table: dict[str, Any], base: PropWash) -> PropWash:
    """Read the ``[vehicle]`` prop-wash switch and parameters (missing ones keep ``base``'s)."""
    enabled = table.get("prop_wash", base.enabled)
    if not isinstance(enabled, bool):
        raise BadInputError(f"problem file: [vehicle] prop_wash must be true or false, "
                            f"got {enabled!r}")
    vals = {k: _num(table, k, "vehicle", getattr(base, k)) for k in _PROP_WASH}
    try:
        return PropWash(enabled=enabled, **vals)
    except BadInputError as exc:
        raise BadInputError(f"problem file: [vehicle] {exc}") from None


def problem_from_dict(data: dict[str, Any], base: ProblemSpec | None = None) -> ProblemSpec:
    """Build a problem from the file's tables; missing entries keep ``base``'s (the paper's).

    Parameters
    ----------
    data : dict
        The parsed TOML.
    base : ProblemSpec, optional
        Defaults for what the file leaves out (default :meth:`ProblemSpec.paper`).

    Returns
    -------
    ProblemSpec

    Raises
    ------
    BadInputError
        Naming the table and key at fault.
    """
    base = ProblemSpec.paper() if base is None else base
    _keys(data, _TOP, "top level")
    p = _table(data, "problem", "problem")
    _keys(p, ("name", "mass_model", "airfoil"), "problem")
    variables, fixed = _bounded(_table(data, "design_variables", "design_variables"),
                                base.variables, "design_variables", allow_fixed=True)
    if "design_variables" not in data:
        fixed = base.fixed
    gains, _ = _bounded(_table(data, "gains", "gains"), base.gains, "gains", allow_fixed=False)
    v = _table(data, "vehicle", "vehicle")
    _keys(v, (*_MASS, "thrust_min", "thrust_max", "elevon_limit", "prop_wash", *_PROP_WASH,
              "stall"), "vehicle")
    stall = v.get("stall", base.stall)
    if not isinstance(stall, bool):
        raise BadInputError(f"problem file: [vehicle] stall must be true or false, got {stall!r}")
    mass = MassParameters(**{k: _num(v, k, "vehicle", getattr(base.mass, k)) for k in _MASS})
    limits = ActuatorLimits(
        thrust_min=_num(v, "thrust_min", "vehicle", base.limits.thrust_min),
        thrust_max=_num(v, "thrust_max", "vehicle", base.limits.thrust_max),
        elevon=math.radians(_num(v, "elevon_limit", "vehicle", math.degrees(base.limits.elevon))))
    prop_wash = _prop_wash(v, base.prop_wash)
    ms = _table(data, "missions", "missions")
    known = {m.name: m for m in base.missions}
    missions = (tuple(_mission(n, t, known.get(n)) for n, t in ms.items()) if ms
                else base.missions)
    d = _table(data, "disturbances", "disturbances")
    dfields = {f.name for f in dataclasses.fields(Disturbances)}
    _keys(d, dfields, "disturbances")
    dist_vals = dataclasses.asdict(base.disturbances)
    for k, val in d.items():
        if k == "cog_offset":
            dist_vals[k] = _vec(d, k, "disturbances", dist_vals[k])
        else:
            x = _num(d, k, "disturbances")
            dist_vals[k] = math.radians(x) if k in _ANGLE_DISTURBANCES else x
    b = _table(data, "budget", "budget")
    budget = Budget.from_mapping(b, where="problem file [budget]") if b else base.budget
    bl = _table(data, "baseline", "baseline")
    _keys(bl, set(DESIGN_VARIABLE_NAMES), "baseline")
    baseline = tuple((n, _num(bl, n, "baseline", dict(base.baseline)[n]))
                     for n in DESIGN_VARIABLE_NAMES)
    airfoil = _str(p, "airfoil", "problem", base.airfoil_file or "")
    spec = ProblemSpec(
        name=_str(p, "name", "problem", base.name), variables=variables, fixed=fixed,
        mass_model=_str(p, "mass_model", "problem", base.mass_model), mass=mass, limits=limits,
        airfoil_file=airfoil or None, missions=missions,
        disturbances=Disturbances(**dist_vals), gains=gains, budget=budget, baseline=baseline,
        prop_wash=prop_wash, stall=False)
    # the stall model's landing climbs higher; a file's own landing table keeps its bounds
    return spec.with_stall(stall, landing_height=None if "landing" in ms else 40.0)


def load_problem(path: str | Path) -> ProblemSpec:
    """Read a problem file (see the module notes).

    Raises
    ------
    BadInputError
        Unreadable file, not TOML, or a bad table or key (named in the message).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise BadInputError(f"cannot read problem file {str(path)!r}: "
                            f"{exc.strerror or exc}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise BadInputError(f"problem file {str(path)!r} is not valid TOML: {exc}") from None
    try:
        spec = problem_from_dict(data)
    except BadInputError as exc:  # name the file in every message
        text = str(exc).removeprefix("problem file: ")
        raise BadInputError(f"problem file {str(path)!r}: {text}") from None
    if spec.airfoil_file and not Path(spec.airfoil_file).is_absolute():
        spec = spec.replace(airfoil_file=str((path.parent / spec.airfoil_file).resolve()))
    if spec.airfoil_file:
        from daimyo_mdao.components.aero.airfoil import load_airfoil

        try:  # a bad airfoil is bad input now, not an aero failure of every design later
            load_airfoil(spec.airfoil_file)
        except BadInputError as exc:
            raise BadInputError(f"problem file {str(path)!r} [problem] airfoil: {exc}") from None
    return spec


#: Names the paper's design variables and gains in the file's order (for the help text).
TABLES_HELP = {"design_variables": DESIGN_VARIABLE_NAMES, "gains": GAIN_NAMES}
