"""The AVL worker's entry points: the aero block's AVL part and the runs at given states.

These functions run *inside* the AVL worker process (:mod:`daimyo_mdao.workers`),
one solver per process; :mod:`~daimyo_mdao.components.aero.analysis` calls them from
the parent.

:func:`analyse_avl` is the default of ``AeroOptions.avl_entry_point``
(:data:`~daimyo_mdao.components.aero.options.DEFAULT_AVL_ENTRY_POINT`): the worker
imports the function that option names and calls it with each design's
:class:`AVLRequest`. A replacement (say, a wrapper that logs or caches and then calls
:func:`analyse_avl`) takes the request and returns what :func:`analyse_avl` returns.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from daimyo_mdao.components.aero.airfoil import (
    Airfoil,
    ProfileDrag,
)
from daimyo_mdao.components.aero.avl_wing import AVLWing
from daimyo_mdao.components.aero.errors import AVLError
from daimyo_mdao.components.aero.frames import (
    body_to_wing_states,
)
from daimyo_mdao.components.aero.wing import Paneling, WingGeometry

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
    align_thrust: bool = True
    max_trim: float = math.radians(15.0)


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

