"""The driver's acquisition: log of (H)EI x P(feasible) x P(success) on the unit cube."""

from __future__ import annotations

from typing import Any

import numpy as np

from daimyo_mdao.drivers.settings import BOSettings
from daimyo_mdao.pareto import non_dominated, reference_point
from daimyo_mdao.surrogates.acquisition import (
    HypervolumeImprovement,
    log_expected_improvement,
    log_probability_of_feasibility,
)

__all__ = ["IMPROVEMENT_MODES", "LOG_FLOOR", "SafeAcquisition"]

LOG_FLOOR = -1e12  # log-acquisition floor (excluded points, zero probabilities)
IMPROVEMENT_MODES = ("ei", "hei")


class SafeAcquisition:
    """Log of EI / HEI x P(feasible) x P(success) over unit-cube points.

    Parameters
    ----------
    obj_models, con_models : list
        Fitted surrogates (``predict(u) -> (mean, variance)``) of the objectives and
        of the constraint components.
    con_lower, con_upper : numpy.ndarray
        Constraint bounds (driver-scaled; equality constraints as a narrow band).
    classifier : object or None
        Failure classifier (``predict(u) -> P(success)``); None when nothing failed.
    mode : {"ei", "hei", "feasibility"}
        Improvement of one or several objectives, or (no feasible point yet) the
        probability of feasibility alone.
    feas_u : numpy.ndarray
        Unit-cube points considered feasible (evaluated, plus believed pending ones).
    ref : numpy.ndarray or None
        HEI reference point; None: :func:`daimyo_mdao.pareto.reference_point` of the
        kriging means at ``feas_u`` with ``settings.ref_margin``.
    settings : BOSettings
        Driver settings.
    normals : numpy.ndarray or None
        Base samples for the Monte Carlo HEI; None for the closed form.
    taken : numpy.ndarray
        Evaluated and pending points; the acquisition is zero within
        ``settings.min_distance`` of them.
    """

    def __init__(self, obj_models: list, con_models: list, con_lower: np.ndarray,
                 con_upper: np.ndarray, classifier: Any, mode: str, feas_u: np.ndarray,
                 ref: np.ndarray | None, settings: BOSettings, normals: np.ndarray | None,
                 taken: np.ndarray) -> None:
        self.obj_models = obj_models
        self.con_models = con_models
        self.con_lower = con_lower
        self.con_upper = con_upper
        self.classifier = classifier
        self.mode = mode
        self.feas_u = feas_u
        self.taken = taken
        self.min_distance = settings.min_distance
        self.min_success = settings.min_success_probability
        self.ref = None
        self.best = None
        self.hei = None
        if mode in IMPROVEMENT_MODES:
            means = np.column_stack([m.predict(feas_u, return_variance=False)
                                     for m in obj_models])
            if mode == "ei":
                self.best = float(means[:, 0].min())
            else:
                front = means[non_dominated(means)]
                if ref is None:
                    # the paper's r = y_max + epsilon (the framework's one rule, see
                    # daimyo_mdao.pareto), over the means at the feasible points
                    ref = reference_point(means, settings.ref_margin)
                self.ref = ref
                method = "exact" if normals is None else "mc"
                self.hei = HypervolumeImprovement(front, ref, method, normals)
                self.front_u = feas_u[non_dominated(means)]

    def seed_points(self) -> np.ndarray | None:
        """Unit-cube incumbents to seed the acquisition optimiser."""
        if self.mode == "ei":
            means = self.obj_models[0].predict(self.feas_u, return_variance=False)
            return self.feas_u[np.argsort(means)[:5]]
        if self.mode == "hei":
            return self.front_u
        return None

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Log acquisition at unit-cube points ``u`` (N, d) -> (N,), finite."""
        u = np.atleast_2d(u)
        total = np.zeros(u.shape[0])
        if self.mode in IMPROVEMENT_MODES:
            preds = [m.predict(u) for m in self.obj_models]
            mean = np.column_stack([p[0] for p in preds])
            std = np.sqrt(np.column_stack([p[1] for p in preds]))
            if self.mode == "ei":
                total += log_expected_improvement(mean[:, 0], std[:, 0], self.best)
            else:
                total += self.hei.log(mean, std)
        for k, m in enumerate(self.con_models):
            mu, var = m.predict(u)
            total += log_probability_of_feasibility(mu, np.sqrt(var), self.con_lower[k],
                                                    self.con_upper[k])
        if self.classifier is not None:
            p_ok = self.classifier.predict(u)
            with np.errstate(divide="ignore"):
                total += np.log(p_ok)
            total[p_ok < self.min_success] = LOG_FLOOR
        if self.min_distance > 0.0 and self.taken.size:
            d2 = np.min(np.sum((u[:, None, :] - self.taken[None, :, :]) ** 2, axis=2), axis=1)
            total[d2 < self.min_distance**2] = LOG_FLOOR
        return np.maximum(np.nan_to_num(total, nan=LOG_FLOOR, neginf=LOG_FLOOR), LOG_FLOOR)
