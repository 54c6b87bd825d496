"""The AVL (OptVL) vortex-lattice model of a design: geometry, profile drag, runs, trim.

This module is what runs *inside* the AVL worker process
(:mod:`daimyo_mdao.workers`); :mod:`daimyo_mdao.components.aero_avl` drives it
from the parent. Nothing here imports OpenMDAO.

AVL model of a design
---------------------
One lifting surface with ``yduplicate`` (exactly symmetric, one AVL component)
and three sections from the geometry block: symmetry (y = 0), fuselage
junction (``y_fus``) and tip (``y_tip``), with leading edges, chords and
twists (AVL ``Ainc``, positive nose up) at the sections, linear in between.
AVL's geometry axes coincide with the geometry block's: x aft of the symmetry
leading edge, z up; AVL's +y is the *right* wing, so the defined half is the
right wing (our body y < 0) and its mirror the left one.

The elevons sit on the outer panel (``y_fus`` to ``y_tip``) with the hinge at
the chord fraction ``f_con``. Left and right deflections are independent
through two AVL control variables on the same sections, a symmetric one
(``sym``, duplicate sign +1) and an antisymmetric one (``anti``, duplicate sign
-1): AVL adds the gains per strip before it rotates the normals, so the right
elevon deflects ``sym + anti`` and the left one ``sym - anti`` exactly. With
the DESIGN.md mapping (``delta1`` right, ``delta2`` left, positive trailing
edge down)::

    sym = (delta1 + delta2) / 2,   anti = (delta1 - delta2) / 2.

Keeping one symmetric surface (rather than two half surfaces, which would
need the same component index) also keeps the paneling identical on both
sides.

Axes of the results
-------------------
AVL's body-axis coefficients ``CX CY CZ Cl Cm Cn`` are in the standard
aircraft axes: x forward, y right, z down; ``Cl`` right wing down, ``Cm`` nose
up, ``Cn`` nose right positive; forces over ``q S``, roll and yaw moments over
``q S b``, pitch over ``q S c``; all about the moment reference point, which
is set to the cog (AVL's run-case ``X cg`` as well, because ``execute_run``
overwrites the reference point with it). The DESIGN.md body frame (x thrust,
y left, z up) is AVL's rotated 180 deg about x; :func:`avl_to_body` converts.

AVL's sideslip is the standard one, ``beta = asin(v_right / |v|)``, i.e.
``beta = asin(-v_y / |v|)`` with the DESIGN.md ``v_y`` (left). AVL's rate
inputs ``pb/2V``, ``rb/2V`` are *stability-axis* rates (measured: at
alpha = 30 deg a unit ``pb/2V`` gives AVL body rates ``(cos a, 0, sin a)``);
:func:`state_to_avl` converts body rates to them.

Profile drag
------------
AVL is inviscid. A section profile-drag polar is added through AVL's
per-section ``CDCL`` (three points of a piecewise parabola in the strip's
local c_l), so profile drag responds to the local lift including elevon
deflection and body rates (this is what gives the elevons an adverse yaw
moment). Per section:

* ``cd_min = 2 C_f(Re) FF`` with the fully turbulent Prandtl-Schlichting flat
  plate ``C_f = 0.455 / (log10 Re)^2.58`` (an EPP foam airframe behind
  propellers is not laminar), ``Re = V_ref c / nu`` and Torenbeek's airfoil
  form factor ``FF = 1 + 2 (t/c) + 60 (t/c)^4``;
* minimum drag at the section's zero-incidence lift coefficient
  ``c_l,0 = -2 pi alpha_L0`` (thin-airfoil theory; unlike the ideal c_l it does
  not depend on the camber slope at the rounded nose, which coordinate files
  do not resolve);
* a quadratic rise ``k_cl (c_l - c_l,0)^2`` with ``k_cl = 0.01`` over the
  whole range of local c_l (the CDCL points are put ``+-cl_range = 10`` away).
  AVL's own stall branch of CDCL beyond its outer points is kept out of
  reach on purpose: AVL has no stall in lift either, and that branch is a
  steep, non-smooth rise (about 1.25 per unit c_l squared, with a kink) that
  a 100-point surrogate cannot follow (measured on the baseline: normalised
  validation errors of 13 to 63 % with it against about 1 % without).

``V_ref`` (default 25 m/s, between the paper's turn and cruise speeds) is the
one speed the drag estimate needs; a +-20 % change moves ``cd_min`` by about
+-4 %.

Failure handling
----------------
AVL hangs forever on a zero-width panel or NaN input and may stop the
process on others. :meth:`WingGeometry.validate` refuses such geometry in
Python before AVL sees it, every run's outputs are checked for finiteness,
and the parent runs all of this in a :class:`~daimyo_mdao.workers.PersistentWorker`
with a timeout.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from daimyo_mdao.errors import BadInputError
from daimyo_mdao.resources import data_path

#: Body-axis force and moment coefficients (AVL's in AVL axes, or rotated to the
#: DESIGN.md body axes by :func:`avl_to_body`).
AVL_COEFFICIENTS: tuple[str, ...] = ("CX", "CY", "CZ", "Cl", "Cm", "Cn")
#: A flight state as sampled: angle of attack, sideslip (AVL sign) [rad], right and
#: left elevon [rad, trailing edge down], body rates p b/2V, q c/2V, r b/2V
#: about the DESIGN.md body axes (x thrust, y left, z up).
STATE_NAMES: tuple[str, ...] = ("alpha", "beta", "delta1", "delta2", "p_hat", "q_hat", "r_hat")
#: Surrogate inputs: the unit air-relative velocity in the DESIGN.md body axes, the
#: symmetric and antisymmetric elevon deflections ``(delta1 + delta2) / 2`` and
#: ``(delta1 - delta2) / 2`` [rad] (AVL's ``sym`` and ``anti`` controls) and the three
#: nondimensional body rates. The mirror image about the symmetry plane flips the
#: sign of ``vy_hat delta_anti p_hat r_hat`` and keeps the others (:data:`MIRROR_FEATURES`).
FEATURE_NAMES: tuple[str, ...] = (
    "vx_hat", "vy_hat", "vz_hat", "delta_sym", "delta_anti", "p_hat", "q_hat", "r_hat",
)
#: Sign of each state (:data:`STATE_NAMES`, with the elevons swapped) in the mirror image.
MIRROR_STATES = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])
#: Sign of each feature (:data:`FEATURE_NAMES`) in the mirror image.
MIRROR_FEATURES = np.array([1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0, -1.0])
#: Sign of each body-axis coefficient (:data:`AVL_COEFFICIENTS`) in the mirror image:
#: side force, roll and yaw change sign, the longitudinal ones do not.
MIRROR_COEFFICIENTS = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])

#: Kinematic viscosity of sea-level air [m^2/s] (ISA, rho = 1.225 kg/m^3).
NU_AIR = 1.46e-5


class AVLError(RuntimeError):
    """AVL did not give a usable answer for this design (non-finite, no trim convergence)."""


class AVLEnvironmentError(AVLError):
    """AVL cannot run in this environment at all, whatever the design.

    OptVL missing, its ``optvl.libs`` missing, its library not copied, loaded
    or checked (see :mod:`~daimyo_mdao.components.optvl_isolation`). A subclass
    of :class:`AVLError`, so every handler of AVL failures (an OpenMDAO model
    records a failed design) handles it; the command line tells it apart
    (``error:`` and exit 2).
    """


# --------------------------------------------------------------------------- airfoil
@dataclass(frozen=True)
class Airfoil:
    """Airfoil coordinates (Selig order) and the shape numbers the models need.

    Attributes
    ----------
    name : str
        Label (file stem).
    x, z : ndarray
        Coordinates over the chord, upper trailing edge to leading edge to lower
        trailing edge.
    thickness : float
        Maximum thickness over chord.
    zero_lift_angle : float
        Thin-airfoil zero-lift angle of the camber line [rad].
    """

    name: str
    x: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)
    thickness: float
    zero_lift_angle: float

    @property
    def cl_min_drag(self) -> float:
        """Section lift coefficient at zero incidence, ``-2 pi alpha_L0`` (drag-bucket centre)."""
        return -2.0 * math.pi * self.zero_lift_angle

    @property
    def digest(self) -> str:
        """Short hash of the coordinates (identifies the solver that holds them)."""
        h = hashlib.sha1(np.ascontiguousarray(np.stack([self.x, self.z])).tobytes())
        return h.hexdigest()[:16]


def _camber_and_thickness(x: np.ndarray, z: np.ndarray, n: int = 201):
    i_le = int(np.argmin(x))
    xu, zu = x[: i_le + 1][::-1], z[: i_le + 1][::-1]
    xl, zl = x[i_le:], z[i_le:]
    x0, x1 = float(x[i_le]), float(min(xu.max(), xl.max()))
    th = np.linspace(0.0, np.pi, n)
    xs = x0 + (x1 - x0) * 0.5 * (1.0 - np.cos(th))
    up = np.interp(xs, xu, zu)
    lo = np.interp(xs, xl, zl)
    chord = x1 - x0
    return (xs - x0) / chord, 0.5 * (up + lo) / chord, (up - lo) / chord, th


def load_airfoil(path: str | Path | None = None) -> Airfoil:
    """Read an airfoil coordinate file (Selig format: a name line, then x z pairs).

    Parameters
    ----------
    path : str or Path, optional
        Coordinate file; default the packaged MH45 (``data/airfoils/mh45.dat``).

    Returns
    -------
    Airfoil
        Coordinates, maximum thickness and thin-airfoil zero-lift angle.

    Raises
    ------
    BadInputError
        Unreadable file, fewer than 10 points, non-finite or not Selig-ordered.
    """
    p = Path(path) if path is not None else data_path("airfoils", "mh45.dat")
    try:
        lines = p.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise BadInputError(f"cannot read airfoil file {str(p)!r}: {exc.strerror}") from None
    pts = []
    for line in lines:
        parts = line.split()
        if len(parts) < 2:
            continue
        try:
            pts.append((float(parts[0]), float(parts[1])))
        except ValueError:
            continue
    arr = np.asarray(pts, dtype=float)
    if arr.shape[0] < 10 or not np.all(np.isfinite(arr)):
        raise BadInputError(f"airfoil file {str(p)!r} holds no usable coordinate list")
    if arr[:, 0].max() > 1.5:  # Lednicer-style point counts are not supported
        raise BadInputError(f"airfoil file {str(p)!r} is not in Selig format (x over chord)")
    x, z = arr[:, 0], arr[:, 1]
    xc, zc, tc, th = _camber_and_thickness(x, z)
    dzdx = np.gradient(zc, xc)
    alpha_l0 = -1.0 / np.pi * np.trapezoid(dzdx * (np.cos(th) - 1.0), th)
    return Airfoil(name=p.stem, x=x, z=z, thickness=float(tc.max()),
                   zero_lift_angle=float(alpha_l0))


# --------------------------------------------------------------------------- models
@dataclass(frozen=True)
class Paneling:
    """Vortex-lattice discretisation, fixed for the life of a solver.

    Attributes
    ----------
    n_chord : int
        Chordwise vortices (cosine spacing).
    n_span_inner, n_span_outer : int
        Spanwise vortices on the inner (symmetry to fuselage) and outer
        (fuselage to tip) panel of each half (cosine spacing on each panel).
    """

    n_chord: int = 12
    n_span_inner: int = 6
    n_span_outer: int = 10

    def __post_init__(self):  # noqa: D105
        for n in ("n_chord", "n_span_inner", "n_span_outer"):
            v = getattr(self, n)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise BadInputError(f"paneling {n} must be a positive integer, got {v!r}")

    @property
    def n_vortices(self) -> int:
        """Horseshoe vortices of the whole wing (both halves)."""
        return 2 * self.n_chord * (self.n_span_inner + self.n_span_outer)


@dataclass(frozen=True)
class ProfileDrag:
    """Section profile-drag estimate added to AVL through CDCL (see module docstring).

    Attributes
    ----------
    v_ref : float
        Airspeed of the Reynolds number [m/s].
    nu : float
        Kinematic viscosity [m^2/s].
    k_cl : float
        Quadratic rise of the section drag with ``c_l - c_l,0``.
    cl_range : float
        Half width in c_l of the CDCL points (the parabola holds inside).
    enabled : bool
        False gives the inviscid AVL model.
    """

    v_ref: float = 25.0
    nu: float = NU_AIR
    k_cl: float = 0.01
    cl_range: float = 10.0
    enabled: bool = True

    def cd_min(self, chord: float, thickness: float) -> float:
        """Minimum section drag coefficient ``2 C_f FF`` at the section's Reynolds number."""
        re = self.v_ref * chord / self.nu
        cf = 0.455 / math.log10(re) ** 2.58
        ff = 1.0 + 2.0 * thickness + 60.0 * thickness**4
        return 2.0 * cf * ff

    def section_polar(self, chord: float, airfoil: Airfoil) -> np.ndarray:
        """AVL CDCL row ``(CL1, CD1, CL2, CD2, CL3, CD3)`` of a section of this chord."""
        if not self.enabled:
            return np.zeros(6)
        cd0 = self.cd_min(chord, airfoil.thickness)
        cli, dcl = airfoil.cl_min_drag, self.cl_range
        rise = cd0 + self.k_cl * dcl**2
        return np.array([cli - dcl, rise, cli, cd0, cli + dcl, rise])


@dataclass(frozen=True)
class WingGeometry:
    """What AVL needs of a design (SI, radians), from the geometry block.

    Attributes
    ----------
    x_le, y_le, z_le, chord, twist : ndarray, shape (3,)
        Symmetry, fuselage and tip sections (x aft, z up, twist nose up).
    f_con : float
        Hinge position over the chord of the outer-panel elevons.
    S, b, c : float
        Reference area, span and chord (``c = S / b``).
    x_cog, z_cog : float
        Moment reference point (x aft of the symmetry leading edge).
    """

    x_le: np.ndarray
    y_le: np.ndarray
    z_le: np.ndarray
    chord: np.ndarray
    twist: np.ndarray
    f_con: float
    S: float
    b: float
    c: float
    x_cog: float
    z_cog: float = 0.0

    @classmethod
    def from_geometry(cls, geom: Mapping[str, object], f_con: float) -> "WingGeometry":
        """Build from :func:`~daimyo_mdao.components.geometry.geometry_and_mass` output."""
        return cls(
            x_le=np.asarray(geom["x_le"], float).copy(),
            y_le=np.asarray(geom["y_le"], float).copy(),
            z_le=np.asarray(geom["z_le"], float).copy(),
            chord=np.asarray(geom["chord"], float).copy(),
            twist=np.asarray(geom["twist"], float).copy(), f_con=float(f_con),
            S=float(geom["S"]), b=float(geom["b"]), c=float(geom["c"]),
            x_cog=float(geom["x_cog"]), z_cog=float(geom.get("z_cog", 0.0)),
        )

    @classmethod
    def rectangular(cls, span: float, chord: float, f_con: float = 0.75) -> "WingGeometry":
        """Return an untwisted rectangular wing (to check AVL against lifting-line theory)."""
        h = 0.5 * span
        return cls(
            x_le=np.zeros(3), y_le=np.array([0.0, 0.4 * h, h]), z_le=np.zeros(3),
            chord=np.full(3, chord), twist=np.zeros(3), f_con=f_con, S=span * chord, b=span,
            c=chord, x_cog=0.25 * chord,
        )

    def validate(self) -> None:
        """Refuse geometry that AVL cannot take (it would hang or stop the process).

        Raises
        ------
        BadInputError
            Non-finite values, sections of wrong shape, non-positive chords, a
            panel narrower than 0.1 % of the span, hinge outside (0.05, 0.95),
            twist beyond +-30 deg or non-positive reference values.
        """
        arrays = {n: getattr(self, n) for n in ("x_le", "y_le", "z_le", "chord", "twist")}
        for n, a in arrays.items():
            if np.shape(a) != (3,):
                raise BadInputError(f"AVL geometry: {n} must have 3 sections, got {np.shape(a)}")
            if not np.all(np.isfinite(a)):
                raise BadInputError(f"AVL geometry: {n} is not finite ({a})")
        scal = {n: getattr(self, n) for n in ("f_con", "S", "b", "c", "x_cog", "z_cog")}
        for n, v in scal.items():
            if not math.isfinite(v):
                raise BadInputError(f"AVL geometry: {n} is not finite ({v})")
        for n in ("S", "b", "c"):
            if not scal[n] > 0:
                raise BadInputError(f"AVL geometry: reference {n} must be > 0, got {scal[n]:g}")
        if not np.all(self.chord > 1e-3 * self.b):
            raise BadInputError(
                f"AVL geometry: chords must be > 0.1 % of the span, got {self.chord}"
            )
        if abs(self.y_le[0]) > 1e-12:
            raise BadInputError(
                f"AVL geometry: the first section must lie at y = 0, got {self.y_le[0]}"
            )
        widths = np.diff(self.y_le)
        if not np.all(widths > 1e-3 * self.b):
            raise BadInputError(
                f"AVL geometry: panel widths {widths} must exceed 0.1 % of the span "
                "(a zero-width panel makes AVL hang)"
            )
        if not 0.05 < self.f_con < 0.95:
            raise BadInputError(
                f"AVL geometry: hinge fraction f_con={self.f_con:g} outside (0.05, 0.95)"
            )
        if np.any(np.abs(self.twist) > np.deg2rad(30.0)):
            raise BadInputError(f"AVL geometry: twist beyond +-30 deg ({np.rad2deg(self.twist)})")


# ------------------------------------------------------------------------ frame maps
def state_to_avl(states: np.ndarray) -> np.ndarray:
    """Map states in the surrogate input space to AVL run-case inputs.

    Parameters
    ----------
    states : ndarray, shape (n, 7)
        ``alpha beta delta1 delta2 p_hat q_hat r_hat`` (:data:`STATE_NAMES`), angles
        in rad, rates nondimensional about the DESIGN.md body axes.

    Returns
    -------
    ndarray, shape (n, 7)
        AVL ``alpha`` [deg], ``beta`` [deg], ``sym`` [deg], ``anti`` [deg],
        stability-axis ``pb/2V``, ``qc/2V``, ``rb/2V`` in AVL's axes.
    """
    s = np.atleast_2d(np.asarray(states, float))
    a = s[:, 0]
    p_a, q_a, r_a = s[:, 4], -s[:, 5], -s[:, 6]  # (x, y, z) -> (x, -y, -z)
    ca, sa = np.cos(a), np.sin(a)
    out = np.empty_like(s)
    out[:, 0] = np.rad2deg(a)
    out[:, 1] = np.rad2deg(s[:, 1])
    out[:, 2] = np.rad2deg(0.5 * (s[:, 2] + s[:, 3]))
    out[:, 3] = np.rad2deg(0.5 * (s[:, 2] - s[:, 3]))
    out[:, 4] = p_a * ca + r_a * sa
    out[:, 5] = q_a
    out[:, 6] = -p_a * sa + r_a * ca
    return out


def states_to_features(states: np.ndarray) -> np.ndarray:
    """Surrogate inputs (:data:`FEATURE_NAMES`) of sampled states (:data:`STATE_NAMES`).

    The velocity direction of ``alpha, beta`` in the DESIGN.md body axes is
    ``(cos a cos b, -sin b, -sin a cos b)``; the elevons become their symmetric and
    antisymmetric parts; the rates are copied.
    """
    s = np.atleast_2d(np.asarray(states, float))
    a, b = s[:, 0], s[:, 1]
    return np.column_stack([np.cos(a) * np.cos(b), -np.sin(b), -np.sin(a) * np.cos(b),
                            0.5 * (s[:, 2] + s[:, 3]), 0.5 * (s[:, 2] - s[:, 3]), s[:, 4:]])


def mirror_states(states: np.ndarray) -> np.ndarray:
    """Mirror images of flight states about the symmetry plane (:data:`STATE_NAMES`).

    Sideslip, roll and yaw rate change sign and the two elevons swap: the
    airframe is symmetric, so AVL's answer there is the mirror of its answer at
    the original state (:func:`mirror_coefficients`).
    """
    s = np.array(np.atleast_2d(np.asarray(states, float)))
    s[:, [2, 3]] = s[:, [3, 2]]
    return s * MIRROR_STATES


def mirror_coefficients(coeffs: np.ndarray) -> np.ndarray:
    """Body-axis coefficients (:data:`AVL_COEFFICIENTS`, DESIGN.md axes) of the mirror image."""
    return np.asarray(coeffs, float) * MIRROR_COEFFICIENTS


def avl_to_body(coeffs: np.ndarray) -> np.ndarray:
    """Rotate AVL body-axis coefficients (x fwd, y right, z down) to the DESIGN.md body axes.

    Parameters
    ----------
    coeffs : ndarray, shape (..., 6)
        ``CX CY CZ Cl Cm Cn`` from AVL.

    Returns
    -------
    ndarray, shape (..., 6)
        Force and moment coefficients about x thrust, y left, z up.
    """
    return np.asarray(coeffs) * np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])


def incidence_matrix(incidence: float) -> np.ndarray:
    """Rotation ``M`` from the body (thrust-axis) frame to the wing (AVL geometry) frame.

    DESIGN.md axes (x thrust, y left, z up). The wing is mounted at the
    incidence ``i`` (nose up) relative to the thrust axis, so a velocity along
    the thrust axis meets the wing at ``alpha_wing = i``: ``v_wing = M v_body``
    with ``alpha_wing = alpha_body + i``; forces and moments go back with
    ``M.T``.
    """
    ci, si = math.cos(incidence), math.sin(incidence)
    return np.array([[ci, 0.0, si], [0.0, 1.0, 0.0], [-si, 0.0, ci]])


def body_to_wing_states(states: np.ndarray, incidence: float) -> np.ndarray:
    """States of the surrogate input space about the body axes, seen by the wing.

    Parameters
    ----------
    states : ndarray, shape (n, 7)
        ``alpha beta delta1 delta2 p_hat q_hat r_hat`` (:data:`STATE_NAMES`)
        about the body (thrust-axis) frame.
    incidence : float
        Wing incidence relative to the thrust axis [rad] (:func:`incidence_matrix`).

    Returns
    -------
    ndarray, shape (n, 7)
        The same flight states about the wing's (AVL geometry) axes:
        ``alpha`` and ``beta`` of the rotated air velocity, the roll and yaw
        rates rotated (both are made nondimensional with ``b / 2V``), pitch
        rate and deflections unchanged. ``incidence = 0`` returns a copy.
    """
    s = np.array(np.atleast_2d(np.asarray(states, float)))
    if incidence == 0.0:
        return s
    m = incidence_matrix(incidence)
    v = states_to_features(s)[:, :3] @ m.T
    out = s.copy()
    out[:, 0] = np.arctan2(-v[:, 2], v[:, 0])
    out[:, 1] = np.arcsin(np.clip(-v[:, 1], -1.0, 1.0))
    rates = np.column_stack([s[:, 4], np.zeros(len(s)), s[:, 6]]) @ m.T
    out[:, 4], out[:, 6] = rates[:, 0], rates[:, 2]
    return out


def wing_to_body_coefficients(coeffs: np.ndarray, incidence: float) -> np.ndarray:
    """Rotate DESIGN.md-axis coefficients about the wing axes into the body axes.

    Parameters
    ----------
    coeffs : ndarray, shape (..., 6)
        ``CX CY CZ Cl Cm Cn`` about the wing (AVL geometry) axes, already in
        the DESIGN.md orientation (:func:`avl_to_body`).
    incidence : float
        Wing incidence [rad].

    Returns
    -------
    ndarray, shape (..., 6)
        The same force and moment (about the same point, the cog) in body
        axes. Roll and yaw share the reference length ``b`` and mix; pitch
        is unchanged.
    """
    c = np.array(coeffs, dtype=float)
    if incidence == 0.0:
        return c
    mt = incidence_matrix(incidence).T
    out = c.copy()
    out[..., 0:3] = c[..., 0:3] @ mt.T
    out[..., 3:6] = c[..., 3:6] @ mt.T
    return out


# ----------------------------------------------------------------------------- solver
@dataclass
class OperatingPoint:
    """A trimmed (or prescribed) AVL run and its derivatives (plain floats, AVL axes)."""

    alpha: float
    sym: float
    CL: float
    CD: float
    CDi: float
    CDv: float
    coeffs: np.ndarray
    CL_alpha: float
    Cm_alpha: float
    neutral_point: float
    control: dict


class AVLWing:
    """One OptVL solver for the flying wing, reused for every design.

    Parameters
    ----------
    paneling : Paneling
        Fixed for the life of the solver (AVL gives wrong results, then
        crashes, when panel counts change on a live solver).
    airfoil : Airfoil
        Camber line of all sections.

    Notes
    -----
    Geometry, hinge position, profile-drag polars and reference values are set
    in place by :meth:`set_geometry` (constructing a new ``OVLSolver`` leaks
    about 12 MB that is never freed). The solver loads its own copy of this
    environment's AVL library (:func:`~daimyo_mdao.components.optvl_isolation.isolated_solver`);
    :class:`AVLEnvironmentError` when AVL cannot run here.
    """

    SURFACE = "wing"

    def __init__(self, paneling: Paneling, airfoil: Airfoil):
        from daimyo_mdao.components.optvl_isolation import isolated_solver

        self.paneling = paneling
        self.airfoil = airfoil
        geom = WingGeometry.rectangular(1.0, 0.2)
        # a private copy of this environment's AVL library, never through
        # /tmp/optvl.libs (raises AVLEnvironmentError when AVL cannot run here)
        self._solver = isolated_solver(input_dict=self._input_dict(geom))
        self.geometry: WingGeometry | None = None
        self.set_geometry(geom)

    # .................................................................. geometry
    def _input_dict(self, g: WingGeometry) -> dict:
        pan = self.paneling
        foil = (self.airfoil.x, self.airfoil.z)
        ctrl = {"xhinged": g.f_con, "vhinged": np.zeros(3), "gaind": 1.0}
        surf = {
            "num_sections": 3,
            "yduplicate": 0.0,
            "component": 1,
            "xles": g.x_le.copy(), "yles": g.y_le.copy(), "zles": g.z_le.copy(),
            "chords": g.chord.copy(), "aincs": np.rad2deg(g.twist),
            "nchordwise": int(pan.n_chord), "cspace": 1.0,
            "nspans": np.array([pan.n_span_inner, pan.n_span_outer, 1], dtype=np.int32),
            "sspaces": np.array([1.0, 1.0, 1.0]),
            "airfoils": [foil, foil, foil],
            "clcdsec": np.zeros((3, 6)),
            "control_assignments": {
                "sym": {"assignment": np.array([1, 2]), **ctrl, "refld": 1.0},
                "anti": {"assignment": np.array([1, 2]), **ctrl, "refld": -1.0},
            },
        }
        return {
            "title": "daimyo flying wing", "mach": 0.0, "iysym": 0, "izsym": 0, "zsym": 0.0,
            "Sref": g.S, "Cref": g.c, "Bref": g.b, "XYZref": np.array([g.x_cog, 0.0, g.z_cog]),
            "CDp": 0.0, "surfaces": {self.SURFACE: surf}, "bodies": {}, "dname": ["sym", "anti"],
        }

    def set_geometry(self, g: WingGeometry, drag: ProfileDrag | None = None,
                     validate: bool = True) -> None:
        """Change the wing in place: sections, hinge, drag polars, references, cog.

        Parameters
        ----------
        g : WingGeometry
            The design's wing.
        drag : ProfileDrag, optional
            Profile-drag model (default: :class:`ProfileDrag` defaults).
        validate : bool
            Check the geometry first (never switch off outside tests: AVL hangs
            on degenerate input).
        """
        if validate:
            g.validate()
        drag = ProfileDrag() if drag is None else drag
        s = self._solver
        polars = np.stack([drag.section_polar(float(ch), self.airfoil) for ch in g.chord])
        s.set_surface_params({self.SURFACE: {
            "xles": g.x_le.copy(), "yles": g.y_le.copy(), "zles": g.z_le.copy(),
            "chords": g.chord.copy(), "aincs": np.rad2deg(g.twist), "clcdsec": polars,
        }})
        for isec in (1, 2):
            s.set_con_surf_param(self.SURFACE, isec, "xhinged", np.array([g.f_con, g.f_con]),
                                 update_geom=False)
        s.avl.update_surfaces()
        s.set_reference_data({"Sref": g.S, "Cref": g.c, "Bref": g.b,
                              "XYZref": np.array([g.x_cog, 0.0, g.z_cog])})
        s.set_parameter("X cg", g.x_cog)
        s.set_parameter("Y cg", 0.0)
        s.set_parameter("Z cg", g.z_cog)
        self.geometry = g

    # ...................................................................... runs
    def _set_case(self, alpha, beta, sym, anti, p, q, r) -> None:
        s = self._solver
        s.set_constraint("alpha", "alpha", float(alpha))
        s.set_constraint("beta", "beta", float(beta))
        s.set_constraint("roll rate", "roll rate", float(p))
        s.set_constraint("pitch rate", "pitch rate", float(q))
        s.set_constraint("yaw rate", "yaw rate", float(r))
        s.set_constraint("sym", "sym", float(sym))
        s.set_constraint("anti", "anti", float(anti))

    def _coeffs(self) -> np.ndarray:
        f = self._solver.get_total_forces()
        out = np.array([float(f[k]) for k in AVL_COEFFICIENTS])
        if not np.all(np.isfinite(out)):
            raise AVLError(f"AVL returned non-finite coefficients {out}")
        return out

    def run_avl(self, alpha: float, beta: float = 0.0, sym: float = 0.0, anti: float = 0.0,
                p: float = 0.0, q: float = 0.0, r: float = 0.0) -> np.ndarray:
        """One AVL run with AVL's own inputs (deg, stability-axis rates); body coefficients."""
        self._set_case(alpha, beta, sym, anti, p, q, r)
        self._solver.execute_run()
        return self._coeffs()

    def run_states(self, states: np.ndarray) -> np.ndarray:
        """AVL body-axis coefficients at states of the surrogate input space.

        Parameters
        ----------
        states : ndarray, shape (n, 7)
            See :data:`STATE_NAMES`.

        Returns
        -------
        ndarray, shape (n, 6)
            ``CX CY CZ Cl Cm Cn`` in AVL's axes.
        """
        cases = state_to_avl(states)
        out = np.empty((cases.shape[0], len(AVL_COEFFICIENTS)))
        for i, c in enumerate(cases):
            out[i] = self.run_avl(*c)
        return out

    def _operating_point(self) -> OperatingPoint:
        s = self._solver
        f = s.get_total_forces()
        sd = s.get_stab_derivs()
        cd = s.get_control_stab_derivs()
        vals = [f["CL"], f["CD"], f["CDi"], f["CDv"], sd["dCL/dalpha"], sd["dCm/dalpha"],
                sd["neutral point"]]
        if not all(math.isfinite(float(v)) for v in vals) or not all(
            math.isfinite(float(v)) for v in cd.values()
        ):
            raise AVLError("AVL returned non-finite forces or derivatives")
        return OperatingPoint(
            alpha=float(np.deg2rad(s.get_variable("alpha"))),
            sym=float(np.deg2rad(s.get_control_deflections()["sym"])),
            CL=float(f["CL"]), CD=float(f["CD"]), CDi=float(f["CDi"]), CDv=float(f["CDv"]),
            coeffs=self._coeffs(), CL_alpha=float(sd["dCL/dalpha"]),
            Cm_alpha=float(sd["dCm/dalpha"]), neutral_point=float(sd["neutral point"]),
            control={k: float(v) * 180.0 / math.pi for k, v in cd.items()},
        )

    def run_point(self, alpha: float, sym: float = 0.0) -> OperatingPoint:
        """Symmetric run at a given angle of attack and symmetric deflection [rad]."""
        self._set_case(np.rad2deg(alpha), 0.0, np.rad2deg(sym), 0.0, 0.0, 0.0, 0.0)
        self._solver.execute_run()
        return self._operating_point()

    def trim(self, cl: float, tol: float = 1e-7) -> OperatingPoint:
        """Trim at a lift coefficient: symmetric elevon for ``Cm = 0`` about the cog.

        Parameters
        ----------
        cl : float
            Target lift coefficient.
        tol : float
            Accepted residual on ``CL`` and ``Cm``.

        Returns
        -------
        OperatingPoint
            Angle of attack and symmetric deflection (rad), coefficients and
            derivatives; control derivatives per radian, AVL axes.

        Raises
        ------
        AVLError
            AVL's Newton iteration did not reach the target.
        """
        s = self._solver
        self._set_case(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        # AVL's Newton iteration starts from the current values: reset them, so
        # that a trim after an extreme DoE state does not start at alpha = 90 deg
        s.set_variable("alpha", 0.0)
        s.set_variable("beta", 0.0)
        for rate in ("roll rate", "pitch rate", "yaw rate"):
            s.set_variable(rate, 0.0)
        s.set_control_deflection("sym", 0.0)
        s.set_control_deflection("anti", 0.0)
        s.set_constraint("alpha", "CL", float(cl))
        s.set_constraint("sym", "Cm", 0.0)
        s.execute_run()
        op = self._operating_point()
        cm = op.coeffs[4]
        if abs(op.CL - cl) > tol * max(1.0, abs(cl)) * 10 or abs(cm) > tol * 10:
            raise AVLError(
                f"AVL trim at CL={cl:.4g} did not converge (CL={op.CL:.6g}, Cm={cm:.3g})"
            )
        return op


# ------------------------------------------------------------------ worker entry points
_SOLVERS: dict[tuple, AVLWing] = {}


def _wing(paneling: Paneling, airfoil: Airfoil) -> AVLWing:
    key = (paneling, airfoil.digest)
    wing = _SOLVERS.get(key)
    if wing is None:
        wing = _SOLVERS[key] = AVLWing(paneling, airfoil)
    return wing


@dataclass(frozen=True)
class AVLRequest:
    """Everything the worker needs for the AVL part of one design's aero block.

    Attributes
    ----------
    geometry : WingGeometry
        The wing.
    paneling : Paneling
        Discretisation (selects the worker's solver).
    airfoil : Airfoil
        Camber line.
    drag : ProfileDrag
        Profile-drag model.
    cl_grid : tuple of float
        Lift coefficients of the trimmed polar.
    states : ndarray, shape (n, 7)
        DoE states to evaluate (surrogate input space), may be empty.
    validation_states : ndarray, shape (m, 7)
        Extra states for validation, may be empty.
    fault : str or None
        Test-only: a fault of :data:`FAULT_KINDS` to simulate inside AVL for
        this request (see :func:`inject_fault`); None in normal use.
    align_thrust : bool
        Mount the wing at the incidence that aligns the thrust axis with the
        phi-theory zero-lift direction (see :func:`analyse_avl`); the states
        are then about the body (thrust-axis) frame and are rotated into the
        wing's axes before AVL runs them. False: body and wing axes coincide.
    max_trim : float
        Largest symmetric elevon deflection [rad] a trimmed point may need (the
        elevon limit): points beyond it are not trimmed conditions of the real
        vehicle and cannot be its operating point.
    """

    geometry: WingGeometry
    paneling: Paneling
    airfoil: Airfoil
    drag: ProfileDrag
    cl_grid: tuple[float, ...]
    states: np.ndarray
    validation_states: np.ndarray
    fault: str | None = None
    align_thrust: bool = True
    max_trim: float = math.radians(15.0)


#: Faults :func:`inject_fault` can simulate inside the worker (test-only hook).
FAULT_KINDS: tuple[str, ...] = ("hang", "crash", "exit", "segfault")


def inject_fault(kind: str | None) -> None:
    """Simulate a native-code failure inside the AVL worker (test-only hook).

    Called by :func:`analyse_avl` after the geometry is in AVL, i.e. where a
    Fortran hang or stop would happen. It never runs unless a request asks for
    it (:attr:`AVLRequest.fault`, set from ``AeroOptions.fault_injection`` by
    the parent); nothing reads the environment.

    Parameters
    ----------
    kind : {"hang", "crash", "exit", "segfault"} or None
        ``hang``: block forever (as AVL does on a degenerate panel);
        ``crash``: ``os.abort()`` (SIGABRT, as a failed native assertion);
        ``exit``: ``os._exit(0)`` (what a Fortran ``STOP`` does: the process
        ends with status 0 and no reply); ``segfault``: read address 0
        (SIGSEGV). None: nothing.
    """
    if kind is None:
        return
    if kind == "hang":
        while True:
            time.sleep(3600.0)
    if kind == "crash":
        os.abort()
    if kind == "exit":
        os._exit(0)
    if kind == "segfault":
        import ctypes

        ctypes.string_at(0)
    raise ValueError(f"unknown fault kind {kind!r}; choose one of {', '.join(FAULT_KINDS)}")


def _max_lift_to_drag(cl: np.ndarray, cd: np.ndarray) -> float:
    """C_L of maximum C_L / C_D of the trimmed polar (quartic fit, dense search)."""
    deg = min(4, len(cl) - 1)
    coef = np.polyfit(cl, cd, deg)
    lo = max(float(cl.min()), 1e-3)
    grid = np.linspace(lo, float(cl.max()), 2001)
    ratio = grid / np.polyval(coef, grid)
    return float(grid[int(np.argmax(ratio))])


def analyse_avl(request: AVLRequest) -> dict:
    """AVL part of the aero block: trimmed polar, operating point, derivatives, DoE.

    Runs in the worker process. Returns plain numbers and arrays (AVL axes,
    radians, control derivatives per radian).

    Parameters
    ----------
    request : AVLRequest
        The design and what to compute.

    Returns
    -------
    dict
        ``polar`` (cl, cd, alpha, sym arrays), ``op`` (the trimmed operating
        point at maximum C_L/C_D as a dict), ``zero_lift`` (the trimmed point
        at C_L = 0), ``incidence`` [rad], ``doe`` and ``validation`` outputs
        (n, 6, AVL axes about the wing), ``timings`` (s) and ``n_vortices``.

    Notes
    -----
    **Thrust-line incidence.** The phi-theory lift ``-K_L v_z |v|`` with
    ``K_L = 1/2 rho S CL_alpha`` vanishes when the air flows along the body x
    (thrust) axis and equals AVL's lift at the operating point only if the
    thrust axis lies at ``alpha_star - C_L_star / CL_alpha`` below the wing's
    reference line. The design's propellers are mounted that way (the wing's
    incidence relative to the thrust line is ``i = alpha_star - C_L_star /
    CL_alpha``, a few degrees for twisted or reflexed planforms), as a
    tail-sitter's motor mounts are set to the wing's cruise attitude: the
    DoE's body-frame states are rotated by ``i`` before AVL sees them, so the
    HF surrogates and the phi-theory model describe the same airframe in the
    same axes. Without it a design whose trimmed wing lifts at zero body
    angle of attack flies 10 to 30 N away from its low-fidelity reference.
    """
    t0 = time.perf_counter()
    wing = _wing(request.paneling, request.airfoil)
    wing.set_geometry(request.geometry, request.drag)
    inject_fault(request.fault)
    t1 = time.perf_counter()
    pts, cls = [], []
    for c in request.cl_grid:
        try:
            pts.append(wing.trim(c))
            cls.append(c)
        except AVLError:
            continue  # AVL cannot trim the wing at this lift coefficient: not on its polar
    zero = next((p for c, p in zip(cls, pts) if c == 0.0), None) or wing.trim(0.0)
    cl = np.array([p.CL for p in pts])
    cd = np.array([p.CD for p in pts])
    trimmable = np.array([abs(p.sym) <= request.max_trim for p in pts])
    if trimmable.sum() < 3:
        sym = ", ".join(f"{math.degrees(p.sym):.1f}" for p in pts)
        raise AVLError(
            f"the wing cannot be trimmed within +-{math.degrees(request.max_trim):.0f} deg of "
            f"elevon at 3 lift coefficients of the polar (trim deflections {sym} deg at C_L "
            f"{', '.join(f'{c:g}' for c in cls)}): no operating point in trimmed flight")
    cl_star = _max_lift_to_drag(cl[trimmable], cd[trimmable])
    op = wing.trim(cl_star)
    incidence = (op.alpha - op.CL / zero.CL_alpha) if request.align_thrust else 0.0
    t2 = time.perf_counter()
    doe = (wing.run_states(body_to_wing_states(request.states, incidence))
           if len(request.states) else np.zeros((0, 6)))
    t3 = time.perf_counter()
    val = (wing.run_states(body_to_wing_states(request.validation_states, incidence))
           if len(request.validation_states) else np.zeros((0, 6)))
    t4 = time.perf_counter()
    n_vor = int(wing._solver.avl.CASE_I.NVOR)
    return {
        "polar": {"cl": cl, "cd": cd, "alpha": np.array([p.alpha for p in pts]),
                  "sym": np.array([p.sym for p in pts]),
                  "cdi": np.array([p.CDi for p in pts])},
        "op": op.__dict__,
        "zero_lift": zero.__dict__,
        "incidence": float(incidence),
        "doe": doe,
        "validation": val,
        "n_vortices": n_vor,
        "timings": {"geometry": t1 - t0, "trim_polar": t2 - t1, "doe": t3 - t2,
                    "validation": t4 - t3},
    }


def run_states_avl(geometry: WingGeometry, paneling: Paneling, airfoil: Airfoil,
                   drag: ProfileDrag, states: np.ndarray) -> np.ndarray:
    """Worker entry: AVL coefficients (AVL axes) of a design at given states."""
    wing = _wing(paneling, airfoil)
    wing.set_geometry(geometry, drag)
    return wing.run_states(states)


def operating_points_avl(geometry: WingGeometry, paneling: Paneling, airfoil: Airfoil,
                         drag: ProfileDrag, alphas: Sequence[float]) -> list[dict]:
    """Worker entry: untrimmed symmetric runs at angles of attack [rad] (zero deflection)."""
    wing = _wing(paneling, airfoil)
    wing.set_geometry(geometry, drag)
    return [wing.run_point(float(a)).__dict__ for a in alphas]


def unchecked_run_avl(geometry: WingGeometry, paneling: Paneling, airfoil: Airfoil) -> np.ndarray:
    """Worker entry for tests only: push geometry into AVL *without* validation and run.

    A NaN chord or a zero-width panel makes AVL hang inside Fortran; the test
    suite uses this to check that the worker's timeout turns such a hang into
    an error while the next design still evaluates.
    """
    wing = _wing(paneling, airfoil)
    wing.set_geometry(geometry, ProfileDrag(), validate=False)
    return wing.run_avl(2.0)
