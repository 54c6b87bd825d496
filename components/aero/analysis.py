"""High-fidelity aerodynamics on AVL (OptVL): phi-theory coefficients and force surrogates.

The XDSM's VLM block. Per design it

1. puts the wing into AVL (:mod:`daimyo_mdao.components.aero.wing`: one
   symmetric surface, MH45 camber, elevons on the outer panel, profile drag
   through AVL's section CDCL, moment reference at the cog) and runs it in a
   persistent worker process with a timeout (:mod:`daimyo_mdao.workers`; the
   function run there is ``AeroOptions.avl_entry_point``, by default
   :func:`~daimyo_mdao.components.aero.avl_worker.analyse_avl`);
2. trims it (symmetric elevon for ``Cm = 0`` about the cog) over a grid of lift
   coefficients, fits the trimmed polar ``C_D = C_D0 + k C_L^2`` (the paper's
   polynomial fit) and finds the trimmed operating point of maximum
   ``C_L / C_D``: ``alpha_star``, ``delta_star``, ``C_L_star``, ``C_D_star``;
3. derives the constant coefficients of the paper's phi-theory model
   (Eq. forces) at that operating point;
4. samples a Latin-hypercube DoE of flight states, evaluates the six AVL
   body-axis coefficients there and fits one kriging surrogate per
   coefficient (SMT ``GPX`` by default), exported to plain arrays
   (:class:`AeroSurrogates`) for the reality emulator (:func:`hf_force_torque`).

Phi-theory coefficients
-----------------------
With ``q S = 1/2 rho V^2 S`` and AVL's derivatives per radian at the operating
point (stability axes, controls ``sym = (delta1 + delta2)/2`` and
``anti = (delta1 - delta2)/2``, see :mod:`~daimyo_mdao.components.aero.wing`)::

    K_L     = 1/2 rho S  CL_alpha                 # lift slope of the trimmed wing at C_L = 0
    K_D     = 1/2 rho S  C_D_star
    K_phi   = 1/2 rho S b  (-dCl'/danti) / 2      # roll per unit (delta2 - delta1)
    K_theta = 1/2 rho S c  (-dCm/dsym)  / 2       # pitch (nose down) per (delta1 + delta2)
    K_psi   = 1/2 rho S b  (dCn'/danti) / 2       # yaw (nose left) per (delta2 - delta1)

``CL_alpha`` is AVL's ``dCL/dalpha`` of the trimmed aircraft at zero lift,
the classical linear lift-curve slope: the phi-theory lift
``K_L v_z |v| = K_L V^2 sin(alpha)`` is linear and vanishes at ``alpha = 0``,
and the trimmed zero-lift angle of the paper's designs lies within 2.5 deg of
zero. AVL's local slope falls with the angle of attack (by 3 to 4.5 % at the
operating points here, ``alpha_star`` = 3 to 11 deg, reported as
``CL_alpha_star``); the zero-lift slope reproduces the paper's K_L of all four
designs it prints (baseline, design 1 and the two corner designs of the
"bounds" columns) to 1.1-1.5 %.

The moment coefficients are AVL's own control moments made dimensional with the reference
length of each moment coefficient (span for roll and yaw, chord for pitch),
so that the phi-theory moments of Eq. (forces) equal AVL's at the operating
point (with ``v_x |v| ~ V^2``). The paper's approximations
``K_phi ~ 1/2 rho S l_y d2CL``, ``K_theta ~ 1/2 rho S l_x d2CL`` with Tal's
``d2CL ~ f_con CL_alpha`` put the whole elevon lift at the elevon's lever
arm; AVL shows the deflection changes the lift over the whole local chord
and span, so those give 2 to 3.4 times the moments AVL computes. Both are in
:attr:`AeroResult.details`. The phi-theory model treats body and stability
axes alike (its moments are along body axes, its drag along x); the
derivatives are taken in AVL's stability axes, whose yaw part is the
differential (profile plus induced) drag yaw that the paper's
``K_psi ~ 1/2 rho S l_y d2CD`` describes. In strict body axes at
``alpha_star`` the yaw derivative also holds ``-sin(alpha_star)`` times the
roll derivative and changes sign; it is reported as ``K_psi_body``.

``K_D`` uses the drag coefficient of the operating point (profile plus
induced drag), as the paper determines all phi-coefficients there; the
inviscid AVL alone would give ``K_D = 0`` (the paper's remark).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.aero.airfoil import Airfoil, load_airfoil
from daimyo_mdao.components.aero.avl_worker import AVLRequest
from daimyo_mdao.components.aero.errors import AVLEnvironmentError, AVLError
from daimyo_mdao.components.aero.frames import (
    STATE_NAMES,
    avl_to_body,
    states_to_features,
    wing_to_body_coefficients,
)
from daimyo_mdao.components.aero.kriging_model import KrigingAeroModel
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.aero.stall import fit_attached_flow
from daimyo_mdao.components.aero.surrogates import (
    AeroSurrogates,
    sample_states,
    train_surrogates,
    validation_errors,
)
from daimyo_mdao.components.aero.wing import WingGeometry
from daimyo_mdao.components.design import validate_design
from daimyo_mdao.components.geometry.mass import geometry_and_mass
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.workers import PersistentWorker, WorkerFailure

#: Scalar results, in the order of the command line's JSON contract.
SCALAR_OUTPUTS: tuple[str, ...] = (
    "CL_alpha", "C_D0", "k", "alpha_star", "delta_star", "C_L_star", "C_D_star",
    "K_L", "K_D", "K_phi", "K_theta", "K_psi", "incidence", "trim_slope",
    "K_D_attached", "K_S",
)


SCALAR_META: dict[str, tuple[str | None, str]] = {
    "CL_alpha": ("1/rad", "Lift-curve slope of the trimmed wing at zero lift"),
    "C_D0": (None, "Zero-lift drag of the trimmed polar fit C_D = C_D0 + k C_L^2"),
    "k": (None, "Induced-drag factor of the trimmed polar fit"),
    "alpha_star": ("rad", "Angle of attack of the trimmed maximum-C_L/C_D point"),
    "delta_star": ("rad", "Symmetric elevon deflection (trailing edge down) of that point"),
    "C_L_star": (None, "Lift coefficient of that point"),
    "C_D_star": (None, "Drag coefficient of that point"),
    "K_L": ("kg/m", "Phi-theory lift coefficient 1/2 rho S CL_alpha"),
    "K_D": ("kg/m", "Phi-theory drag coefficient 1/2 rho S C_D_star"),
    "K_phi": ("kg", "Phi-theory roll coefficient per (delta2 - delta1)"),
    "K_theta": ("kg", "Phi-theory pitch coefficient per (delta1 + delta2)"),
    "K_psi": ("kg", "Phi-theory yaw coefficient per (delta2 - delta1)"),
    "incidence": ("rad", "Wing incidence relative to the thrust axis, "
                         "alpha_star - C_L_star / CL_alpha (0 if not aligned)"),
    "trim_slope": (None, "Trim-schedule slope d delta_trim / d alpha = -Cm_alpha / Cm_delta "
                         "at the operating point"),
    "K_D_attached": ("kg/m", "Stall model: chordwise drag of the fit -K_D v_x |v| + K_S v_z^2 "
                             "to the emulator's attached flow"),
    "K_S": ("kg/m", "Stall model: leading-edge suction coefficient of that fit"),
}


@dataclass(frozen=True)
class AeroResult:
    """Everything the aero block produces for one design (SI, radians).

    Attributes
    ----------
    CL_alpha, C_D0, k, alpha_star, delta_star, C_L_star, C_D_star : float
        Lift slope, trimmed polar fit and operating point (``alpha_star``
        about the wing's reference line, as AVL trims it).
    K_L, K_D, K_phi, K_theta, K_psi : float
        Phi-theory coefficients (see the module docstring).
    incidence : float
        Wing incidence relative to the thrust axis [rad]; the surrogates are
        about the thrust-axis body frame, where the operating point lies at
        ``alpha_star - incidence``.
    trim_slope : float
        ``d delta_trim / d alpha`` of the trimmed wing at the operating point,
        ``-Cm_alpha / Cm_delta`` (the controller's trim schedule).
    surrogates : AeroSurrogates
        The HF force-coefficient surrogates.
    doe : dict
        Training data: ``states`` (n, 7), ``features`` (n, 8), ``coefficients``
        (n, 6, DESIGN.md body axes), and ``validation_*`` likewise.
    polar : dict
        Trimmed polar points (``cl cd cdi alpha delta`` arrays).
    details : dict
        Diagnostics: alternative K's (Tal's approximation, body axes), AVL
        derivatives, neutral point, vortex count, timings [s].
    K_D_attached, K_S : float
        The stall model's chordwise coefficients: ``-K_D v_x |v| + K_S v_z^2`` fitted to
        the surrogates' chordwise force in attached flow
        (:func:`~daimyo_mdao.components.aero.stall.fit_attached_flow`; the low-fidelity
        model's ``K_D`` and ``K_S`` when ``ProblemSpec.stall`` is on).
    """

    CL_alpha: float
    C_D0: float
    k: float
    alpha_star: float
    delta_star: float
    C_L_star: float
    C_D_star: float
    K_L: float
    K_D: float
    K_phi: float
    K_theta: float
    K_psi: float
    incidence: float
    trim_slope: float
    surrogates: AeroSurrogates
    doe: dict = field(repr=False)
    polar: dict = field(repr=False)
    details: dict = field(repr=False)
    K_D_attached: float = 0.0
    K_S: float = 0.0

    def scalars(self) -> dict[str, float]:
        """Return the scalar results of :data:`SCALAR_OUTPUTS`."""
        return {n: float(getattr(self, n)) for n in SCALAR_OUTPUTS}

    @property
    def CL_delta(self) -> float:
        """AVL's ``dCL / dsym`` at the operating point [1/rad] (the prop wash's elevon lift)."""
        return float(self.details["control_derivatives"]["dCL/dsym"])

    def lf_coefficients_mapping(self) -> dict[str, float]:
        """Return the aerodynamic phi-theory coefficients ``K_L ... K_psi``."""
        return {n: float(getattr(self, n)) for n in ("K_L", "K_D", "K_phi", "K_theta", "K_psi")}


class AVLEnvironmentFailure(om.AnalysisError):
    """AVL cannot run in this environment (an :class:`AVLEnvironmentError` in the worker).

    An ``om.AnalysisError``, so a driver records the design as failed with the
    message; ``daimyo aero`` turns it into ``error: ...`` and exit status 2.
    """


_WORKERS: dict[float, PersistentWorker] = {}


def default_worker(timeout: float = 60.0) -> PersistentWorker:
    """Return the process-wide AVL worker for a timeout (created on first use)."""
    w = _WORKERS.get(timeout)
    if w is None:
        w = _WORKERS[timeout] = PersistentWorker(timeout=timeout, name="avl-worker")
    return w


def call_avl(worker: PersistentWorker, func, *args, timeout: float | None = None):
    """Run an AVL worker entry point; any failure becomes ``om.AnalysisError``.

    Parameters
    ----------
    worker : PersistentWorker
        The AVL worker (restarted by itself after a hang or crash).
    func : callable or str
        Module-level entry point (of :mod:`~daimyo_mdao.components.aero.avl_worker`,
        or another importable module), or its ``"package.module:function"`` path.
    *args
        Its arguments.
    timeout : float, optional
        Seconds before the worker is killed (default: the worker's).

    Returns
    -------
    object
        The entry point's result.

    Raises
    ------
    AVLEnvironmentFailure
        AVL cannot run in this environment (an ``om.AnalysisError`` too).
    om.AnalysisError
        Timeout (AVL hang), crash (Fortran stop, segfault), failed trim,
        refused geometry, non-finite AVL output, or an ``OSError`` in the
        worker (its message made a string: OpenMDAO prepends its own to an
        error's first argument, a ``TypeError`` for an ``OSError``'s errno).
    """
    try:
        return worker.call(func, *args, timeout=timeout)
    except WorkerFailure as exc:
        raise om.AnalysisError(f"aero: AVL failed for this design: {exc}") from None
    except AVLEnvironmentError as exc:
        raise AVLEnvironmentFailure(f"aero: AVL cannot run in this environment: {exc}") from None
    except (AVLError, BadInputError, FloatingPointError) as exc:
        raise om.AnalysisError(f"aero: {exc}") from None
    except OSError as exc:
        raise om.AnalysisError(f"aero: AVL failed: {type(exc).__name__}: {exc}") from None


def _airfoil(options: AeroOptions) -> Airfoil:
    return load_airfoil(options.airfoil_file)


def analyse_wing(
    wing: WingGeometry,
    options: AeroOptions = AeroOptions(),
    lever_arms: tuple[float, float] | None = None,
    worker: PersistentWorker | None = None,
) -> AeroResult:
    """Run the aero block on a wing (the geometry block's output).

    Parameters
    ----------
    wing : WingGeometry
        Sections, hinge, references and cog.
    options : AeroOptions
        Settings.
    lever_arms : tuple of float, optional
        ``(ldelta_x, ldelta_y)`` for the paper's approximations in ``details``.
    worker : PersistentWorker, optional
        AVL worker (default: :func:`default_worker` for ``options.timeout``).

    Returns
    -------
    AeroResult
        Coefficients, operating point and surrogates.

    Raises
    ------
    om.AnalysisError
        Degenerate geometry, AVL hang or crash (after the timeout), failed
        trim or non-finite results. The worker is restarted for the next call.
    """
    try:
        wing.validate()
    except BadInputError as exc:
        raise om.AnalysisError(f"aero: {exc}") from None
    t0 = time.perf_counter()
    airfoil = _airfoil(options)
    states = sample_states(options.n_doe, options.ranges, options.seed)
    vstates = (sample_states(options.n_validation, options.ranges, options.seed + 7919)
               if options.n_validation else np.zeros((0, len(STATE_NAMES))))
    req = AVLRequest(geometry=wing, paneling=options.paneling, airfoil=airfoil,
                     drag=options.drag, cl_grid=tuple(float(c) for c in options.cl_grid),
                     states=states, validation_states=vstates,
                     align_thrust=options.align_thrust,
                     max_trim=options.max_trim_deflection)
    worker = worker or default_worker(options.timeout)
    t1 = time.perf_counter()
    avl = call_avl(worker, options.avl_entry_point, req, timeout=options.timeout)
    t2 = time.perf_counter()
    inc = avl["incidence"]
    doe = {"states": states, "features": states_to_features(states),
           "coefficients": wing_to_body_coefficients(avl_to_body(avl["doe"]), inc),
           "validation_states": vstates,
           "validation_features": states_to_features(vstates),
           "validation_coefficients": wing_to_body_coefficients(
               avl_to_body(avl["validation"]), inc)}
    surr = train_surrogates(doe["features"], doe["coefficients"], options,
                            (wing.S, wing.b, wing.c))
    t3 = time.perf_counter()
    if options.n_validation:
        verr = validation_errors(doe["validation_coefficients"],
                                 surr.coefficients(doe["validation_features"]))
        surr = replace(surr, validation_error=verr)
    res = _assemble(wing, options, avl, surr, doe, lever_arms)
    res.details["timings"].update({
        "setup": t1 - t0, "avl_call": t2 - t1, "surrogates": t3 - t2,
        "total": time.perf_counter() - t0,
    })
    finite = [v for v in res.scalars().values()]
    if not all(math.isfinite(v) for v in finite):
        raise om.AnalysisError(f"aero: non-finite results {res.scalars()}")
    return res


def _assemble(wing: WingGeometry, options: AeroOptions, avl: dict, surr: AeroSurrogates,
              doe: dict, lever_arms) -> AeroResult:
    rho, S, b, c = options.rho, wing.S, wing.b, wing.c
    pol = avl["polar"]
    cl, cd = pol["cl"], pol["cd"]
    A = np.stack([np.ones_like(cl), cl**2], axis=1)
    (cd0, kfit), *_ = np.linalg.lstsq(A, cd, rcond=None)
    op = avl["op"]
    cl_alpha = avl["zero_lift"]["CL_alpha"]
    ctl = op["control"]  # per rad, AVL axes
    qs = 0.5 * rho * S
    k_l = qs * cl_alpha
    k_d = qs * op["CD"]
    k_phi = qs * b * (-ctl["dCl'/danti"]) / 2.0
    k_theta = qs * c * (-ctl["dCm/dsym"]) / 2.0
    k_psi = qs * b * ctl["dCn'/danti"] / 2.0
    k_d_att, k_s, fit_rms = fit_attached_flow(KrigingAeroModel(surr), float(op["sym"]))
    details: dict[str, Any] = {
        "n_vortices": avl["n_vortices"],
        "CL_alpha_star": op["CL_alpha"],
        "alpha_zero_lift": avl["zero_lift"]["alpha"],
        "neutral_point": op["neutral_point"],
        "static_margin": (op["neutral_point"] - wing.x_cog) / c,
        "Cm_alpha": op["Cm_alpha"],
        "CDi_star": op["CDi"], "CDv_star": op["CDv"],
        "L_over_D_star": op["CL"] / op["CD"],
        "control_derivatives": dict(ctl),
        "K_phi_body": qs * b * (-ctl["dCl/danti"]) / 2.0,
        "K_psi_body": qs * b * ctl["dCn/danti"] / 2.0,
        "d2CL_per_elevon": ctl["dCL/dsym"] / 2.0,
        "d2CL_tal": wing.f_con * cl_alpha,
        "timings": dict(avl["timings"]),
        "attached_flow_fit_rms": fit_rms,
    }
    if lever_arms is not None:
        lx, ly = abs(lever_arms[0]), abs(lever_arms[1])
        tal = wing.f_con * cl_alpha
        per = ctl["dCL/dsym"] / 2.0
        details.update({
            "K_phi_tal": qs * ly * tal, "K_theta_tal": qs * lx * tal,
            "K_phi_paper_formula": qs * ly * per, "K_theta_paper_formula": qs * lx * per,
            "K_psi_paper_formula": qs * ly * ctl["dCD/dsym"] / 2.0,
        })
    return AeroResult(
        CL_alpha=float(cl_alpha), C_D0=float(cd0), k=float(kfit),
        alpha_star=float(op["alpha"]), delta_star=float(op["sym"]), C_L_star=float(op["CL"]),
        C_D_star=float(op["CD"]), K_L=float(k_l), K_D=float(k_d), K_phi=float(k_phi),
        K_theta=float(k_theta), K_psi=float(k_psi), incidence=float(avl["incidence"]),
        trim_slope=float(-op["Cm_alpha"] / ctl["dCm/dsym"]), surrogates=surr, doe=doe,
        polar={"cl": cl, "cd": cd, "cdi": pol["cdi"], "alpha": pol["alpha"],
               "delta": pol["sym"]},
        details=details, K_D_attached=k_d_att, K_S=k_s,
    )


def aero_analysis(
    design: Mapping[str, float],
    options: AeroOptions = AeroOptions(),
    mass_model: str = "physical",
    worker: PersistentWorker | None = None,
    mass: Any = None,
    variables: Mapping[str, Any] | None = None,
) -> AeroResult:
    """Aero block of a design given by its 12 variables (twists in degrees).

    Parameters
    ----------
    design : mapping
        The 12 design variables (m, deg, -).
    options : AeroOptions
        Settings.
    mass_model : str
        Geometry block's inertia convention (the cog is the same for both).
    worker : PersistentWorker, optional
        AVL worker.
    mass : MassParameters, optional
        Fixed masses and foam (the cog depends on the design only; default: the paper's).
    variables : mapping, optional
        Bounds of the design variables (default: the paper's).

    Returns
    -------
    AeroResult
        See :func:`analyse_wing`.
    """
    validate_design(design, variables=variables)
    geom = geometry_and_mass(design, mass_model=mass_model, variables=variables,
                             **({} if mass is None else {"params": mass}))
    wing = WingGeometry.from_geometry(geom, float(design["f_con"]))
    return analyse_wing(wing, options, (geom["ldelta_x"], geom["ldelta_y"]), worker)
