"""The tail-sitter's design variables, gains, presets and the rules a design must obey.

Names, units and bounds are those of the paper's Table of variables
(``paper_tables.json``; angles in degrees at the user-facing edge, as printed).
Every design that enters a model or the command line goes through
:func:`validate_design` first, so nothing downstream (AVL in particular, which
hangs on degenerate geometry) ever sees an impossible wing.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from daimyo_mdao.errors import BadInputError
from daimyo_mdao.resources import paper_tables


@dataclass(frozen=True)
class VariableSpec:
    """One design variable: name, unit, paper bounds and meaning."""

    name: str
    units: str
    lower: float
    upper: float
    desc: str


_DESC = {
    "c_sym": "Chord at the symmetry plane",
    "c_fus": "Chord at the fuselage-to-wing section",
    "c_tip": "Chord at the wing tip",
    "x_fus": "Leading-edge x of the fuselage section (aft of the symmetry LE)",
    "x_tip": "Leading-edge x of the tip section (aft of the symmetry LE)",
    "y_fus": "Spanwise station of the fuselage section",
    "y_tip": "Spanwise station of the tip (half span)",
    "z_fus": "Leading-edge z of the fuselage section",
    "z_tip": "Leading-edge z of the tip section",
    "gamma_fus": "Twist of the fuselage section relative to the symmetry chord",
    "gamma_tip": "Twist of the tip section relative to the symmetry chord",
    "f_con": "Chord fraction at which the elevon hinge sits",
    "kq_p": "Attitude-loop proportional gain",
    "kq_d": "Attitude-loop derivative (rate) gain",
    "kq_i": "Attitude-loop integral gain",
    "kp_p": "Position-loop proportional gain",
    "kp_d": "Position-loop derivative (velocity) gain",
    "kp_i": "Position-loop integral gain",
}

_UNITS = {
    "c_sym": "m", "c_fus": "m", "c_tip": "m", "x_fus": "m", "x_tip": "m", "y_fus": "m",
    "y_tip": "m", "z_fus": "m", "z_tip": "m", "gamma_fus": "deg", "gamma_tip": "deg",
    "f_con": None,
}

#: The 12 design variables, in the paper's order.
DESIGN_VARIABLE_NAMES: tuple[str, ...] = (
    "c_sym", "c_fus", "c_tip", "x_fus", "x_tip", "y_fus", "y_tip",
    "z_fus", "z_tip", "gamma_fus", "gamma_tip", "f_con",
)

#: The six controller gains, in the paper's order.
GAIN_NAMES: tuple[str, ...] = ("kq_p", "kq_d", "kq_i", "kp_p", "kp_d", "kp_i")

#: Preset names accepted by ``--design``.
PRESETS: tuple[str, ...] = ("baseline", "design1")


def _specs(names: tuple[str, ...]) -> dict[str, VariableSpec]:
    tab = paper_tables()["variables"]
    return {
        n: VariableSpec(n, _UNITS.get(n), float(tab["lower"][n]), float(tab["upper"][n]), _DESC[n])
        for n in names
    }


#: Specification of each design variable (paper bounds).
DESIGN_VARIABLES: dict[str, VariableSpec] = _specs(DESIGN_VARIABLE_NAMES)

#: Specification of each gain (paper bounds).
GAINS: dict[str, VariableSpec] = _specs(GAIN_NAMES)


def preset_design(name: str) -> dict[str, float]:
    """Return the 12 design variables of a preset (``baseline`` or ``design1``).

    Parameters
    ----------
    name : str
        Preset name.

    Returns
    -------
    dict
        Variable name to value (m, deg, -).
    """
    if name not in PRESETS:
        raise BadInputError(f"unknown design preset {name!r}; choose one of {', '.join(PRESETS)}")
    col = paper_tables()["variables"][name]
    return {n: float(col[n]) for n in DESIGN_VARIABLE_NAMES}


#: The project's gain set for the baseline: tuned in the reality emulator (HF surrogates,
#: physical mass model, default disturbances; FCP of the paper budget, N = 16, seed 0).
#: ``daimyo fly`` flies it by default and the tuning starts from it. The paper's printed
#: gains (:func:`preset_gains`) were tuned in the paper's own emulator.
TUNED_GAINS: dict[str, float] = dict(zip(GAIN_NAMES, (1294.0, 12.5, 2000.0, 0.51, 0.13, 0.0)))

#: Names :func:`load_gains` accepts besides a file.
GAIN_PRESETS: tuple[str, ...] = ("tuned", "paper", *PRESETS)


def sobol_designs(count: int, seed: int = 0) -> list[dict[str, float]]:
    """Return the first ``count`` designs of the outer BO's initial design (its Sobol DoE).

    The points ``DaimyoBODriver`` evaluates first for this ``seed`` over the paper's
    bounds (its ``_sobol``): what the benchmarks and tests call "Sobol design k".

    Parameters
    ----------
    count : int
        Designs wanted.
    seed : int
        The run's seed.

    Returns
    -------
    list of dict
        The 12 design variables of each.
    """
    import warnings

    import numpy as np
    from scipy.stats import qmc

    sampler = qmc.Sobol(len(DESIGN_VARIABLE_NAMES), scramble=True,
                        rng=np.random.default_rng([seed, 0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u = sampler.random(count)
    lo = np.array([DESIGN_VARIABLES[n].lower for n in DESIGN_VARIABLE_NAMES])
    hi = np.array([DESIGN_VARIABLES[n].upper for n in DESIGN_VARIABLE_NAMES])
    return [dict(zip(DESIGN_VARIABLE_NAMES, (lo + r * (hi - lo)).tolist())) for r in u]


def preset_gains(name: str) -> dict[str, float]:
    """Return the paper's printed gains of a preset (``baseline`` or ``design1``)."""
    if name not in PRESETS:
        raise BadInputError(f"unknown gain preset {name!r}; choose one of {', '.join(PRESETS)}")
    col = paper_tables()["variables"][name]
    return {n: float(col[n]) for n in GAIN_NAMES}


def _read_json_object(path: Path, what: str) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BadInputError(f"cannot read {what} file {str(path)!r}: {exc.strerror}") from None
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BadInputError(f"{what} file {str(path)!r} is not valid JSON: {exc.msg}") from None
    if not isinstance(obj, dict):
        raise BadInputError(f"{what} file {str(path)!r} must hold a JSON object")
    return obj


def _as_float_map(obj: Mapping[str, Any], names: tuple[str, ...], what: str) -> dict[str, float]:
    unknown = sorted(set(obj) - set(names))
    missing = [n for n in names if n not in obj]
    if unknown:
        raise BadInputError(f"unknown {what} variable(s): {', '.join(unknown)}; the "
                            f"{what} variables are {', '.join(names)}")
    if missing:
        raise BadInputError(f"missing {what} variable(s): {', '.join(missing)}")
    out = {}
    for n in names:
        v = obj[n]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise BadInputError(f"{what} variable {n} must be a number, got {v!r}")
        out[n] = float(v)
    return out


def load_design(spec: str | Path, check_bounds: bool = True,
                variables: Mapping[str, VariableSpec] | None = None) -> dict[str, float]:
    """Load and validate a design: a preset name or a JSON file of the 12 variables.

    Parameters
    ----------
    spec : str or Path
        ``baseline``, ``design1`` or the path of a JSON object with the 12
        design variables by name (m, deg, -). Unknown or missing keys are errors.
    check_bounds : bool
        Also enforce the bounds (default True).
    variables : mapping, optional
        Specifications and bounds (default: the paper's, :data:`DESIGN_VARIABLES`).

    Returns
    -------
    dict
        The validated design.
    """
    if isinstance(spec, str) and spec in PRESETS:
        design = preset_design(spec)
    else:
        path = Path(spec)
        if not path.suffix and not path.exists():
            raise BadInputError(
                f"unknown design preset {str(spec)!r}; choose one of {', '.join(PRESETS)} "
                "or give a JSON file"
            )
        design = _as_float_map(_read_json_object(path, "design"), DESIGN_VARIABLE_NAMES, "design")
    validate_design(design, check_bounds=check_bounds, variables=variables)
    return design


def load_gains(spec: str | Path) -> dict[str, float]:
    """Load controller gains: a preset name or a JSON file of the six gains.

    Parameters
    ----------
    spec : str or Path
        ``tuned`` (:data:`TUNED_GAINS`, the project's set for the baseline),
        ``baseline``/``paper`` (the paper's printed baseline gains), ``design1`` or a
        JSON file with ``kq_p kq_d kq_i kp_p kp_d kp_i``.

    Returns
    -------
    dict
        The validated gains.
    """
    if isinstance(spec, str) and spec == "tuned":
        gains = dict(TUNED_GAINS)
    elif isinstance(spec, str) and spec in ("paper", *PRESETS):
        gains = preset_gains("baseline" if spec == "paper" else spec)
    else:
        gains = _as_float_map(_read_json_object(Path(spec), "gains"), GAIN_NAMES, "gain")
    for n, v in gains.items():
        s = GAINS[n]
        if not math.isfinite(v):
            raise BadInputError(f"gain {n} is not finite ({v})")
        if not s.lower <= v <= s.upper:
            raise BadInputError(f"gain {n}={v:g} is outside its bounds [{s.lower:g}, {s.upper:g}]")
    return gains


def validate_design(design: Mapping[str, float], check_bounds: bool = True,
                    variables: Mapping[str, VariableSpec] | None = None) -> None:
    """Refuse a design that is non-finite, out of bounds or geometrically impossible.

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    check_bounds : bool
        Also enforce the bounds (default True). The geometric rules always apply.
    variables : mapping, optional
        The variables' specifications and bounds (default :data:`DESIGN_VARIABLES`,
        the paper's; a problem file gives its own).

    Raises
    ------
    BadInputError
        Naming the variable and the rule it breaks.
    """
    for n in DESIGN_VARIABLE_NAMES:
        if n not in design:
            raise BadInputError(f"missing design variable: {n}")
        v = float(design[n])
        if not math.isfinite(v):
            raise BadInputError(f"design variable {n} is not finite ({v})")
    if check_bounds:
        for n, s in (DESIGN_VARIABLES if variables is None else variables).items():
            v = float(design[n])
            tol = 1e-9 * max(1.0, abs(s.upper - s.lower))
            if not (s.lower - tol <= v <= s.upper + tol):
                raise BadInputError(
                    f"design variable {n}={v:g} is outside its bounds [{s.lower:g}, {s.upper:g}]"
                )
    for n in ("c_sym", "c_fus", "c_tip"):
        if float(design[n]) <= 0.0:
            raise BadInputError(f"design variable {n} must be a positive chord, got {design[n]:g}")
    if not float(design["y_fus"]) > 0.0:
        raise BadInputError(
            f"y_fus must be > 0 (inner panel of zero width), got {design['y_fus']:g}"
        )
    if not float(design["y_fus"]) < float(design["y_tip"]):
        raise BadInputError(
            f"y_fus ({design['y_fus']:g}) must be < y_tip ({design['y_tip']:g}): "
            "the outer panel would have zero or negative width"
        )
    if not 0.0 < float(design["f_con"]) < 1.0:
        raise BadInputError(f"f_con must lie in (0, 1), got {design['f_con']:g}")
