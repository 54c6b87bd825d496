"""High-fidelity aerodynamics on AVL (OptVL): phi-theory coefficients and force surrogates.

The XDSM's VLM block. Per design it

1. puts the wing into AVL (:mod:`daimyo_mdao.components.avl_model`: one
   symmetric surface, MH45 camber, elevons on the outer panel, profile drag
   through AVL's section CDCL, moment reference at the cog) and runs it in a
   persistent worker process with a timeout (:mod:`daimyo_mdao.workers`);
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
``anti = (delta1 - delta2)/2``, see :mod:`~daimyo_mdao.components.avl_model`)::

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

Surrogates
----------
DoE states are sampled in ``alpha`` (``atan2(-v_z, v_x)``), ``beta`` (AVL's
sign: ``asin(-v_y / |v|)``, positive with the body moving towards the right
wing, -y here), the elevons ``delta1`` (right), ``delta2`` (left) (rad,
trailing edge down) and the nondimensional body rates ``p b/2V``, ``q c/2V``,
``r b/2V`` about the DESIGN.md body axes (x thrust, y left, z up). The
surrogates' inputs (:data:`~daimyo_mdao.components.avl_model.FEATURE_NAMES`)
replace the two angles by the unit air-relative velocity ``v / |v|`` in body
axes and the elevons by their symmetric and antisymmetric parts: AVL's
coefficients are low-degree polynomials of the velocity direction, rates and
deflections (exactly so for the inviscid lattice, measured), but not of the
angles, and the unit vector has no wrap-around or singularity anywhere on the
sphere.

**Mirror symmetry** (``AeroOptions.symmetric``, default). The airframe is
symmetric about its x-z plane, so side force, roll and yaw moment are odd and
the longitudinal coefficients even under the mirror image (sideslip, roll and
yaw rate and the antisymmetric elevon change sign). Each surrogate is fitted on
the independent DoE states and exported as its exact even or odd part,
``(y(x) +- y(M x)) / 2`` (:func:`~daimyo_mdao.surrogates.kriging.symmetrized`: a
kriging predictor on the training points and their mirror images). In
symmetric flight the surrogates then give no side force, roll or yaw moment;
without it they gave up to about 2 N m of yaw and 1 N m of roll moment in
symmetric flight (design 1, 100 states), more than the roll moment of 2 degrees
of differential elevon at 20 m/s. Training on the mirrored states instead
(half sampled, half mirrored) was tried and is worse: for an even coefficient
the kernel ignores the odd inputs, every state and its image become one
duplicated point, and the ill-conditioned fits lost an order of magnitude of
accuracy in ``CZ`` and ``Cm``. The outputs are the six body-axis
coefficients ``CX CY CZ Cl Cm Cn`` in the DESIGN.md body axes (AVL's with the
y and z components negated), forces over ``q S``, roll and yaw over ``q S b``,
pitch over ``q S c``.

The states and coefficients are about the body (thrust-axis) frame: the wing
is mounted at the incidence ``alpha_star - C_L_star / CL_alpha`` relative to
the thrust axis (``AeroOptions.align_thrust``, see
:func:`~daimyo_mdao.components.avl_model.analyse_avl`), and AVL runs the DoE
states rotated into the wing's axes; its coefficients are rotated back.

The DoE box (:class:`StateRanges`) covers the missions' states, including the
tail-sitter transitions at high angle of attack. AVL is a linear
potential-flow model there (no stall), exactly as in the paper; the
surrogates inherit that. Nothing is clipped: outside the trained region the
kriging prediction returns smoothly to its linear trend, so directions never
sampled (e.g. flying tail first) get the linear model fitted to AVL, and the
rate damping moments stay proportional to ``V omega`` as ``V`` goes to zero.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.avl_model import (
    AVL_COEFFICIENTS,
    FAULT_KINDS,
    FEATURE_NAMES,
    MIRROR_COEFFICIENTS,
    MIRROR_FEATURES,
    STATE_NAMES,
    Airfoil,
    AVLEnvironmentError,
    AVLError,
    AVLRequest,
    Paneling,
    ProfileDrag,
    WingGeometry,
    analyse_avl,
    avl_to_body,
    load_airfoil,
    states_to_features,
    wing_to_body_coefficients,
)
from daimyo_mdao.components.constants import DELTA_MAX, RHO
from daimyo_mdao.components.design import validate_design
from daimyo_mdao.components.geometry import geometry_and_mass
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.surrogates.kriging import (
    KrigingArrays,
    export_smt,
    predict_many,
    stack,
    symmetrized,
)
from daimyo_mdao.workers import PersistentWorker, WorkerFailure

#: Scalar results, in the order of the command line's JSON contract.
SCALAR_OUTPUTS: tuple[str, ...] = (
    "CL_alpha", "C_D0", "k", "alpha_star", "delta_star", "C_L_star", "C_D_star",
    "K_L", "K_D", "K_phi", "K_theta", "K_psi", "incidence", "trim_slope",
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
}

_DEG = math.pi / 180.0


# --------------------------------------------------------------------------- options
@dataclass(frozen=True)
class StateRanges:
    """Box of the surrogate DoE (rad for angles, nondimensional rates).

    Attributes
    ----------
    alpha, beta, delta, p_hat, q_hat, r_hat : tuple of float
        ``(lower, upper)`` of each input; ``delta`` applies to both elevons.
    """

    alpha: tuple[float, float] = (-30.0 * _DEG, 90.0 * _DEG)
    beta: tuple[float, float] = (-30.0 * _DEG, 30.0 * _DEG)
    delta: tuple[float, float] = (-15.0 * _DEG, 15.0 * _DEG)
    p_hat: tuple[float, float] = (-0.25, 0.25)
    q_hat: tuple[float, float] = (-0.1, 0.1)
    r_hat: tuple[float, float] = (-0.25, 0.25)

    def __post_init__(self):  # noqa: D105
        for n in ("alpha", "beta", "delta", "p_hat", "q_hat", "r_hat"):
            lo, hi = getattr(self, n)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise BadInputError(f"state range {n} must be finite with lower < upper")

    @property
    def lower(self) -> np.ndarray:
        """Lower corner in :data:`STATE_NAMES` order."""
        return np.array([self.alpha[0], self.beta[0], self.delta[0], self.delta[0],
                         self.p_hat[0], self.q_hat[0], self.r_hat[0]])

    @property
    def upper(self) -> np.ndarray:
        """Upper corner in :data:`STATE_NAMES` order."""
        return np.array([self.alpha[1], self.beta[1], self.delta[1], self.delta[1],
                         self.p_hat[1], self.q_hat[1], self.r_hat[1]])


@dataclass(frozen=True)
class AeroOptions:
    """Settings of the aero block (frozen, passed as one typed option).

    Attributes
    ----------
    paneling : Paneling
        Vortex lattice (fixed per worker solver).
    airfoil_file : str or None
        Airfoil coordinates (Selig format); None: the packaged MH45.
    drag : ProfileDrag
        Profile-drag estimate (``ProfileDrag(enabled=False)``: inviscid AVL).
    cl_grid : tuple of float
        Trimmed lift coefficients of the polar fit and the C_L/C_D search.
    n_doe : int
        Flight states of the surrogate DoE (paper: 100).
    n_validation : int
        Fresh AVL states for the validation error (0: no validation).
    ranges : StateRanges
        DoE box.
    surrogate : {"gpx", "krg"}
        SMT model: ``GPX`` (egobox, fast) or ``KRG`` (SMT's own, slower).
    trend : {"linear", "constant"}
        Kriging trend; linear suits the nearly linear AVL coefficients and
        extrapolates smoothly.
    n_start : int
        Hyper-parameter optimiser restarts.
    seed : int
        Seed of the DoE and of the optimiser restarts.
    rho : float
        Air density [kg/m^3].
    timeout : float
        Seconds the AVL worker may take for one design.
    align_thrust : bool
        Mount the wing at the incidence that puts the phi-theory zero-lift
        direction on the thrust axis (default; see
        :func:`~daimyo_mdao.components.avl_model.analyse_avl`): the surrogates
        are then about the body (thrust-axis) frame. False: wing axes.
    max_trim_deflection : float
        Largest symmetric elevon deflection of a trimmed point [rad] (default:
        the elevon limit). The operating point (maximum C_L / C_D in trimmed
        flight) is sought among the polar's points that need no more; a design
        with fewer than three such points fails here, before any trajectory or
        tuning (it cannot fly trimmed).
    symmetric : bool
        Export each surrogate as its exact even or odd part under the mirror image
        (see the module notes): twice the training points in the prediction.
    fault_injection : str or None
        Test-only hook for the fault-isolation tests (never set in normal
        use; nothing reads the environment): comma-separated ``kind:n``
        items, e.g. ``"hang:2,crash:4"``, meaning that the ``n``-th AVL call
        (1-based) made by one :class:`AVLAeroComp` (its ``n``-th design; for
        :func:`analyse_wing` its ``call_index``) fails *inside* the worker
        process in the given way: ``hang`` (blocks until the ``timeout``
        kills the worker), ``crash`` (``os.abort``), ``exit`` (``os._exit(0)``,
        as a Fortran ``STOP``) or ``segfault``. See
        :func:`~daimyo_mdao.components.avl_model.inject_fault`.
    """

    paneling: Paneling = field(default_factory=Paneling)
    airfoil_file: str | None = None
    drag: ProfileDrag = field(default_factory=ProfileDrag)
    cl_grid: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
    n_doe: int = 100
    n_validation: int = 0
    ranges: StateRanges = field(default_factory=StateRanges)
    surrogate: str = "gpx"
    trend: str = "linear"
    n_start: int = 3
    seed: int = 0
    rho: float = RHO
    timeout: float = 60.0
    align_thrust: bool = True
    max_trim_deflection: float = DELTA_MAX
    symmetric: bool = True
    fault_injection: str | None = None

    def __post_init__(self):  # noqa: D105
        if self.fault_injection is not None:
            _parse_faults(self.fault_injection)
        if self.surrogate not in ("gpx", "krg"):
            raise BadInputError(f"unknown surrogate {self.surrogate!r}; choose gpx or krg")
        if self.trend not in ("linear", "constant"):
            raise BadInputError(f"unknown trend {self.trend!r}; choose linear or constant")
        if self.n_doe < 10:
            raise BadInputError(f"n_doe must be >= 10, got {self.n_doe}")
        if self.n_validation < 0:
            raise BadInputError(f"n_validation must be >= 0, got {self.n_validation}")
        if len(self.cl_grid) < 3:
            raise BadInputError("cl_grid needs at least 3 lift coefficients")
        if not (self.rho > 0 and self.timeout > 0):
            raise BadInputError("rho and timeout must be > 0")

    @property
    def n_train(self) -> int:
        """Training points of each exported surrogate (the DoE and, if symmetric, its images)."""
        return 2 * self.n_doe if self.symmetric else self.n_doe

    def fault_for_call(self, call_index: int) -> str | None:
        """Fault kind injected at the ``call_index``-th AVL call (None: none, the normal case)."""
        if self.fault_injection is None:
            return None
        return _parse_faults(self.fault_injection).get(int(call_index))


def _parse_faults(spec: str) -> dict[int, str]:
    """Parse a ``fault_injection`` spec ``"kind:n[,kind:n...]"`` into ``{n: kind}``."""
    faults: dict[int, str] = {}
    if not isinstance(spec, str) or not spec.strip():
        raise BadInputError(f"fault_injection must be a 'kind:n' string, got {spec!r}")
    for item in spec.split(","):
        kind, sep, num = item.strip().partition(":")
        if not sep or kind not in FAULT_KINDS or not num.strip().isdigit() or int(num) < 1:
            raise BadInputError(
                f"fault_injection item {item.strip()!r} must be kind:n with kind one of "
                f"{', '.join(FAULT_KINDS)} and n >= 1"
            )
        faults[int(num)] = kind
    return faults


# ------------------------------------------------------------------------ surrogates
@dataclass(frozen=True)
class AeroSurrogates:
    """Six kriging surrogates of the body-axis coefficients, as fixed-shape arrays.

    Attributes
    ----------
    models : tuple of KrigingArrays
        One per coefficient of :data:`AVL_COEFFICIENTS` (DESIGN.md body axes),
        inputs :data:`FEATURE_NAMES`, same training inputs for all six.
    lower, upper : ndarray, shape (8,)
        Bounding box of the training inputs (information; nothing is clipped).
    S, b, c : float
        Reference area, span and chord of the coefficients.
    validation_error : ndarray, shape (6,)
        Normalised RMS error on fresh AVL states (NaN when not validated).
    """

    models: tuple[KrigingArrays, ...]
    lower: np.ndarray
    upper: np.ndarray
    S: float
    b: float
    c: float
    validation_error: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))

    def __post_init__(self):  # noqa: D105
        if len(self.models) != len(AVL_COEFFICIENTS):
            raise ValueError(f"AeroSurrogates needs {len(AVL_COEFFICIENTS)} models")
        if any(m.dim != len(FEATURE_NAMES) for m in self.models):
            raise ValueError(f"AeroSurrogates models must have {len(FEATURE_NAMES)} inputs")
        object.__setattr__(self, "_stack", stack(self.models))

    @property
    def n_train(self) -> int:
        """Training points of each model."""
        return self.models[0].n_train

    def coefficients(self, features: np.ndarray) -> np.ndarray:
        """Body-axis coefficients (n, 6) at surrogate inputs (n, 8)."""
        return predict_many(self._stack, np.atleast_2d(np.asarray(features, float)))

    def force_torque(self, v_local, omega_local, delta, rho: float = RHO):
        """Emulator interface: see :func:`hf_force_torque`."""
        return hf_force_torque(self, v_local, omega_local, delta, rho)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Fixed-shape arrays (shapes depend only on the options, not the design)."""
        per = [m.to_arrays() for m in self.models]
        out = {k: np.stack([p[k] for p in per]) for k in per[0] if k != "is_linear"}
        out["is_linear"] = np.array(1.0 if self.models[0].trend == "linear" else 0.0)
        out["lower"] = np.asarray(self.lower, float)
        out["upper"] = np.asarray(self.upper, float)
        out["refs"] = np.array([self.S, self.b, self.c])
        out["validation_error"] = np.asarray(self.validation_error, float)
        return out

    @classmethod
    def from_arrays(cls, d: Mapping[str, Any]) -> "AeroSurrogates":
        """Inverse of :meth:`to_arrays`."""
        keys = ("x_train", "x_offset", "x_scale", "theta", "beta", "gamma", "y_offset",
                "y_scale")
        models = tuple(
            KrigingArrays.from_arrays({**{k: np.asarray(d[k])[i] for k in keys},
                                       "is_linear": d["is_linear"]})
            for i in range(len(AVL_COEFFICIENTS))
        )
        refs = np.asarray(d["refs"], float)
        return cls(models=models, lower=np.asarray(d["lower"], float),
                   upper=np.asarray(d["upper"], float), S=float(refs[0]), b=float(refs[1]),
                   c=float(refs[2]),
                   validation_error=np.asarray(d.get("validation_error", np.full(6, np.nan))))


def surrogate_array_shapes(options: AeroOptions) -> dict[str, tuple[int, ...]]:
    """Shapes of :meth:`AeroSurrogates.to_arrays` for given options."""
    n, d, k = options.n_train, len(FEATURE_NAMES), len(AVL_COEFFICIENTS)
    p = d + 1 if options.trend == "linear" else 1
    return {"x_train": (k, n, d), "x_offset": (k, d), "x_scale": (k, d), "theta": (k, d),
            "beta": (k, p), "gamma": (k, n), "y_offset": (k,), "y_scale": (k,),
            "is_linear": (), "lower": (d,), "upper": (d,), "refs": (3,),
            "validation_error": (k,)}


def flight_features(v_local, omega_local, delta, b: float, c: float):
    """Surrogate inputs of body-frame velocities, rates and deflections.

    Parameters
    ----------
    v_local : array_like, shape (n, 3)
        Air-relative velocity in the DESIGN.md body frame [m/s].
    omega_local : array_like, shape (n, 3)
        Body rates [rad/s].
    delta : array_like, shape (n, 2)
        ``delta1`` (right), ``delta2`` (left) [rad].
    b, c : float
        Reference span and chord.

    Returns
    -------
    features : ndarray, shape (n, 8)
        :data:`FEATURE_NAMES`; at ``|v| = 0`` the direction is taken as +x.
    speed : ndarray, shape (n,)
        ``|v|``.
    """
    v = np.asarray(v_local, float).reshape(-1, 3)
    w = np.asarray(omega_local, float).reshape(-1, 3)
    dl = np.asarray(delta, float).reshape(-1, 2)
    speed = np.sqrt(np.einsum("ij,ij->i", v, v))
    moving = speed > 1e-12
    safe = np.where(moving, speed, 1.0)
    x = np.empty((v.shape[0], len(FEATURE_NAMES)))
    x[:, 0:3] = v / safe[:, None]
    x[~moving, 0] = 1.0
    x[:, 3] = 0.5 * (dl[:, 0] + dl[:, 1])
    x[:, 4] = 0.5 * (dl[:, 0] - dl[:, 1])
    x[:, 5] = w[:, 0] * b / (2.0 * safe)
    x[:, 6] = w[:, 1] * c / (2.0 * safe)
    x[:, 7] = w[:, 2] * b / (2.0 * safe)
    return x, speed


def hf_force_torque(surr: AeroSurrogates, v_local, omega_local, delta, rho: float = RHO):
    """Aerodynamic force and moment about the cog from the HF surrogates.

    Parameters
    ----------
    surr : AeroSurrogates
        The design's surrogates.
    v_local : array_like, shape (n, 3)
        Air-relative velocity in the DESIGN.md body frame (x thrust, y left,
        z up) [m/s].
    omega_local : array_like, shape (n, 3)
        Body rates [rad/s].
    delta : array_like, shape (n, 2)
        ``delta1`` (right elevon), ``delta2`` (left) [rad, trailing edge down].
    rho : float
        Air density.

    Returns
    -------
    f_aero_local, tau_aero_local : ndarray, shape (n, 3)
        Force [N] and moment about the cog [N m], body frame. Thrust and the
        propellers' ``lT_y (T2 - T1)`` yaw moment are not included. Zero at
        ``|v| = 0`` (never NaN); vectorised, no SMT call.
    """
    x, speed = flight_features(v_local, omega_local, delta, surr.b, surr.c)
    coef = surr.coefficients(x)
    qs = (0.5 * rho * surr.S) * speed**2
    f = qs[:, None] * coef[:, 0:3]
    tau = qs[:, None] * coef[:, 3:6] * np.array([surr.b, surr.c, surr.b])
    return f, tau


def sample_states(n: int, ranges: StateRanges, seed: int, candidates: int = 20) -> np.ndarray:
    """Latin-hypercube sample of ``n`` states: the best of ``candidates`` by maximin distance."""
    from scipy.spatial.distance import pdist
    from scipy.stats import qmc

    rng = np.random.default_rng(seed)
    best, best_d = None, -1.0
    for _ in range(candidates):
        u = qmc.LatinHypercube(d=len(STATE_NAMES), seed=rng).random(n)
        dmin = float(pdist(u).min()) if n > 1 else 0.0
        if dmin > best_d:
            best, best_d = u, dmin
    return qmc.scale(best, ranges.lower, ranges.upper)


def train_surrogates(x: np.ndarray, y: np.ndarray, options: AeroOptions,
                     refs: tuple[float, float, float], return_smt: bool = False):
    """Fit one SMT kriging model per coefficient and export them.

    Parameters
    ----------
    x : ndarray, shape (n, 8)
        Training inputs (:data:`FEATURE_NAMES`).
    y : ndarray, shape (n, 6)
        Body-axis coefficients.
    options : AeroOptions
        Model kind, trend, restarts, seed.
    refs : tuple
        ``(S, b, c)``.

    return_smt : bool
        Also return the trained SMT models (for checks against SMT).

    Returns
    -------
    AeroSurrogates or (AeroSurrogates, list)
        Exported models (no validation error yet), and the SMT models if asked.
    """
    from smt.surrogate_models import GPX, KRG

    models, smt_models = [], []
    for j in range(y.shape[1]):
        if options.surrogate == "gpx":
            sm = GPX(poly=options.trend, corr="squar_exp", n_start=options.n_start,
                     seed=options.seed + j, print_global=False)
        else:
            sm = KRG(poly=options.trend, corr="squar_exp", n_start=options.n_start,
                     seed=options.seed + j, print_global=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sm.set_training_values(x, y[:, j])
            sm.train()
        model = export_smt(sm)
        if options.symmetric:
            model = symmetrized(model, MIRROR_FEATURES, int(MIRROR_COEFFICIENTS[j]))
        models.append(model)
        smt_models.append(sm)
    surr = AeroSurrogates(models=tuple(models), lower=x.min(axis=0), upper=x.max(axis=0),
                          S=refs[0], b=refs[1], c=refs[2])
    return (surr, smt_models) if return_smt else surr


def validation_errors(truth: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """Normalised RMS error per coefficient: ``rms(pred - truth) / std(truth)``."""
    err = np.sqrt(np.mean((pred - truth) ** 2, axis=0))
    scale = np.std(truth, axis=0)
    return err / np.where(scale > 0, scale, 1.0)


# ---------------------------------------------------------------------------- result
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

    def scalars(self) -> dict[str, float]:
        """Return the scalar results of :data:`SCALAR_OUTPUTS`."""
        return {n: float(getattr(self, n)) for n in SCALAR_OUTPUTS}

    def lf_coefficients_mapping(self) -> dict[str, float]:
        """Return the aerodynamic phi-theory coefficients ``K_L ... K_psi``."""
        return {n: float(getattr(self, n)) for n in ("K_L", "K_D", "K_phi", "K_theta", "K_psi")}


# ---------------------------------------------------------------------------- driver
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
    func : callable
        Module-level entry point of :mod:`~daimyo_mdao.components.avl_model`.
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
    call_index: int = 1,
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
    call_index : int
        Number of this call for ``options.fault_injection`` (test-only hook;
        :class:`AVLAeroComp` counts its designs).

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
                     fault=options.fault_for_call(call_index),
                     align_thrust=options.align_thrust,
                     max_trim=options.max_trim_deflection)
    worker = worker or default_worker(options.timeout)
    t1 = time.perf_counter()
    avl = call_avl(worker, analyse_avl, req, timeout=options.timeout)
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
        details=details,
    )


def aero_analysis(
    design: Mapping[str, float],
    options: AeroOptions = AeroOptions(),
    mass_model: str = "physical",
    worker: PersistentWorker | None = None,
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

    Returns
    -------
    AeroResult
        See :func:`analyse_wing`.
    """
    validate_design(design)
    geom = geometry_and_mass(design, mass_model=mass_model)
    wing = WingGeometry.from_geometry(geom, float(design["f_con"]))
    return analyse_wing(wing, options, (geom["ldelta_x"], geom["ldelta_y"]), worker)


# -------------------------------------------------------------------------- OpenMDAO
class AVLAeroComp(om.ExplicitComponent):
    """VLM aero block: geometry-block outputs to phi-theory K's and HF surrogates.

    Inputs are the geometry block's section arrays, references and cog plus
    ``f_con``; outputs are :data:`SCALAR_OUTPUTS` and the surrogate arrays
    ``surr_<name>`` of fixed shape (:func:`surrogate_array_shapes`). A design
    that AVL cannot analyse raises ``om.AnalysisError`` (never stale outputs).
    Derivatives are not provided: the block feeds the gradient-free outer BO
    and constant inputs of the inner problems.

    Attributes
    ----------
    n_calls : int
        Designs this component has analysed (the count that
        ``AeroOptions.fault_injection`` refers to).
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.n_calls = 0
        #: The last design's full result (details such as the static margin), or None.
        self.last_result: AeroResult | None = None

    def initialize(self):
        """Declare options."""
        self.options.declare("aero_options", default=AeroOptions(), types=AeroOptions,
                             desc="Settings of the aero block")

    def setup(self):
        """Declare inputs and outputs."""
        opts: AeroOptions = self.options["aero_options"]
        base = WingGeometry.rectangular(1.0, 0.3)
        for n, units, desc in (
            ("x_le", "m", "Leading-edge x of the symmetry, fuselage and tip sections"),
            ("y_le", "m", "Spanwise station of the three sections"),
            ("z_le", "m", "Leading-edge z of the three sections"),
            ("chord", "m", "Chord of the three sections"),
            ("twist", "rad", "Twist of the three sections"),
        ):
            self.add_input(n, val=getattr(base, n), units=units, desc=desc)
        self.add_input("f_con", val=0.625, desc="Elevon hinge position over the chord")
        self.add_input("S", val=base.S, units="m**2", desc="Reference area")
        self.add_input("b", val=base.b, units="m", desc="Reference span")
        self.add_input("c", val=base.c, units="m", desc="Reference chord S / b")
        self.add_input("x_cog", val=base.x_cog, units="m", desc="Centre of gravity x")
        self.add_input("z_cog", val=0.0, units="m", desc="Centre of gravity z")
        self.add_input("ldelta_x", val=-0.275, units="m", desc="Elevon lever arm in x")
        self.add_input("ldelta_y", val=0.35, units="m", desc="Elevon lever arm in y")
        for n in SCALAR_OUTPUTS:
            units, desc = SCALAR_META[n]
            self.add_output(n, val=0.0, units=units, desc=desc)
        for n, shape in surrogate_array_shapes(opts).items():
            self.add_output(f"surr_{n}", val=np.zeros(shape),
                            desc=f"HF surrogate array {n} (see AeroSurrogates.to_arrays)")

    def compute(self, inputs, outputs):
        """Run AVL, trim, fit and train for the current geometry."""
        opts: AeroOptions = self.options["aero_options"]
        wing = WingGeometry(
            x_le=inputs["x_le"].copy(), y_le=inputs["y_le"].copy(), z_le=inputs["z_le"].copy(),
            chord=inputs["chord"].copy(), twist=inputs["twist"].copy(),
            f_con=float(inputs["f_con"][0]), S=float(inputs["S"][0]), b=float(inputs["b"][0]),
            c=float(inputs["c"][0]), x_cog=float(inputs["x_cog"][0]),
            z_cog=float(inputs["z_cog"][0]),
        )
        self.n_calls += 1
        try:
            res = analyse_wing(wing, opts, (float(inputs["ldelta_x"][0]),
                                            float(inputs["ldelta_y"][0])), call_index=self.n_calls)
        except Exception as exc:
            if not exc.args or isinstance(exc.args[0], str):
                raise
            # OpenMDAO prepends its msginfo to args[0]: a non-string one (an OSError's
            # errno) would end as "TypeError: can only concatenate str" instead
            raise om.AnalysisError(f"aero: {type(exc).__name__}: {exc}") from exc
        self.last_result = res
        for n, v in res.scalars().items():
            outputs[n] = v
        for n, arr in res.surrogates.to_arrays().items():
            outputs[f"surr_{n}"] = arr


def surrogates_from_outputs(values: Mapping[str, Any], prefix: str = "surr_") -> AeroSurrogates:
    """Rebuild :class:`AeroSurrogates` from :class:`AVLAeroComp` outputs (e.g. ``prob``)."""
    names = ("x_train", "x_offset", "x_scale", "theta", "beta", "gamma", "y_offset", "y_scale",
             "is_linear", "lower", "upper", "refs", "validation_error")
    return AeroSurrogates.from_arrays({n: np.asarray(values[prefix + n]) for n in names})
