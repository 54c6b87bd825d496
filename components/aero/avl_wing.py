"""One OptVL solver for the flying wing: geometry in place, runs, trim.

Nothing here imports OpenMDAO; it runs inside the AVL worker process.

Failure handling
----------------
AVL hangs forever on a zero-width panel or NaN input and may stop the
process on others. :meth:`WingGeometry.validate` refuses such geometry in
Python before AVL sees it, every run's outputs are checked for finiteness,
and the parent runs all of this in a :class:`~daimyo_mdao.workers.PersistentWorker`
with a timeout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from daimyo_mdao.components.aero.airfoil import (
    Airfoil,
    ProfileDrag,
)
from daimyo_mdao.components.aero.errors import AVLError
from daimyo_mdao.components.aero.frames import (
    AVL_COEFFICIENTS,
    state_to_avl,
)
from daimyo_mdao.components.aero.wing import Paneling, WingGeometry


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
    environment's AVL library
    (:func:`~daimyo_mdao.components.aero.optvl_isolation.isolated_solver`);
    :class:`AVLEnvironmentError` when AVL cannot run here.
    """

    SURFACE = "wing"

    def __init__(self, paneling: Paneling, airfoil: Airfoil):
        from daimyo_mdao.components.aero.optvl_isolation import isolated_solver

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
