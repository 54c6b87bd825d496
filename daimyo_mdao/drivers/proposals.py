"""Proposal strategies of the BO driver: which designs to evaluate next.

:class:`~daimyo_mdao.drivers.bo_driver.DaimyoBODriver` asks its ``proposal`` option --
a :class:`ProposalStrategy`, the way ``om.DOEDriver`` asks its ``generator`` -- for
the points of each iteration::

    plan = strategy.propose(records, n, rng, context)

``records`` are the evaluations of the earlier iterations (:class:`~daimyo_mdao.
drivers.records.Record`: unit-cube point ``u``, ``success``, driver-scaled objectives
``y`` and constraints ``g``), ``n`` the number of points wanted, ``rng`` the
iteration's generator (``np.random.default_rng([seed, iteration])``, the only source
of randomness, so that a resumed run proposes what an uninterrupted one would) and
``context`` a :class:`ProposalContext` (dimension, constraint bounds, the warm start,
the run's Sobol continuation). The :class:`Plan` it returns holds ``n`` distinct
unit-cube points, their log acquisition values, a mode and the hyperparameters to
record (and to hand back as the next iteration's warm start). The driver stops when a
plan of mode ``"ei"`` or ``"hei"`` has a log acquisition below ``log(stop_fraction)``
plus the first such value; other modes never stop the run. Under MPI only rank 0
proposes, and the plan is broadcast: it must pickle.

:class:`SurrogateProposal` is the default and the paper's method: one kriging model
per objective and per constraint component fitted to the successful evaluations (warm
started from the previous iteration's hyperparameters), a GP classifier of the
failures fitted to all, the safe acquisition (:class:`~daimyo_mdao.drivers.
safe_acquisition.SafeAcquisition`: log (H)EI x P(feasible) x P(success)) maximised by
the acquisition optimiser, never within ``BOSettings.min_distance`` of an evaluated or
pending point, and ``n > 1`` proposals by kriging believer or constant liar. With too
few successes to fit a model it continues the run's Sobol sequence. The driver builds
it from its options ``settings``, ``surrogate``, ``classifier``,
``acquisition_optimizer``, ``batch_strategy`` and ``ref_point`` unless ``proposal``
is given.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import qmc

from daimyo_mdao.drivers.acquisition_optimizer import DifferentialEvolutionMaximizer
from daimyo_mdao.drivers.records import Record, is_feasible
from daimyo_mdao.drivers.safe_acquisition import IMPROVEMENT_MODES, LOG_FLOOR, SafeAcquisition
from daimyo_mdao.drivers.settings import BOSettings
from daimyo_mdao.surrogates.classifier import FailureClassifier
from daimyo_mdao.surrogates.gp import GPHyperparameters, KrigingSurrogate

__all__ = [
    "BATCH_STRATEGIES",
    "IMPROVEMENT_MODES",
    "Plan",
    "ProposalContext",
    "ProposalStrategy",
    "SurrogateProposal",
]

#: How pending proposals enter the surrogates within a batch.
BATCH_STRATEGIES = ("kriging_believer", "constant_liar")


@dataclass
class Plan:
    """The proposals of one iteration.

    Attributes
    ----------
    points : numpy.ndarray
        Unit-cube points, shape (n, d), in evaluation order.
    log_acq : numpy.ndarray
        Log acquisition value of each point, shape (n,) (recorded; the first one
        enters the stopping test for modes ``"ei"`` and ``"hei"``).
    mode : str
        ``"ei"``, ``"hei"`` (improvement of one or several objectives),
        ``"feasibility"`` (no feasible point yet), ``"space-filling"`` (too few
        successes to model) or a custom strategy's own name.
    hyper : dict or None
        JSON-serialisable state recorded with every case of the iteration and given
        back as :attr:`ProposalContext.warm` at the next one (the surrogates'
        hyperparameters for :class:`SurrogateProposal`).
    scale : float or None
        What the stop rule measures the acquisition against (same units): for
        ``"hei"`` the hypervolume the feasible front already dominates (with the
        acquisition's reference point). None (``"ei"``, or a custom strategy that
        does not say): the first iteration's acquisition is the scale
        (:mod:`daimyo_mdao.drivers.stop_rule`).
    """

    points: np.ndarray
    log_acq: np.ndarray
    mode: str
    hyper: dict[str, Any] | None
    scale: float | None = None


@dataclass(frozen=True)
class ProposalContext:
    """What a strategy knows of the run besides the records.

    Attributes
    ----------
    dim : int
        Dimension of the unit cube (size of the design vector).
    con_lower, con_upper : numpy.ndarray
        Driver-scaled constraint bounds (an equality constraint as a narrow band).
    iteration : int
        The iteration being planned (1, 2, ...).
    warm : dict or None
        :attr:`Plan.hyper` of the previous iteration (read back from the cases on
        resume); None at the first iteration.
    space_filling : callable
        ``space_filling(count) -> (count, dim)``: the points of the run's scrambled
        Sobol sequence that follow the initial design for this iteration.
    msginfo : str
        The driver's name, for error messages.
    map : callable or None
        ``map(fn, items) -> [fn(item) for item in items]`` for independent tasks (the
        surrogate fits) that other MPI ranks may compute while this one does the rest
        (:meth:`~daimyo_mdao.mpi_pool.RankPool.map`: the same results bit for bit);
        None: compute them here.
    """

    dim: int
    con_lower: np.ndarray
    con_upper: np.ndarray
    iteration: int
    warm: dict[str, Any] | None
    space_filling: Callable[[int], np.ndarray]
    msginfo: str = "DaimyoBODriver"
    map: Callable[[Callable[[Any], Any], Sequence[Any]], list] | None = None

    def is_feasible(self, g: np.ndarray | None) -> bool:
        """Whether driver-scaled constraint values ``g`` lie within the bounds."""
        return is_feasible(g, self.con_lower, self.con_upper)


class ProposalStrategy(abc.ABC):
    """Base class of the driver's ``proposal`` option (see the module docstring)."""

    @abc.abstractmethod
    def propose(self, records: Sequence[Record], n: int, rng: np.random.Generator,
                context: ProposalContext) -> Plan:
        """Return ``n`` points to evaluate next.

        Parameters
        ----------
        records : sequence of Record
            The evaluations of the earlier iterations, in evaluation order.
        n : int
            Number of points wanted (the batch size, or what the budget leaves).
        rng : numpy.random.Generator
            The iteration's generator, the only source of randomness.
        context : ProposalContext
            Dimension, constraint bounds, warm start, Sobol continuation.

        Returns
        -------
        Plan
            ``n`` unit-cube points and what to record with them.
        """


def _stop_scale(mode: str, y_feasible: np.ndarray, ref: np.ndarray | None) -> float | None:
    """Return :attr:`Plan.scale`: the hypervolume the feasible front dominates (``hei``)."""
    from daimyo_mdao.pareto import hypervolume

    if mode != "hei" or ref is None or len(y_feasible) == 0:
        return None
    value = float(hypervolume(y_feasible, np.asarray(ref, float)))
    return value if math.isfinite(value) and value > 0.0 else None


def check_callable(name: str, value: Any) -> None:
    """Refuse a value that is neither None nor a callable (a surrogate factory)."""
    if value is not None and not callable(value):
        raise TypeError(
            f"option '{name}' must be a callable returning a fresh model, got {value!r}")


def check_maximizer(name: str, value: Any) -> None:
    """Refuse a value that is neither None nor an object with ``maximize``."""
    if value is not None and not hasattr(value, "maximize"):
        raise TypeError(f"option '{name}' needs a 'maximize(func, dim, rng, seeds)' method")


class SurrogateProposal(ProposalStrategy):
    """Kriging surrogates, failure classifier and the safe (H)EI (the paper's method).

    Parameters
    ----------
    settings : BOSettings, optional
        Surrogate and acquisition settings (default ``BOSettings()``).
    surrogate : callable, optional
        Returns a fresh objective/constraint surrogate (``fit``, ``predict``,
        ``condition``, ``hyperparameters_``); None: :class:`KrigingSurrogate`.
    classifier : callable, optional
        Returns a fresh failure classifier (``fit``, ``predict``); None:
        :class:`FailureClassifier`.
    optimizer : object, optional
        Has ``maximize(func, dim, rng, seeds)``; None:
        :class:`DifferentialEvolutionMaximizer`.
    batch_strategy : {"kriging_believer", "constant_liar"}
        How pending proposals enter the surrogates within a batch.
    ref_point : array_like, optional
        Fixed HEI reference point (driver-scaled); None: from the data.
    """

    def __init__(self, settings: BOSettings | None = None,
                 surrogate: Callable[[], Any] | None = None,
                 classifier: Callable[[], Any] | None = None, optimizer: Any = None,
                 batch_strategy: str = "kriging_believer",
                 ref_point: Sequence[float] | np.ndarray | None = None) -> None:
        settings = BOSettings() if settings is None else settings
        if not isinstance(settings, BOSettings):
            raise TypeError(f"settings must be a BOSettings, got {settings!r}")
        check_callable("surrogate", surrogate)
        check_callable("classifier", classifier)
        check_maximizer("optimizer", optimizer)
        if batch_strategy not in BATCH_STRATEGIES:
            raise ValueError(f"batch_strategy must be one of {BATCH_STRATEGIES}, "
                             f"got {batch_strategy!r}")
        self.settings = settings
        self.surrogate = surrogate
        self.classifier = classifier
        self.optimizer = optimizer
        self.batch_strategy = batch_strategy
        self.ref_point = None if ref_point is None else np.asarray(ref_point, float).ravel()

    def _new_surrogate(self) -> Any:
        if self.surrogate is not None:
            return self.surrogate()
        s = self.settings
        return KrigingSurrogate(poly=s.trend, noise=s.noise, noise_bounds=s.noise_bounds)

    def _new_classifier(self) -> Any:
        return FailureClassifier() if self.classifier is None else self.classifier()

    def propose(self, records: Sequence[Record], n: int, rng: np.random.Generator,
                context: ProposalContext) -> Plan:
        """Return the proposals of an iteration (see :meth:`ProposalStrategy.propose`)."""
        settings = self.settings
        d = context.dim
        warm = context.warm
        u_all = np.array([r.u for r in records]).reshape(-1, d)
        ok = np.array([r.success for r in records], dtype=bool)
        n_ok = int(ok.sum())
        min_points = 3 if settings.trend == "constant" else d + 2
        if n_ok < min_points:
            # too few successes to model: continue the Sobol sequence
            return Plan(context.space_filling(n), np.zeros(n), "space-filling", warm)

        u_ok = u_all[ok]
        y_ok = np.array([r.y for r in records if r.success])
        g_ok = np.array([r.g for r in records if r.success]).reshape(n_ok, -1)
        feas = np.array([context.is_feasible(r.g) for r in records if r.success], dtype=bool)
        warm_obj = (warm or {}).get("obj") or [None] * y_ok.shape[1]
        warm_con = (warm or {}).get("con") or [None] * g_ok.shape[1]
        # the fits are independent: under MPI the waiting ranks take some of them
        # (context.map), the classifier last in the list, as it is usually the largest
        fits = [(self._new_surrogate, (u_ok, y_ok[:, k], _hyper(warm_obj, k)))
                for k in range(y_ok.shape[1])]
        fits += [(self._new_surrogate, (u_ok, g_ok[:, k], _hyper(warm_con, k)))
                 for k in range(g_ok.shape[1])]
        if not np.all(ok):
            fits.append((self._new_classifier, (u_all, ok)))
        models = (context.map or _serial_map)(_fit, fits)
        obj_models = models[:y_ok.shape[1]]
        con_models = models[y_ok.shape[1]:y_ok.shape[1] + g_ok.shape[1]]
        classifier = None if np.all(ok) else models[-1]
        hyper = {
            "obj": [m.hyperparameters_.to_dict() for m in obj_models],
            "con": [m.hyperparameters_.to_dict() for m in con_models],
        }
        optimizer = self.optimizer or DifferentialEvolutionMaximizer()

        n_obj = y_ok.shape[1]
        mode = ("ei" if n_obj == 1 else "hei") if np.any(feas) else "feasibility"
        normals = None
        if mode == "hei" and settings.hei == "mc":
            from scipy.special import ndtri

            base = qmc.Sobol(n_obj, scramble=True, rng=rng).random(settings.n_mc_samples)
            normals = ndtri(np.clip(base, 1e-12, 1.0 - 1e-12))
        ref = self.ref_point
        if ref is not None and ref.size != n_obj:
            raise ValueError(f"{context.msginfo}: ref_point has {ref.size} entries, "
                             f"the problem has {n_obj} objectives")

        pending: list[np.ndarray] = []
        feas_u = u_ok[feas]
        points, values = [], []
        for j in range(n):
            taken = np.vstack([u_all] + pending) if pending else u_all
            acq = SafeAcquisition(obj_models, con_models, context.con_lower,
                                  context.con_upper, classifier, mode, feas_u, ref, settings,
                                  normals, taken)
            if ref is None and acq.ref is not None:
                ref = acq.ref  # fixed for the rest of the batch
            seeds = acq.seed_points()
            res = optimizer.maximize(acq, d, rng, seeds)
            if res.value <= LOG_FLOOR and acq.min_success > 0.0:
                # nowhere is success likelier than min_success_probability: fall back to
                # the plain product (the paper's s-EI) rather than a blind point
                acq.min_success = 0.0
                res = optimizer.maximize(acq, d, rng, seeds)
            x = self._distinct(res, taken, rng, d)
            value = float(acq(x[None, :])[0])
            points.append(x)
            values.append(value)
            pending.append(x[None, :])
            if j + 1 < n:
                obj_models, con_models, feas_u = self._believe(x, obj_models, con_models,
                                                               feas_u, context)
        # the classifier's probability of success at each proposal, recorded for its
        # calibration against the outcomes (1 while nothing has failed)
        pts = np.array(points)
        hyper["p_success"] = ([float(p) for p in classifier.predict(pts)]
                              if classifier is not None else [1.0] * len(points))
        scale = _stop_scale(mode, y_ok[feas], ref)
        if scale is not None:
            hyper["stop_scale"] = scale  # recorded: a resumed run replays the stop rule
        return Plan(pts, np.array(values), mode, hyper, scale)

    def _distinct(self, res: Any, taken: np.ndarray, rng: np.random.Generator,
                  dim: int) -> np.ndarray:
        """Return the best candidate farther than ``min_distance`` from every taken point."""
        tol = self.settings.min_distance
        cands = np.vstack([res.x[None, :], res.candidates])
        for c in cands:
            if taken.size == 0 or np.min(np.linalg.norm(taken - c, axis=1)) > tol:
                return np.clip(c, 0.0, 1.0)
        return rng.random(dim)

    def _believe(self, x: np.ndarray, obj_models: list, con_models: list,
                 feas_u: np.ndarray, context: ProposalContext
                 ) -> tuple[list, list, np.ndarray]:
        """Condition the surrogates on a pending point (kriging believer / constant liar)."""
        xb = x[None, :]
        if self.batch_strategy == "kriging_believer":
            y_lie = [float(m.predict(xb, return_variance=False)[0]) for m in obj_models]
        else:
            y_lie = [float(np.min(m.y_train_)) for m in obj_models]
        g_lie = [float(m.predict(xb, return_variance=False)[0]) for m in con_models]
        new_obj = [m.condition(xb, [v]) for m, v in zip(obj_models, y_lie)]
        new_con = [m.condition(xb, [v]) for m, v in zip(con_models, g_lie)]
        g_arr = np.array(g_lie)
        if g_arr.size == 0 or (np.all(g_arr >= context.con_lower)
                               and np.all(g_arr <= context.con_upper)):
            feas_u = np.vstack([feas_u, xb])
        return new_obj, new_con, feas_u


def _fit(task: tuple) -> Any:
    """Fit one model: ``(factory, fit arguments)`` (a task of ``context.map``)."""
    factory, args = task
    return factory().fit(*args)


def _serial_map(fn: Callable[[Any], Any], items: Sequence[Any]) -> list:
    return [fn(item) for item in items]


def _hyper(items: list, k: int) -> GPHyperparameters | None:
    if k >= len(items) or items[k] is None:
        return None
    return GPHyperparameters.from_dict(items[k])
