"""The four missions of the paper's Table of missions as frozen specifications.

Each :class:`MissionSpec` says which boundary entries are fixed and which the
boundary-condition pre-problem (Eq. bc, ``components/boundary_conditions.py``)
chooses, with bounds. The fixed entries are the baseline column of the Table of
missions; the free ones are those that differ between the two printed columns
(baseline and design 1) or that the table's structure ties to a free speed. The
attitudes and body rates of the table are *outputs* of the pre-problem (the flat
maps of the pre-problem's polynomial at its end points), not inputs.

* ``cruise``: 100 m level flight at 100 m altitude along +x, from and to the same
  speed ``V`` (free, 10..45 m/s) in ``T`` (free; the optimum is ``T = 100 / V``).
  Known optimum (steady flight): ``V^4 = 3 (m g)^2 / (K_L K_D)``.
* ``turn``: a half circle at 100 m altitude from ``(0, -R, 100)`` heading +x to
  ``(0, R, 100)`` heading -x (a left turn, yaw 0 to pi) at the fixed bank of the
  table, -0.95 rad. The radius follows from the speed by the coordinated-turn
  relation ``R = V^2 / (g tan|bank|)``; ``V`` (8..40 m/s) and ``T`` are free. The
  pre-problem's polynomial is a cubic in the arc angle ``chi(t)`` (``sigma(t) =
  (R sin chi, -R cos chi, h, chi)``): a cubic in the Cartesian flat outputs cannot hold
  a fixed bank at both ends of a half circle (its end accelerations are fixed by the
  end positions and velocities), and a Cartesian cubic with the bank as an end
  constraint gives 15 m/s instead of the table's 20.6 m/s. At ``T = pi R / V`` the
  arc cubic is the steady coordinated turn of the table.
* ``takeoff``: from the origin in a climbing state ``v = (5, 0, 10)`` m/s (the table
  prints 9.99) to level flight at ``(27, 0, 0)`` m/s at the same altitude;
  ``x_out`` (5..100 m) and ``T`` free (the printed columns differ: 32.67 vs 35.18 m).
* ``landing``: from the origin at ``(27, 0, 0)`` m/s to a slow state climbing along
  45 deg with the thrust axis nearly vertical: end velocity ``(s, 0, s)`` with
  ``s`` free in 1..5 m/s per axis, ``x_out`` free in 80..150 m, ``z_out`` in 0..20 m,
  and ``T`` free. Without a lower bound on the distance and an upper bound on the
  end speed the thrust integral is minimised by a short, fast mission (measured:
  17 m, 12 m/s, 0.8 s); the baseline column (``x_out = 80``, ``s = 5``) sits on
  exactly these bounds, and design 1's ``z_out = 20.00`` on the altitude bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

from daimyo_mdao.components.constants import DELTA_MAX, T_MAX, T_MIN, G  # noqa: F401
from daimyo_mdao.errors import BadInputError

#: Mission names in the order the paper lists them.
MISSION_NAMES: tuple[str, ...] = ("cruise", "turn", "takeoff", "landing")



@dataclass(frozen=True)
class FreeVariable:
    """A boundary entry the pre-problem chooses.

    Attributes
    ----------
    name : str
        Identifier (``T``, ``V``, ``x_out``, ``z_out``, ``s_out``).
    lower, upper : float
        Bounds (SI).
    initial : float
        Starting value of the pre-problem.
    units : str
        OpenMDAO unit string.
    desc : str
        Meaning.
    """

    name: str
    lower: float
    upper: float
    initial: float
    units: str
    desc: str


@dataclass(frozen=True)
class MissionSpec:
    """Fixed and free boundary entries of one mission.

    Attributes
    ----------
    name : str
        Mission name (one of :data:`MISSION_NAMES`).
    description : str
        One line for humans.
    path : str
        ``"hermite"``: cubic Hermite polynomial per flat output through the end
        positions and velocities; ``"arc"``: half circle with a cubic arc angle.
    p_in, v_in, p_out, v_out : tuple of float
        Fixed end positions and velocities (global, SI); entries named by a free
        variable are overwritten by it (see :meth:`boundary`).
    psi_in, psi_out : float
        Fixed end yaw [rad].
    free : tuple of FreeVariable
        Entries chosen by the pre-problem, always including ``T``.
    bank : float or None
        Fixed bank angle of the turn [rad].
    altitude : float
        Altitude of the turn [m].
    """

    name: str
    description: str
    path: str
    p_in: tuple[float, float, float]
    v_in: tuple[float, float, float]
    p_out: tuple[float, float, float]
    v_out: tuple[float, float, float]
    psi_in: float = 0.0
    psi_out: float = 0.0
    free: tuple[FreeVariable, ...] = field(default_factory=tuple)
    bank: float | None = None
    altitude: float = 0.0

    @property
    def free_names(self) -> tuple[str, ...]:
        """Names of the free entries, in design-vector order."""
        return tuple(f.name for f in self.free)

    def initial_values(self) -> list[float]:
        """Return the starting values of the free entries."""
        return [f.initial for f in self.free]

    def boundary(self, values: Sequence[Any]) -> dict[str, Any]:
        """Boundary data of the pre-problem's polynomial for given free values.

        Written with arithmetic only, so ``values`` may be floats or CasADi symbols.

        Parameters
        ----------
        values : sequence
            Free entries in :attr:`free_names` order.

        Returns
        -------
        dict
            ``T``, ``p_in``, ``v_in``, ``p_out``, ``v_out`` (3-lists), ``psi_in``,
            ``psi_out``, ``psi_rate_in``, ``psi_rate_out``; for the arc also
            ``radius`` and ``chi_rate`` (end rates of the arc angle).
        """
        if len(values) != len(self.free):
            raise BadInputError(
                f"mission {self.name} expects {len(self.free)} free values "
                f"({', '.join(self.free_names)}), got {len(values)}"
            )
        x = dict(zip(self.free_names, values))
        out: dict[str, Any] = {
            "T": x["T"],
            "p_in": list(self.p_in), "v_in": list(self.v_in),
            "p_out": list(self.p_out), "v_out": list(self.v_out),
            "psi_in": self.psi_in, "psi_out": self.psi_out,
            "psi_rate_in": 0.0, "psi_rate_out": 0.0,
        }
        if self.path == "arc":
            speed = x["V"]
            radius = speed * speed / (G * math.tan(abs(self.bank)))
            out["radius"] = radius
            out["chi_rate"] = speed / radius
            out["p_in"] = [0.0, -radius, self.altitude]
            out["p_out"] = [0.0, radius, self.altitude]
            out["v_in"] = [speed, 0.0, 0.0]
            out["v_out"] = [-speed, 0.0, 0.0]
            out["psi_rate_in"] = out["psi_rate_out"] = speed / radius
            return out
        if "V" in x:
            out["v_in"][0] = x["V"]
            out["v_out"][0] = x["V"]
        if "x_out" in x:
            out["p_out"][0] = x["x_out"]
        if "z_out" in x:
            out["p_out"][2] = x["z_out"]
        if "s_out" in x:
            out["v_out"][0] = x["s_out"]
            out["v_out"][2] = x["s_out"]
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain-data description (for reports and JSON)."""
        return {
            "name": self.name, "description": self.description, "path": self.path,
            "p_in": list(self.p_in), "v_in": list(self.v_in),
            "p_out": list(self.p_out), "v_out": list(self.v_out),
            "psi_in": self.psi_in, "psi_out": self.psi_out, "bank": self.bank,
            "free": {f.name: {"lower": f.lower, "upper": f.upper, "initial": f.initial,
                              "units": f.units, "desc": f.desc} for f in self.free},
        }


def _duration(lower: float, upper: float, initial: float) -> FreeVariable:
    return FreeVariable("T", lower, upper, initial, "s", "Mission duration")


CRUISE = MissionSpec(
    name="cruise",
    description="100 m level flight at 100 m altitude at a free constant speed",
    path="hermite",
    p_in=(0.0, 0.0, 100.0), v_in=(20.0, 0.0, 0.0),
    p_out=(100.0, 0.0, 100.0), v_out=(20.0, 0.0, 0.0),
    free=(
        FreeVariable("V", 10.0, 45.0, 20.0, "m/s", "Speed at both ends"),
        _duration(1.0, 20.0, 5.0),
    ),
)

TURN = MissionSpec(
    name="turn",
    description="half circle (left turn, yaw 0 to pi) at a fixed bank of -0.95 rad",
    path="arc",
    p_in=(0.0, -30.0, 100.0), v_in=(20.0, 0.0, 0.0),
    p_out=(0.0, 30.0, 100.0), v_out=(-20.0, 0.0, 0.0),
    psi_in=0.0, psi_out=math.pi,
    free=(
        FreeVariable("V", 8.0, 40.0, 18.0, "m/s", "Speed at both ends (sets the radius)"),
        _duration(1.0, 30.0, 5.0),
    ),
    bank=-0.95,
    altitude=100.0,
)

TAKEOFF = MissionSpec(
    name="takeoff",
    description="transition from a 5/10 m/s climb to level flight at 27 m/s",
    path="hermite",
    p_in=(0.0, 0.0, 0.0), v_in=(5.0, 0.0, 10.0),
    p_out=(30.0, 0.0, 0.0), v_out=(27.0, 0.0, 0.0),
    free=(
        FreeVariable("x_out", 5.0, 100.0, 30.0, "m", "Distance flown"),
        _duration(0.5, 10.0, 2.5),
    ),
)

LANDING = MissionSpec(
    name="landing",
    description="transition from 27 m/s level flight to a slow 45 deg climb, thrust axis up",
    path="hermite",
    p_in=(0.0, 0.0, 0.0), v_in=(27.0, 0.0, 0.0),
    p_out=(90.0, 0.0, 15.0), v_out=(4.0, 0.0, 4.0),
    free=(
        FreeVariable("x_out", 80.0, 150.0, 90.0, "m", "Distance flown"),
        FreeVariable("z_out", 0.0, 20.0, 15.0, "m", "Height gained"),
        FreeVariable("s_out", 1.0, 5.0, 4.0, "m/s", "End speed per axis along 45 deg"),
        _duration(1.0, 15.0, 4.5),
    ),
)

#: The four missions by name.
MISSIONS: dict[str, MissionSpec] = {m.name: m for m in (CRUISE, TURN, TAKEOFF, LANDING)}


def get_mission(name: str | MissionSpec) -> MissionSpec:
    """Return a mission by name (or pass a spec through).

    Parameters
    ----------
    name : str or MissionSpec
        ``cruise``, ``turn``, ``takeoff`` or ``landing``.

    Returns
    -------
    MissionSpec
        The specification.
    """
    if isinstance(name, MissionSpec):
        return name
    if name not in MISSIONS:
        raise BadInputError(f"unknown mission {name!r}; choose one of {', '.join(MISSION_NAMES)}")
    return MISSIONS[name]


def mission_stream_ids(missions: tuple[MissionSpec, ...] | tuple[str, ...]) -> tuple[int, ...]:
    """Common-random-number key of each mission (the one rule, used by every flight block).

    The paper's missions keep their index in :data:`MISSION_NAMES` (so their
    disturbance streams do not depend on which other missions are flown); any other
    mission gets ``10 + its position``.

    Parameters
    ----------
    missions : tuple of MissionSpec or str
        The missions flown, in order.

    Returns
    -------
    tuple of int
    """
    names = [m.name if isinstance(m, MissionSpec) else str(m) for m in missions]
    return tuple(MISSION_NAMES.index(n) if n in MISSION_NAMES else 10 + i
                 for i, n in enumerate(names))
