"""Geometry and mass of the two-panel blended flying wing (the XDSM's first block).

The model reproduces the paper's Table of variables (baseline and design 1, and
the withheld designs, to four digits; tolerances in ``tests/components``):

* Two linear panels per half wing: chord and leading edge (x, z) interpolate
  linearly in y between the symmetry section (y = 0, x = 0, z = 0, chord
  ``c_sym``, twist 0), the fuselage section (``y_fus``, ``x_fus``, ``z_fus``,
  ``c_fus``, ``gamma_fus``) and the tip (``y_tip``, ``x_tip``, ``z_tip``,
  ``c_tip``, ``gamma_tip``).
* ``S`` is the area of both halves, ``b = 2 y_tip`` and ``c = S / b`` (the
  mean geometric chord, not the MAC), ``AR = b^2 / S``.
* Mass: 0.5 kg avionics, 2 x 0.25 kg propulsion and EPP foam of 100 kg/m^3
  whose cross-section area is ``k_A c(y)^2`` with ``k_A = 0.1193`` (the
  airfoil's area ratio), integrated over both halves.
* Centre of gravity at the middle of the symmetry chord: ``x_cog = c_sym / 2``,
  ``y_cog = z_cog = 0`` (the paper's assumption).
* Lever arms: propellers at the leading edge and elevon hinge line at the
  trailing edge of the middle of the outer panel:
  ``lT_y = ldelta_y = (y_fus + y_tip) / 2``, ``lT_x = x_cog - x_le(mid)``,
  ``ldelta_x = x_cog - (x_le + c)(mid)``.

Two inertia conventions:

``mass_model="paper"``
    As printed in the paper (it reproduces the Table of variables): foam only,
    one half wing, a line mass at 0.4 c:
    ``I_xx = rho k_A int_0^y_tip c^2 y^2 dy``,
    ``I_yy = rho k_A int_0^y_tip c^2 (x_le + 0.4 c - x_cog)^2 dy``,
    ``I_zz = I_xx + I_yy``, products zero.
``mass_model="physical"`` (default: what the architecture designs and flies)
    The vehicle the reality emulator is meant to mimic: both halves of foam
    including the leading-edge height ``z_le(y)`` and the chordwise spread of
    each section (radius of gyration squared ``0.073 c^2`` about the section
    centroid at 0.4 c, the value of a four-digit thickness distribution),
    avionics as a point mass at the cog and each propulsion unit as a point
    mass at its station
    ``(x_cog - lT_x, +-lT_y, z_le(mid))``; ``I_xz`` from the z offsets. For the
    baseline it gives 4.5 times the paper's roll and 7 times its pitch inertia
    (0.111 and 0.028 kg m^2 against 0.0246 and 0.0039): the paper's inertias are
    those of one foam half wing without its chordwise extent and without the
    1 kg of avionics and propulsion. The mass and the cog are the same in both.

All integrands are polynomials of degree <= 4 in y on each panel, so a 3-point
Gauss-Legendre rule per panel is exact; the expressions are built once in
CasADi, which gives the values and exact partials from the same expression.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Mapping

import casadi as ca
import numpy as np

from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, validate_design
from daimyo_mdao.errors import BadInputError


@dataclass(frozen=True)
class MassParameters:
    """What the airframe is made of and carries (the paper's values by default).

    Parameters
    ----------
    foam_density : float
        Density of the EPP foam airframe [kg/m^3] (paper, Section "Conceptual design
        parameterization": 100).
    section_area_ratio : float
        Cross-section area over chord squared of the airfoil (0.1193 reproduces the
        paper's masses).
    avionics_mass : float
        Avionics, a point mass at the cog [kg].
    propulsion_mass : float
        One propulsion unit, a point mass at its propeller [kg].
    """

    foam_density: float = 100.0
    section_area_ratio: float = 0.1193
    avionics_mass: float = 0.5
    propulsion_mass: float = 0.25

    def __post_init__(self) -> None:
        """Validate."""
        for name in ("foam_density", "section_area_ratio", "avionics_mass", "propulsion_mass"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise BadInputError(f"mass parameter {name} must be a finite number >= 0, "
                                    f"got {v!r}")
        if self.foam_density * self.section_area_ratio <= 0.0:
            raise BadInputError("the foam density and the section area ratio must be > 0")


#: The paper's airframe.
PAPER_MASS = MassParameters()


#: Chordwise position of a section's mass centroid, fraction of chord (paper convention).
X_CENTROID = 0.4


#: Section radius of gyration squared about its centroid over chord squared (physical model).
K_GYRATION = 0.073


MASS_MODELS = ("paper", "physical")


#: Scalar outputs, in the order of the command line's JSON contract.
SCALAR_OUTPUTS: tuple[str, ...] = (
    "m", "x_cog", "y_cog", "z_cog", "lT_x", "lT_y", "ldelta_x", "ldelta_y",
    "I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz", "S", "b", "c", "AR",
)


#: Per-section outputs (symmetry, fuselage, tip).
SECTION_OUTPUTS: tuple[str, ...] = ("x_le", "y_le", "z_le", "chord", "twist")


_SCALAR_META = {
    "m": ("kg", "Total mass"),
    "x_cog": ("m", "Centre of gravity x (aft of the symmetry leading edge)"),
    "y_cog": ("m", "Centre of gravity y"),
    "z_cog": ("m", "Centre of gravity z"),
    "lT_x": ("m", "Thrust lever arm in x: x_cog - x of the propeller"),
    "lT_y": ("m", "Thrust lever arm in y: distance of each propeller from the symmetry plane"),
    "ldelta_x": ("m", "Elevon lever arm in x: x_cog - x of the elevon trailing edge"),
    "ldelta_y": ("m", "Elevon lever arm in y"),
    "I_xx": ("kg*m**2", "Moment of inertia about body x"),
    "I_yy": ("kg*m**2", "Moment of inertia about body y"),
    "I_zz": ("kg*m**2", "Moment of inertia about body z"),
    "I_xy": ("kg*m**2", "Product of inertia xy"),
    "I_xz": ("kg*m**2", "Product of inertia xz"),
    "I_yz": ("kg*m**2", "Product of inertia yz"),
    "S": ("m**2", "Reference area, both halves"),
    "b": ("m", "Span, tip to tip"),
    "c": ("m", "Reference chord S / b"),
    "AR": (None, "Aspect ratio b^2 / S"),
}


_SECTION_META = {
    "x_le": ("m", "Leading-edge x of the symmetry, fuselage and tip sections"),
    "y_le": ("m", "Spanwise station of the three sections"),
    "z_le": ("m", "Leading-edge z of the three sections"),
    "chord": ("m", "Chord of the three sections"),
    "twist": ("rad", "Twist of the three sections (symmetry section 0)"),
}


_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(3)


def _panel_integral(f, y0, y1, a0, a1):
    """Integrate f(y, s) over a linear panel, s in [0, 1] the panel coordinate (exact, deg<=5)."""
    total = 0
    for xi, wi in zip(_GAUSS_X, _GAUSS_W):
        s = 0.5 * (xi + 1.0)
        total = total + 0.5 * wi * f(y0 + s * (y1 - y0), s, a0, a1)
    return total * (y1 - y0)


@lru_cache(maxsize=None)
def _casadi_function(mass_model: str, params: MassParameters = PAPER_MASS) -> ca.Function:
    if mass_model not in MASS_MODELS:
        raise BadInputError(f"unknown mass model {mass_model!r}; choose paper or physical")
    d = ca.SX.sym("d", len(DESIGN_VARIABLE_NAMES))
    v = {n: d[i] for i, n in enumerate(DESIGN_VARIABLE_NAMES)}
    sec_y = [0.0, v["y_fus"], v["y_tip"]]
    sec_x = [0.0, v["x_fus"], v["x_tip"]]
    sec_z = [0.0, v["z_fus"], v["z_tip"]]
    sec_c = [v["c_sym"], v["c_fus"], v["c_tip"]]
    sec_t = [0.0, v["gamma_fus"], v["gamma_tip"]]
    x_cog = 0.5 * v["c_sym"]

    def lerp(vals, k, s):
        return vals[k] + s * (vals[k + 1] - vals[k])

    def half_integral(g):
        """Integral over one half wing of g(y, x_le, z_le, c) dy."""
        tot = 0
        for k in range(2):
            def f(y, s, _a0, _a1, k=k):
                return g(y, lerp(sec_x, k, s), lerp(sec_z, k, s), lerp(sec_c, k, s))
            tot = tot + _panel_integral(f, sec_y[k], sec_y[k + 1], None, None)
        return tot

    half_area = half_integral(lambda y, x, z, c: c)
    area = 2.0 * half_area
    span = 2.0 * v["y_tip"]
    cref = area / span
    ar = span**2 / area
    lin = params.foam_density * params.section_area_ratio  # foam mass per length over c^2
    m_foam = 2.0 * lin * half_integral(lambda y, x, z, c: c**2)
    mass = m_foam + params.avionics_mass + 2.0 * params.propulsion_mass

    y_mid = 0.5 * (v["y_fus"] + v["y_tip"])
    x_mid = 0.5 * (v["x_fus"] + v["x_tip"])
    z_mid = 0.5 * (v["z_fus"] + v["z_tip"])
    c_mid = 0.5 * (v["c_fus"] + v["c_tip"])
    lT_x = x_cog - x_mid
    ldelta_x = x_cog - (x_mid + c_mid)

    if mass_model == "paper":
        i_xx = lin * half_integral(lambda y, x, z, c: c**2 * y**2)
        i_yy = lin * half_integral(lambda y, x, z, c: c**2 * (x + X_CENTROID * c - x_cog) ** 2)
        i_zz = i_xx + i_yy
        i_xz = 0.0 * i_xx
    else:
        def dx(x, c):
            return x + X_CENTROID * c - x_cog
        i_xx = 2 * lin * half_integral(lambda y, x, z, c: c**2 * (y**2 + z**2))
        i_yy = 2 * lin * half_integral(
            lambda y, x, z, c: c**2 * (dx(x, c) ** 2 + K_GYRATION * c**2 + z**2)
        )
        i_zz = 2 * lin * half_integral(
            lambda y, x, z, c: c**2 * (dx(x, c) ** 2 + K_GYRATION * c**2 + y**2)
        )
        i_xz = -2 * lin * half_integral(lambda y, x, z, c: c**2 * dx(x, c) * z)
        mp = 2.0 * params.propulsion_mass
        i_xx = i_xx + mp * (y_mid**2 + z_mid**2)
        i_yy = i_yy + mp * (lT_x**2 + z_mid**2)
        i_zz = i_zz + mp * (lT_x**2 + y_mid**2)
        i_xz = i_xz - mp * (-lT_x) * z_mid
    zero = 0.0 * mass
    scal = {
        "m": mass, "x_cog": x_cog, "y_cog": zero, "z_cog": zero, "lT_x": lT_x, "lT_y": y_mid,
        "ldelta_x": ldelta_x, "ldelta_y": y_mid, "I_xx": i_xx, "I_yy": i_yy, "I_zz": i_zz,
        "I_xy": zero, "I_xz": i_xz, "I_yz": zero, "S": area, "b": span, "c": cref, "AR": ar,
    }
    sec = {"x_le": sec_x, "y_le": sec_y, "z_le": sec_z, "chord": sec_c, "twist": sec_t}
    out = ca.vertcat(
        *[scal[n] for n in SCALAR_OUTPUTS], *[ca.vertcat(*sec[n]) for n in SECTION_OUTPUTS]
    )
    return ca.Function(f"geometry_{mass_model}", [d], [out, ca.jacobian(out, d)])


def _vector(design: Mapping[str, float], twist_in_deg: bool) -> np.ndarray:
    vec = np.array([float(design[n]) for n in DESIGN_VARIABLE_NAMES])
    if twist_in_deg:
        for n in ("gamma_fus", "gamma_tip"):
            vec[DESIGN_VARIABLE_NAMES.index(n)] = np.deg2rad(vec[DESIGN_VARIABLE_NAMES.index(n)])
    return vec


def _unpack(flat: np.ndarray) -> dict[str, float | np.ndarray]:
    res: dict[str, float | np.ndarray] = {
        n: float(flat[i]) for i, n in enumerate(SCALAR_OUTPUTS)
    }
    k = len(SCALAR_OUTPUTS)
    for j, n in enumerate(SECTION_OUTPUTS):
        res[n] = np.asarray(flat[k + 3 * j : k + 3 * j + 3], dtype=float)
    return res


def geometry_and_mass(
    design: Mapping[str, float], mass_model: str = "physical", check_bounds: bool = True,
    params: MassParameters = PAPER_MASS, variables: Mapping[str, Any] | None = None,
) -> dict[str, float | np.ndarray]:
    """Compute planform, mass, cog, inertia and lever arms of a design.

    Parameters
    ----------
    design : mapping
        The 12 design variables, twists in degrees (the paper's units).
    mass_model : {"paper", "physical"}
        Inertia convention, see the module docstring.
    check_bounds : bool
        Enforce the bounds as well as the geometric rules.
    params : MassParameters
        Foam density, section area ratio and fixed masses.
    variables : mapping, optional
        Bounds of the design variables (default: the paper's).

    Returns
    -------
    dict
        Scalars of :data:`SCALAR_OUTPUTS` (SI) and the per-section arrays of
        :data:`SECTION_OUTPUTS` (twist in rad), plus ``inertia`` (3 x 3).
    """
    validate_design(design, check_bounds=check_bounds, variables=variables)
    flat, _ = _casadi_function(mass_model, params)(_vector(design, twist_in_deg=True))
    res = _unpack(np.asarray(flat).ravel())
    res["inertia"] = inertia_tensor(res)
    return res


def inertia_tensor(props: Mapping[str, float]) -> np.ndarray:
    """Assemble the 3 x 3 inertia tensor from the six moments and products."""
    ixy, ixz, iyz = props["I_xy"], props["I_xz"], props["I_yz"]
    return np.array(
        [
            [props["I_xx"], ixy, ixz],
            [ixy, props["I_yy"], iyz],
            [ixz, iyz, props["I_zz"]],
        ]
    )
