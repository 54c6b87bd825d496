"""The design's wing as AVL sees it: sections, elevons, panelling, and checks before AVL runs.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from daimyo_mdao.errors import BadInputError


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
        """Build from :func:`~daimyo_mdao.components.geometry.mass.geometry_and_mass` output."""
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
