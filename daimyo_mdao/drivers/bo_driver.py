"""Bayesian-optimisation driver for OpenMDAO: multi-objective, noisy, failure-aware, resumable.

This is the paper's outer-loop optimiser (Section "Outer loop conceptual design" and
Appendix "Bayesian optimization") as an ``om.Driver``:

1. the design variables are mapped to the unit cube from their (driver-scaled)
   bounds; unbounded ones are refused (:mod:`daimyo_mdao.drivers.design_space`);
2. an initial design of ``11 d - 5`` scrambled Sobol points (``n_initial``), seeded;
3. per iteration the ``proposal`` strategy proposes ``q`` points from the evaluations
   so far (:mod:`daimyo_mdao.drivers.proposals`). The default,
   :class:`~daimyo_mdao.drivers.proposals.SurrogateProposal`, fits one kriging model
   per objective and per constraint component (Matérn 5/2, nugget by maximum
   likelihood, hyperparameters warm-started from the previous iteration) to the
   successful evaluations and a GP classifier of the failures to all, and maximises
   the safe acquisition -- (H)EI x P(feasible) x P(success), zero where success is
   less likely than ``BOSettings.min_success_probability``, in log form -- by
   differential evolution and an L-BFGS-B polish, never within
   ``BOSettings.min_distance`` of an evaluated or pending point; a batch by kriging
   believer (or constant liar);
4. stop after ``max_iterations`` (paper: 200), ``max_evaluations``, or when the run
   has converged (:mod:`daimyo_mdao.drivers.stop_rule`): by default the maximum
   acquisition stays below ``stop_fraction`` (paper: 0.1 %) of what the feasible front
   already dominates for ``stop_patience`` iterations and the front did not grow by
   more over them; ``stop_rule="first"`` is the paper's rule (below ``stop_fraction``
   of the first iteration's acquisition), which ends runs early on fronts still far
   from converged (``benchmarks/bo.py --stop-rule``).

Failures. An evaluation that raises one of ``failure_exceptions`` (default
``om.AnalysisError``) or returns a non-finite objective or constraint is recorded with
``success = 0``; it never enters an objective or constraint surrogate, only the
classifier. Other exceptions propagate (they are bugs, not failed designs); the
recorder keeps every case before them, so the run resumes.

Recording and resume (every case carries the driver's state in its ``msg``;
``resume=True`` goes on exactly as the uninterrupted run would):
:mod:`daimyo_mdao.drivers.resume`. Parallel evaluation under MPI (``mpirun -n P``,
model groups of ``procs_per_model`` processes, designs dealt as ``om.DOEDriver`` deals
its cases, recorded on rank 0 in the serial order): :mod:`daimyo_mdao.drivers.
mpi_dealing`. ``q="auto"`` and ``q=1`` (the default) both mean one proposal per model
group: ``q = n_groups`` under MPI, 1 serially; a resumed run keeps the recorded batch
size (unless an explicit ``q > 1`` is given).

Batched evaluation. Before a serial batch of several designs (the initial design, a
batch of ``q`` proposals) the driver hands their design-variable values (model units,
one dict per design, keyed like ``get_design_var_values``) to every subsystem of the
model that has a method ``prefetch_design_batch(cases)``; such a subsystem may compute
them all at once and serve the following evaluations from its results (the tuning
problem's flights do: :class:`~daimyo_mdao.components.flight.emulator_comp.EmulatorComp`). Each
design still goes through ``run_model`` and the recorder, in the same order, with the
same values.

Results after ``run_driver()``: :attr:`DaimyoBODriver.evaluated` (an
:class:`EvaluatedSet`), :meth:`DaimyoBODriver.pareto_set`, :meth:`DaimyoBODriver.best`,
:attr:`DaimyoBODriver.hypervolume_history` (one value after the initial design and one
per iteration, in the objectives' model units, with the reference-point rule of
:mod:`daimyo_mdao.pareto`; the progress lines and ``summary.json`` report the same
numbers). With one objective the model is left at the best point (its outputs are
restored, not recomputed), so the driver can serve as the inner tuner of a nested
subproblem; ``run_driver`` reports failure when no successful feasible point was
found. Nothing is written to stdout; ``verbose=True`` prints progress on stderr.

Ambiguities resolved: the HEI reference point is the paper's ``y_max + epsilon`` with
the maxima over the feasible evaluations and ``epsilon = ref_margin`` times their
range (a reference at the current front's nadir was tried and traps the search: the
front's range shrinks, the reference follows it and the rest of the front is never
rewarded); the stopping test uses the full safe acquisition (EI x P(feasible) x
P(success)); noisy incumbents are the kriging means at the evaluated points
(plug-in), while the reported Pareto set and best point use the observed values.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import openmdao.api as om
from openmdao.core.driver import Driver, RecordingDebugging

from daimyo_mdao.drivers.design_space import DesignSpace
from daimyo_mdao.drivers.mpi_dealing import MPIDealing
from daimyo_mdao.drivers.progress import RunClock
from daimyo_mdao.drivers.proposals import (
    BATCH_STRATEGIES,
    IMPROVEMENT_MODES,
    Plan,
    ProposalContext,
    ProposalStrategy,
    SurrogateProposal,
    check_callable,
    check_maximizer,
)
from daimyo_mdao.drivers.records import (
    EvaluatedSet,
    Record,
    Task,
    flatten,
    split_vector,
)
from daimyo_mdao.drivers.resume import Resume
from daimyo_mdao.drivers.settings import BOSettings
from daimyo_mdao.drivers.stop_rule import STOP_RULES, StopRule
from daimyo_mdao.mpi_pool import RankPool, call_on_root_with_helpers
from daimyo_mdao.pareto import hypervolume, hypervolume_history, non_dominated, run_reference_point
from daimyo_mdao.threads import blas_limit

__all__ = ["DaimyoBODriver", "EvaluatedSet"]


def _hms(seconds: float) -> str:
    """Format seconds as ``h:mm:ss``."""
    s = int(round(max(seconds, 0.0)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _check_q(name: str, value: Any) -> None:
    if value == "auto":
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"option '{name}' must be an integer >= 1 or 'auto', got {value!r}")


class DaimyoBODriver(DesignSpace, MPIDealing, Resume, Driver):
    """Bayesian-optimisation driver (EGO / hypervolume EGO with failure classification).

    Parameters
    ----------
    **kwargs : dict
        Options, see ``_declare_options``.

    Attributes
    ----------
    evaluated : EvaluatedSet
        Every evaluation of the last run (including resumed ones).
    hypervolume_history : list of float
        Hypervolume of the feasible evaluated set after the initial design and after
        each iteration, with :attr:`hypervolume_ref_point`, in the objectives' model
        units (the driver-scaled hypervolume divided by the product of the objectives'
        scalers; for one objective: ``ref - best``).
    hypervolume_ref_point : numpy.ndarray or None
        Reference point of that history (driver-scaled objectives): ``ref_point`` or
        :func:`daimyo_mdao.pareto.run_reference_point` (the initial design's maxima
        plus ``ref_margin`` times its range).
    stop_reason : str
        Why the last run stopped.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.supports["optimization"] = True
        self.supports["inequality_constraints"] = True
        self.supports["equality_constraints"] = True
        self.supports["two_sided_constraints"] = True
        self.supports["linear_constraints"] = True
        self.supports["multiple_objectives"] = True
        self.supports["integer_design_vars"] = False
        self.supports["gradients"] = False
        self.supports["distributed_design_vars"] = False
        self.supports._read_only = True
        self._rec_meta: dict[str, Any] = {"success": 1, "msg": ""}
        self._resume_records: list[Record] | None = None
        self._resume_loaded = False
        self._records: list[Record] = []
        self.evaluated: EvaluatedSet | None = None
        self.hypervolume_history: list[float] = []
        self.hypervolume_ref_point: np.ndarray | None = None
        self.stop_reason = ""
        self._stop = StopRule(0.0)
        self._q = 1

    def _declare_options(self) -> None:
        declare = self.options.declare
        declare("n_initial", default=None, types=(int, type(None)), allow_none=True,
                desc="Initial Sobol design size; None: 11 d - 5 (paper), d = design vector size")
        declare("max_iterations", default=200, types=int, lower=0,
                desc="BO iterations after the initial design (paper: 200)")
        declare("max_evaluations", default=None, types=(int, type(None)), allow_none=True,
                desc="Total evaluation budget including the initial design; None: no limit")
        declare("q", default=1, types=(int, str), check_valid=_check_q,
                desc="Proposals per iteration (batch size); 1 (default) or 'auto': one per "
                     "model group under MPI (P / procs_per_model), 1 serially")
        declare("procs_per_model", default=1, types=int, lower=1,
                desc="Processes per model under MPI; the P processes form P / procs_per_model "
                     "groups that evaluate designs in parallel")
        declare("batch_strategy", default="kriging_believer", values=BATCH_STRATEGIES,
                desc="How pending proposals enter the surrogates within a batch")
        declare("stop_fraction", default=1e-3, types=(int, float), lower=0.0,
                desc="Convergence threshold of the stop rule (paper: 0.1 %, see "
                     "stop_rule); 0 disables")
        declare("stop_patience", default=5, types=int, lower=1,
                desc="Consecutive iterations the stop condition must hold (front rule)")
        declare("stop_rule", default="front", values=STOP_RULES,
                desc="'front': acquisition below stop_fraction x the front's hypervolume "
                     "(one objective: the spread of the values) for stop_patience "
                     "iterations, and the front grew no more; 'first': below stop_fraction "
                     "x the first iteration's acquisition (the paper's rule)")
        declare("give_up_after_initial", default=False, types=bool,
                desc="Stop after the initial design when none of its evaluations "
                     "succeeded (stop_reason 'no success in the initial design'): for "
                     "inner loops where a failed initial design is the evidence that "
                     "the whole space fails, and the iterations would only confirm it")
        declare("seed", default=0, types=int, lower=0,
                desc="Seed; iteration t draws from np.random.default_rng([seed, t])")
        declare("resume", default=False, types=bool,
                desc="Continue from the cases in resume_file without re-evaluating them")
        declare("resume_file", default=None, types=(str, Path, type(None)), allow_none=True,
                desc="Case file to resume from; None: the driver's first SqliteRecorder")
        declare("ref_point", default=None, types=(list, tuple, np.ndarray, type(None)),
                allow_none=True,
                desc="Fixed objective-space reference point (driver-scaled) for the "
                     "hypervolume history and the default proposal's HEI; None: from the "
                     "data (daimyo_mdao.pareto, BOSettings.ref_margin)")
        declare("failure_exceptions", default=(om.AnalysisError,), types=tuple,
                desc="Exceptions that mark an evaluation as failed instead of stopping the run")
        declare("settings", default=BOSettings(), types=BOSettings,
                desc="Surrogate and acquisition settings")
        declare("surrogate", default=None, allow_none=True,
                check_valid=check_callable,
                desc="Callable returning a fresh objective/constraint surrogate "
                     "(fit/predict/condition/hyperparameters_); None: KrigingSurrogate")
        declare("classifier", default=None, allow_none=True, check_valid=check_callable,
                desc="Callable returning a fresh failure classifier (fit/predict); "
                     "None: FailureClassifier")
        declare("acquisition_optimizer", default=None, allow_none=True,
                check_valid=check_maximizer,
                desc="Object with maximize(func, dim, rng, seeds); None: "
                     "DifferentialEvolutionMaximizer()")
        declare("initial_points", default=None, allow_none=True,
                types=(list, tuple, np.ndarray, type(None)),
                desc="Known designs evaluated first, replacing the first Sobol points of the "
                     "initial design: an (k, n) array or a list of {name: value} dicts, in "
                     "the values the driver sees (model units unless ref/scaler are given)")
        declare("restore_best", default=True, types=bool,
                desc="One objective: leave the model at the best point after the run")
        declare("proposal", default=None, types=(ProposalStrategy, type(None)),
                allow_none=True,
                desc="Proposal strategy (a daimyo_mdao.drivers.proposals.ProposalStrategy: "
                     "propose(records, n, rng, context) -> Plan); None: SurrogateProposal "
                     "built from settings, surrogate, classifier, acquisition_optimizer, "
                     "batch_strategy and ref_point")
        declare("verbose", default=False, types=bool, desc="Progress on stderr")

    # ------------------------------------------------------------------ setup
    def _get_name(self) -> str:
        return "DaimyoBO"

    def _setup_comm(self, comm: Any) -> Any:
        """Return this process's model-group communicator (:meth:`MPIDealing._split_comm`)."""
        return self._split_comm(comm)

    def _setup_recording(self) -> None:
        """Record on rank 0 of the problem's communicator only (every case passes there)."""
        self._record_on_rank_zero()
        super()._setup_recording()

    def _setup_driver(self, problem: om.Problem) -> None:
        super()._setup_driver(problem)
        self._setup_spaces()
        self._blank_sources = self._recorded_responses(problem)
        if self.options["resume"] and not self._resume_loaded:
            self._resume_records = self._load_resume()
            self._resume_loaded = True
            self._check_same_resume()

    def _get_recorder_metadata(self, case_name: str) -> dict[str, Any]:
        meta = dict(self._rec_meta)
        meta["name"] = case_name
        meta.setdefault("timestamp", None)
        return meta

    # ------------------------------------------------------------------- util
    def _log(self, text: str) -> None:
        comm = self._problem_comm
        if self.options["verbose"] and (comm is None or comm.rank == 0):
            sys.stderr.write(f"[DaimyoBO] {text}\n")
            sys.stderr.flush()

    # -------------------------------------------------------------- evaluation
    def _new_record(self, task: Task) -> Record:
        return Record(iteration=task.iteration, index=task.index,
                      u=np.clip(np.asarray(task.u, dtype=float), 0.0, 1.0), success=False,
                      mode=task.mode, hyper=task.hyper, log_acq=task.log_acq, q=self._q)

    def _compute(self, rec: Record) -> None:
        """Run the model at the point set and fill ``rec`` (failure_exceptions: failed)."""
        model = self._problem().model
        self._blank_responses()  # a failed evaluation leaves NaN, not the last design's values
        try:
            with model._relevance.nonlinear_active("iter"):
                self._run_solve_nonlinear()
        except self.options["failure_exceptions"] as err:
            rec.error = f"{type(err).__name__}: {err}"
        rec.x_model = flatten(self.get_design_var_values(driver_scaling=False), self._dv_layout)
        if not rec.error:
            y = flatten(self.get_objective_values(), self._obj_layout)
            g = flatten(self.get_constraint_values(), self._con_layout)
            if np.all(np.isfinite(y)) and np.all(np.isfinite(g)):
                rec.success, rec.y, rec.g = True, y, g
                rec.y_model = flatten(self.get_objective_values(driver_scaling=False),
                                      self._obj_layout)
                rec.g_model = flatten(self.get_constraint_values(driver_scaling=False),
                                      self._con_layout)
            else:
                rec.error = "non-finite objective or constraint"

    def _evaluate_tasks(self, tasks: list[Task]) -> None:
        """Evaluate and record ``tasks`` in order, appending to ``self._records``."""
        if self._n_groups == 1:
            if len(tasks) > 1:
                self._prefetch(tasks)
            for task in tasks:
                self._evaluate(task)
        else:
            self._evaluate_parallel(tasks)

    def _prefetch(self, tasks: list[Task]) -> None:
        """Announce the design-variable values of ``tasks`` to the model's batch hooks."""
        model = self._problem().model
        hooks = [s for s in model.system_iter(include_self=True, recurse=True)
                 if callable(getattr(s, "prefetch_design_batch", None))]
        if not hooks:
            return
        cases = []
        for task in tasks:
            self._set_point(self._new_record(task).u)
            cases.append({k: np.array(v, dtype=float, copy=True)
                          for k, v in self.get_design_var_values(driver_scaling=False).items()})
        for hook in hooks:
            hook.prefetch_design_batch(cases)

    def _evaluate(self, task: Task) -> None:
        """Run the model at one task's point and record the case (one model group)."""
        rec = self._new_record(task)
        self._set_point(rec.u)
        t0 = time.perf_counter()
        # an exception that escapes the block still records the case: mark it incomplete
        self._rec_meta = {"success": 0, "msg": rec.to_msg(complete=False)}
        with RecordingDebugging(self._get_name(), self.iter_count, self):
            self._compute(rec)
            self._rec_meta = {"success": int(rec.success), "msg": rec.to_msg()}
        self.iter_count += 1
        self._keep(rec, time.perf_counter() - t0)

    def _keep(self, rec: Record, seconds: float, state: tuple | None = None,
              where: str = "") -> None:
        """Append an evaluated record; keep the model state of a new best (one objective)."""
        if rec.success and self._is_new_best(rec):
            if state is None:
                model = self._problem().model
                state = (model._outputs.asarray(copy=True), model._inputs.asarray(copy=True))
            rec.snapshot = (state[0], state[1])
            for other in self._records:
                other.snapshot = None
        status = "ok" if rec.success else f"FAILED ({rec.error})"
        self._records.append(rec)
        self._log(f"it {rec.iteration} #{rec.index}: {status} in {seconds:.2f} s{where}"
                  f" | {self._progress()}")

    def _progress(self) -> str:
        """Return ``done/planned designs, failures, hypervolume, elapsed, time left``.

        The hypervolume is that of the feasible evaluations so far, in model units, with
        the reference point of the evaluations so far (:meth:`_reference_point`): once
        the initial design is done, the value ``hypervolume_history`` and
        ``summary.json`` hold for the same evaluations. Before, the reference point is
        not fixed yet and no number is printed (``summary.json`` holds the values of
        those evaluations with the reference point of the whole initial design). The
        time left is :class:`~daimyo_mdao.drivers.progress.RunClock`'s estimate of the
        budget's remainder, the initial design and the iterations timed apart (the
        stop rule may end the run sooner).
        """
        recs = self._records
        n, n_fail = len(recs), sum(not r.success for r in recs)
        planned = max(getattr(self, "_planned_total", n), n)
        hv = self._front_measure(recs, run_reference=False)
        hv = 0.0 if hv is None else hv * self._volume_factor()
        elapsed = time.perf_counter() - getattr(self, "_run_t0", time.perf_counter())
        new = n - getattr(self, "_run_n_resumed", 0)
        # the reference point is fixed once the initial design is done: no number before
        n_doe = sum(r.iteration == 0 for r in recs)
        doe_done = n_doe >= min(self._n_initial(), planned) or n_doe < n
        hv_text = f"hypervolume {hv:.4g}" if doe_done else "hypervolume after the initial design"
        text = f"{n}/{planned} designs, {n_fail} failed, {hv_text}, elapsed {_hms(elapsed)}"
        clock = getattr(self, "_clock", None)
        if clock is None or new <= 0 or planned <= n:
            return text
        n_doe_planned = min(self._n_initial(), planned)
        doe_left = max(n_doe_planned - n_doe, 0)
        if doe_left:
            # the iterations are not timed yet: what the initial design has left
            left = clock.initial_design_left(
                n_doe - getattr(self, "_run_n_resumed_doe", 0), elapsed, doe_left)
            if left is not None:
                text += f", initial design about {_hms(left)} left"
            return text
        q = max(int(getattr(self, "_q", 1) or 1), 1)
        left = clock.iterations_left(1 + max(n - n_doe_planned, 0) // q,
                                     -(-(planned - n) // q))
        if left is not None:
            text += f", about {_hms(left)} left"
        return text

    def _front_measure(self, records: list[Record], run_reference: bool = True) -> float | None:
        """Hypervolume of the feasible evaluations in ``records`` (driver-scaled).

        The reference point is the run's rule (:meth:`_reference_point`) applied to
        ``records``; with ``run_reference`` and one objective, minus the best feasible
        value instead (what the stop rule watches). None when nothing feasible.
        """
        ok = [r for r in records if r.success and r.y is not None]
        ys = np.array([r.y for r in ok if self._is_feasible(r.g)])
        if not len(ys):
            return None
        if run_reference and ys.shape[1] == 1:
            return -float(np.min(ys))
        ref = self._reference_point(np.array([r.y for r in ok]),
                                    np.array([r.iteration == 0 for r in ok], dtype=bool))
        return None if ref is None else float(hypervolume(ys, ref))

    def _is_new_best(self, rec: Record) -> bool:
        if len(self._obj_layout) != 1 or self._obj_layout[0][1] != 1:
            return False
        if not self._is_feasible(rec.g):
            return False
        best = [r.y[0] for r in self._records if r.success and self._is_feasible(r.g)]
        return not best or rec.y[0] < min(best)

    # --------------------------------------------------------------- the run
    def run(self) -> bool:
        """Run the initial design and the BO iterations.

        Returns
        -------
        bool
            Failure flag: True when no successful feasible evaluation was found.
        """
        self.result.reset()
        self.iter_count = 0
        self._setup_spaces()
        self._check_for_missing_objective()
        self.stop_reason = ""
        self._stop = StopRule(self.options["stop_fraction"], self.options["stop_patience"],
                              self.options["stop_rule"])
        self._strategy = self._proposal_strategy()
        records: list[Record] = []
        self._records = records
        resumed = self._resume_records or []
        self._resume_records = None
        for rec in resumed:
            self._rerecord(rec)
            records.append(rec)
        self._q = self._batch_size(resumed)

        budget = self.options["max_evaluations"]
        budget = math.inf if budget is None else budget
        n0 = self._n_initial()
        self._run_t0, self._run_n_resumed = time.perf_counter(), len(records)
        self._run_n_resumed_doe = sum(r.iteration == 0 for r in records)
        self._clock = RunClock()
        self._planned_total = int(min(budget, n0 + self.options["max_iterations"] * self._q))
        done = {(r.iteration, r.index) for r in records}
        doe = self._sobol(0, n0)
        given = self._initial_points_unit()
        doe[: min(len(given), n0)] = given[:n0]
        tasks = []
        for j in range(n0):
            if len(records) + len(tasks) >= budget:
                break
            if (0, j) not in done:
                tasks.append(Task(doe[j], 0, j, "doe"))
        self._evaluate_tasks(tasks)
        self._log(f"initial design: {sum(r.success for r in records)} of {len(records)} ok")
        if (self.options["give_up_after_initial"] and records
                and not any(r.success for r in records)):
            self.stop_reason = "no success in the initial design"
            self._log(f"stop: {self.stop_reason}")
            self._finish(records)
            return True

        warm: dict[str, Any] | None = None
        self.stop_reason = "max_iterations"
        for t in range(1, self.options["max_iterations"] + 1):
            before = [r for r in records if r.iteration < t]
            planned = int(min(self._q, budget - len(before)))
            if planned <= 0:
                self.stop_reason = "max_evaluations"
                break
            existing = {r.index: r for r in records if r.iteration == t}
            if len(existing) >= planned:  # resumed, complete iteration
                first = existing[min(existing)]
                warm = first.hyper
                if first.mode in IMPROVEMENT_MODES:
                    scale = (first.hyper or {}).get("stop_scale")
                    # replays the stop rule's counters
                    self._stop.update(first.log_acq, scale, self._front_measure(before))
                continue
            t0 = time.perf_counter()
            # under MPI rank 0 plans and broadcasts (an exception there is raised everywhere)
            comm = self._problem_comm if self._n_groups > 1 else None
            with blas_limit(self.options["settings"].blas_threads):
                # the waiting ranks fit some of the surrogates meanwhile (mpi_pool)
                plan = call_on_root_with_helpers(comm, self._plan, t, before, warm, planned)
            lead = float(plan.log_acq[0])
            if plan.mode in IMPROVEMENT_MODES and self._stop.update(
                    lead, plan.scale, self._front_measure(before)):
                self.stop_reason = "acquisition below stop_fraction"
                self._log(f"it {t}: stop, {self._stop.describe()}")
                break
            self._log(f"it {t}: {plan.mode}, log acquisition {lead:.4g}, "
                      f"planned in {time.perf_counter() - t0:.2f} s")
            self._evaluate_tasks([Task(plan.points[j], t, j, plan.mode, plan.hyper,
                                       float(plan.log_acq[j]))
                                  for j in range(planned) if j not in existing])
            self._clock.iteration(t, time.perf_counter() - t0)
            warm = plan.hyper

        self._finish(records)
        feasible = self.evaluated.feasible
        if self.options["restore_best"]:
            self._restore_best()
        return not bool(np.any(feasible))

    # ------------------------------------------------------------ proposals
    def _proposal_strategy(self) -> ProposalStrategy:
        """Return the ``proposal`` option, or the default strategy built from the options."""
        strategy = self.options["proposal"]
        if strategy is not None:
            return strategy
        return SurrogateProposal(
            settings=self.options["settings"], surrogate=self.options["surrogate"],
            classifier=self.options["classifier"],
            optimizer=self.options["acquisition_optimizer"],
            batch_strategy=self.options["batch_strategy"], ref_point=self.options["ref_point"])

    def _plan(self, t: int, records: list[Record], warm: dict[str, Any] | None,
              planned: int, pool: RankPool | None = None) -> Plan:
        """Proposals of iteration ``t`` from the records of earlier iterations.

        ``pool``: the waiting MPI ranks, which take some of the surrogate fits.
        """
        rng = np.random.default_rng([self.options["seed"], t])
        start = self._n_initial() + (t - 1) * self._q
        context = ProposalContext(
            dim=self._dim, con_lower=self._con_lower, con_upper=self._con_upper,
            iteration=t, warm=warm, space_filling=lambda count: self._sobol(start, count),
            msginfo=self.msginfo, map=None if pool is None else pool.map)
        plan = self._strategy.propose(records, planned, rng, context)
        if not isinstance(plan, Plan) or np.shape(plan.points) != (planned, self._dim):
            raise TypeError(f"{self.msginfo}: the proposal strategy must return a Plan of "
                            f"{planned} points of dimension {self._dim}, got {plan!r}")
        return plan

    # --------------------------------------------------------------- results
    def _finish(self, records: list[Record]) -> None:
        self.evaluated = EvaluatedSet.from_records(records, self._dv_layout, self._obj_layout,
                                                   self._con_layout, self._is_feasible)
        n, n_y = len(records), sum(s for _, s in self._obj_layout)
        self._y_scaled = np.array([r.y if r.success else np.full(n_y, np.nan)
                                   for r in records]).reshape(n, n_y)
        self._compute_history(records)

    def _compute_history(self, records: list[Record]) -> None:
        n_y = sum(s for _, s in self._obj_layout)
        ys = self._y_scaled
        it = self.evaluated.iteration
        feas = self.evaluated.feasible
        succ = self.evaluated.success
        ref = self._reference_point(ys[succ], (it == 0)[succ])
        self.hypervolume_ref_point = ref
        factor = self._volume_factor()
        history = hypervolume_history(ys.reshape(-1, n_y), feas, ref, steps=it)
        self.hypervolume_history = [h * factor for h in history]

    def _reference_point(self, ys: np.ndarray, initial: np.ndarray) -> np.ndarray | None:
        """Hypervolume reference point: ``ref_point``, or the rule of :mod:`daimyo_mdao.pareto`.

        ``ys`` are the successful driver-scaled objectives, ``initial`` flags those of
        the initial design (used when there are any, else all of ``ys``).
        """
        return run_reference_point(ys, np.ones(len(ys), dtype=bool), initial,
                                   self.options["settings"].ref_margin,
                                   self.options["ref_point"])

    def pareto_set(self) -> EvaluatedSet:
        """Return the feasible, non-dominated evaluations (driver-scaled comparison).

        Returns
        -------
        EvaluatedSet
            The Pareto set (for one objective: the best point(s)).
        """
        if self.evaluated is None:
            raise RuntimeError(f"{self.msginfo}: run_driver() first")
        idx = np.flatnonzero(self.evaluated.feasible)
        if idx.size == 0:
            return self.evaluated.subset(idx)
        mask = non_dominated(self._y_scaled[idx])
        return self.evaluated.subset(idx[mask])

    def best(self) -> dict[str, Any] | None:
        """Best feasible evaluation of a single-objective run.

        Returns
        -------
        dict or None
            ``index``, ``design_vars`` (model units, by name), ``objectives`` and
            ``constraints`` (by name); None when nothing feasible was found.
        """
        if self.evaluated is None:
            raise RuntimeError(f"{self.msginfo}: run_driver() first")
        if self._y_scaled.shape[1] != 1:
            raise ValueError(f"{self.msginfo}: best() is for one objective; use pareto_set()")
        idx = np.flatnonzero(self.evaluated.feasible)
        if idx.size == 0:
            return None
        i = int(idx[np.argmin(self._y_scaled[idx, 0])])
        ev = self.evaluated
        return {
            "index": i,
            "design_vars": split_vector(ev.X[i], ev.design_vars),
            "objectives": split_vector(ev.Y[i], ev.objectives),
            "constraints": split_vector(ev.G[i], ev.constraints),
        }

    def _restore_best(self) -> None:
        """Leave the model at the best point (one objective), without re-running it."""
        if self._y_scaled.shape[1] != 1:
            return
        info = self.best()
        if info is None:
            return
        rec = self._records[info["index"]]
        model = self._problem().model
        # under MPI group 0 recorded every case and kept the best one's vectors
        snapshot = self._shared_snapshot(rec.snapshot)
        if snapshot is not None:
            outputs, inputs = snapshot
            model._outputs.set_val(outputs)
            model._inputs.set_val(inputs)
        elif rec.case is not None:
            self._restore_case(rec.case)

    def _update_result(self, result: Any) -> None:
        result.exit_status = f"{'SUCCESS' if result.success else 'FAIL'} ({self.stop_reason})"
