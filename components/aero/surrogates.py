"""Kriging surrogates of AVL's body-axis coefficients, exported as arrays.

DoE states are sampled in ``alpha`` (``atan2(-v_z, v_x)``), ``beta`` (AVL's
sign: ``asin(-v_y / |v|)``, positive with the body moving towards the right
wing, -y here), the elevons ``delta1`` (right), ``delta2`` (left) (rad,
trailing edge down) and the nondimensional body rates ``p b/2V``, ``q c/2V``,
``r b/2V`` about the DESIGN.md body axes (x thrust, y left, z up). The
surrogates' inputs (:data:`~daimyo_mdao.components.aero.frames.FEATURE_NAMES`)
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
:func:`~daimyo_mdao.components.aero.avl_worker.analyse_avl`), and AVL runs the DoE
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

import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from daimyo_mdao.components.aero.frames import (
    AVL_COEFFICIENTS,
    FEATURE_NAMES,
    MIRROR_COEFFICIENTS,
    MIRROR_FEATURES,
    STATE_NAMES,
)
from daimyo_mdao.components.aero.options import AeroOptions, StateRanges
from daimyo_mdao.components.constants import RHO
from daimyo_mdao.surrogates.kriging import (
    KrigingArrays,
    export_smt,
    predict_many,
    stack,
    symmetrized,
)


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
