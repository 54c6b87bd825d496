"""The airfoil's camber line and the sections' profile-drag polars AVL adds to its inviscid lattice.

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
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from daimyo_mdao.errors import BadInputError
from daimyo_mdao.resources import data_path

#: Kinematic viscosity of sea-level air [m^2/s] (ISA, rho = 1.225 kg/m^3).
NU_AIR = 1.46e-5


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
