"""Bayesian-optimisation driver for OpenMDAO: multi-objective, noisy, failure-aware, resumable.

This is the paper's outer-loop optimiser (Section "Outer loop conceptual design" and
Appendix "Bayesian optimization") as an ``om.Driver``:

1. the design variables are mapped to the unit cube from their (driver-scaled)
   bounds; unbounded ones are refused;
2. an initial design of ``11 d - 5`` scrambled Sobol points (``n_initial``), seeded;
3. per iteration, one kriging model per objective and per constraint component
   (:class:`~daimyo_mdao.surrogates.gp.KrigingSurrogate`: Matérn 5/2, nugget by
   maximum likelihood, hyperparameters warm-started from the previous iteration),
   fitted to the successful evaluations only, and a GP classifier of the failures
   (:class:`~daimyo_mdao.surrogates.classifier.FailureClassifier`) fitted to all;
4. the acquisition -- expected improvement (one objective) or hypervolume expected
   improvement (several), times the probability of feasibility of each constraint,
   times the probability of success (the paper's "safe EI"), zero where success is
   less likely than ``BOSettings.min_success_probability`` -- is maximised in log
   form (stable log-EI / log-HEI, so that it never underflows to a flat zero) by
   differential evolution and an L-BFGS-B polish, never within
   ``BOSettings.min_distance`` of an evaluated or pending point;
5. ``q`` proposals per iteration by kriging believer (or constant liar);
6. stop after ``max_iterations`` (paper: 200), ``max_evaluations``, or when the
   maximum acquisition falls below ``stop_fraction`` (paper: 0.1 %) of its value at
   the first iteration.

Failures. An evaluation that raises one of ``failure_exceptions`` (default
``om.AnalysisError``) or returns a non-finite objective or constraint is recorded with
``success = 0``; it never enters an objective or constraint surrogate, only the
classifier. Other exceptions propagate (they are bugs, not failed designs); the
recorder keeps every case before them, so the run resumes.

Recording and resume. Every evaluation goes through ``RecordingDebugging``: the case
holds the design variables, objectives and constraints as usual, ``success`` and, in
``msg``, a JSON object ``{"daimyo_bo": {...}}`` with the iteration, the batch index,
the unit-cube point, the driver-scaled objective and constraint values, the
hyperparameters the proposal was made with and the acquisition value (floats written
with ``repr``, so they round-trip exactly). ``resume=True`` reads those cases from
``resume_file`` (default: the driver's first ``SqliteRecorder``; SQLite recorders
cannot append, so the file is read at setup, before the recorder recreates it, and
the old cases are recorded again, unevaluated, at the start of the run, so the new
file holds the whole history). Randomness comes only from
``np.random.default_rng([seed, iteration])``, the surrogate fits are deterministic
functions of the data and the warm start, and the warm start is read back from the
cases, so a resumed run proposes exactly the points an uninterrupted one would.

Batched evaluation. Before a serial batch of several designs (the initial design, a
batch of ``q`` proposals) the driver hands their design-variable values (model units,
one dict per design, keyed like ``get_design_var_values``) to every subsystem of the
model that has a method ``prefetch_design_batch(cases)``; such a subsystem may compute
them all at once and serve the following evaluations from its results (the tuning
problem's flights do: :class:`~daimyo_mdao.components.flight.emulator_comp.EmulatorComp`). Each
design still goes through ``run_model`` and the recorder, in the same order, with the
same values.

Parallel evaluation under MPI. Run the script with ``mpirun -n P`` (mpi4py installed) and
the driver does what ``om.DOEDriver`` does with ``procs_per_model``: ``_setup_comm``
splits the problem's communicator into ``P / procs_per_model`` model groups (colour
``rank % n_groups``), each holding its own copy of the model. The designs to evaluate
-- the initial design, and each batch of ``q`` proposals -- are dealt out as
``DOEDriver`` deals its cases (design ``k`` of a batch to group ``k % n_groups``), and
each group works through its share without waiting for the others. The other groups
send every outcome (the record and the model's vectors) to group 0 as soon as it is
done; group 0 records the cases in the serial order from those vectors, as soon as all
earlier ones are in (between its own evaluations), and at the end of the batch sends
the records to every rank, so every rank holds the same evaluated set. The recorders
write on rank 0 of the problem's communicator only, so ``cases.sql`` holds the same
cases, in the same order, with the same success flags and ``msg`` as a serial run
(``cases.sql_0`` ... files are never made). Proposals are computed on rank 0 and
broadcast (every rank would compute the same ones from the seed; broadcasting keeps the
ranks in step even with non-reproducible floating point, and leaves the other cores
free). Waiting ranks sleep instead of busy-polling in MPI (:func:`daimyo_mdao.mpi.
wait_for_all`), which matters whenever the cores are shared. An ``om.AnalysisError`` on
any process of a group fails that design; any other exception stops its group, the case
is recorded as incomplete, none after it is recorded, and the exception is raised on
every rank at the end of the batch (the process that raised it re-raises the original).
Without MPI (``openmdao.utils.mpi.MPI`` is None: not under an MPI launcher, or one
process) none of this runs and the driver never imports mpi4py. ``Problem.setup``
needs a distributed vector class under MPI even when no vector is distributed; without
petsc4py pass ``prob.setup(**daimyo_mdao.mpi.setup_options())``.

Batch size. ``q="auto"`` and ``q=1`` (the default) both mean one proposal per model
group: ``q = n_groups`` under MPI, 1 serially. The batch size is fixed when a run
starts and recorded with every case; a resumed run keeps the recorded batch size
whatever the number of ranks it now runs on (unless an explicit ``q > 1`` is given),
so a run killed on 2 ranks and resumed serially, or the reverse, evaluates the same
designs as an uninterrupted run. Each rank reads the resume file itself (it must be
on a file system every rank sees); the ranks check that they read the same cases.
A kill under MPI loses the evaluations done but not yet recorded: those after the
first one still running (group 0 records in order).

Results after ``run_driver()``: :attr:`DaimyoBODriver.evaluated` (an
:class:`EvaluatedSet`), :meth:`DaimyoBODriver.pareto_set`, :meth:`DaimyoBODriver.best`,
:attr:`DaimyoBODriver.hypervolume_history` (one value after the initial design and one
per iteration). With one objective the model is left at the best point (its outputs
are restored, not recomputed), so the driver can serve as the inner tuner of a nested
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

import contextlib
import copy
import dataclasses
import math
import sys
import time
import traceback
import warnings
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

import numpy as np
import openmdao.api as om
from openmdao.core.driver import Driver, RecordingDebugging
from openmdao.utils.mpi import MPI
from scipy.stats import qmc

from daimyo_mdao.drivers.acquisition_optimizer import DifferentialEvolutionMaximizer
from daimyo_mdao.drivers.records import EvaluatedSet, Record, split_vector
from daimyo_mdao.drivers.safe_acquisition import IMPROVEMENT_MODES, LOG_FLOOR, SafeAcquisition
from daimyo_mdao.drivers.settings import BOSettings
from daimyo_mdao.mpi import call_on_root, wait_for_all
from daimyo_mdao.surrogates.acquisition import hypervolume, non_dominated
from daimyo_mdao.surrogates.classifier import FailureClassifier
from daimyo_mdao.surrogates.gp import GPHyperparameters, KrigingSurrogate

__all__ = ["DaimyoBODriver", "EvaluatedSet"]


@dataclass
class _Plan:
    points: np.ndarray
    log_acq: np.ndarray
    mode: str
    hyper: dict[str, Any] | None


def _hms(seconds: float) -> str:
    """Format seconds as ``h:mm:ss``."""
    s = int(round(max(seconds, 0.0)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


@dataclass
class _Task:
    """One design to evaluate: unit-cube point and its place in the run."""

    u: np.ndarray
    iteration: int
    index: int
    mode: str
    plan: _Plan | None = None
    j: int = 0


@dataclass
class _Outcome:
    """One rank's evaluation of one task, as sent to model group 0 for recording (MPI)."""

    rec: Record
    fatal: str | None  # traceback of a non-failure exception (the run stops)
    seconds: float
    state: tuple  # the model's vectors after the evaluation (see _model_state)
    rank: int  # world rank of the evaluating group's first process


#: MPI tag of the evaluation outcomes sent to model group 0.
_OUTCOME_TAG = 3471


def _check_q(name: str, value: Any) -> None:
    if value == "auto":
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"option '{name}' must be an integer >= 1 or 'auto', got {value!r}")


def _check_callable(name: str, value: Any) -> None:
    if value is not None and not callable(value):
        raise TypeError(
            f"option '{name}' must be a callable returning a fresh model, got {value!r}")


def _check_maximizer(name: str, value: Any) -> None:
    if value is not None and not hasattr(value, "maximize"):
        raise TypeError(f"option '{name}' needs a 'maximize(func, dim, rng, seeds)' method")


class DaimyoBODriver(Driver):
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
        each iteration, with :attr:`hypervolume_ref_point` (for one objective:
        ``ref - best``).
    hypervolume_ref_point : numpy.ndarray or None
        Reference point of that history (driver-scaled objectives): ``ref_point`` or
        the initial design's maxima plus ``ref_margin`` times its range.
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
        self._first_log_acq: float | None = None
        self._problem_comm: Any = None
        self._model_comm: Any = None
        self._peer_comm: Any = None
        self._n_groups = 1
        self._color = 0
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
        declare("batch_strategy", default="kriging_believer",
                values=("kriging_believer", "constant_liar"),
                desc="How pending proposals enter the surrogates within a batch")
        declare("stop_fraction", default=1e-3, types=(int, float), lower=0.0,
                desc="Stop when the maximum acquisition is below this fraction of its "
                     "first-iteration value (paper: 0.1 %); 0 disables")
        declare("seed", default=0, types=int, lower=0,
                desc="Seed; iteration t draws from np.random.default_rng([seed, t])")
        declare("resume", default=False, types=bool,
                desc="Continue from the cases in resume_file without re-evaluating them")
        declare("resume_file", default=None, types=(str, Path, type(None)), allow_none=True,
                desc="Case file to resume from; None: the driver's first SqliteRecorder")
        declare("ref_point", default=None, types=(list, tuple, np.ndarray, type(None)),
                allow_none=True,
                desc="Fixed objective-space reference point (driver-scaled) for the HEI and "
                     "the hypervolume history; None: from the data (see BOSettings.ref_margin)")
        declare("failure_exceptions", default=(om.AnalysisError,), types=tuple,
                desc="Exceptions that mark an evaluation as failed instead of stopping the run")
        declare("settings", default=BOSettings(), types=BOSettings,
                desc="Surrogate and acquisition settings")
        declare("surrogate", default=None, allow_none=True,
                check_valid=_check_callable,
                desc="Callable returning a fresh objective/constraint surrogate "
                     "(fit/predict/condition/hyperparameters_); None: KrigingSurrogate")
        declare("classifier", default=None, allow_none=True, check_valid=_check_callable,
                desc="Callable returning a fresh failure classifier (fit/predict); "
                     "None: FailureClassifier")
        declare("acquisition_optimizer", default=None, allow_none=True,
                check_valid=_check_maximizer,
                desc="Object with maximize(func, dim, rng, seeds); None: "
                     "DifferentialEvolutionMaximizer()")
        declare("initial_points", default=None, allow_none=True,
                types=(list, tuple, np.ndarray, type(None)),
                desc="Known designs evaluated first, replacing the first Sobol points of the "
                     "initial design: an (k, n) array or a list of {name: value} dicts, in "
                     "the values the driver sees (model units unless ref/scaler are given)")
        declare("restore_best", default=True, types=bool,
                desc="One objective: leave the model at the best point after the run")
        declare("verbose", default=False, types=bool, desc="Progress on stderr")

    # ------------------------------------------------------------------ setup
    def _get_name(self) -> str:
        return "DaimyoBO"

    def _setup_comm(self, comm: Any) -> Any:
        """Split the problem's communicator into model groups (as ``om.DOEDriver``).

        Parameters
        ----------
        comm : MPI.Comm or FakeComm or None
            The problem's communicator.

        Returns
        -------
        MPI.Comm or FakeComm or None
            The communicator of this process's model group.
        """
        self._problem_comm = comm
        self._model_comm = comm
        self._peer_comm = None
        self._n_groups, self._color = 1, 0
        if MPI is None or comm is None or comm.size == 1:
            return comm
        per_model = self.options["procs_per_model"]
        if comm.size % per_model:
            raise RuntimeError(
                f"{self.msginfo}: {comm.size} processes cannot be split into models of "
                f"procs_per_model={per_model} each; run on a multiple of {per_model} processes "
                f"or choose a procs_per_model that divides {comm.size}")
        n_groups = comm.size // per_model
        if n_groups == 1:
            return comm
        self._n_groups = n_groups
        self._color = comm.rank % n_groups
        self._model_comm = comm.Split(self._color)
        # the processes of the same rank in every group; their rank there is the group's
        # colour, so rank 0 of each is a process of group 0 (the recording group)
        self._peer_comm = comm.Split(comm.rank // n_groups)
        return self._model_comm

    @property
    def n_groups(self) -> int:
        """Number of model groups evaluating designs in parallel (1 without MPI)."""
        return self._n_groups

    def _setup_recording(self) -> None:
        """Record on rank 0 of the problem's communicator only (every case passes there)."""
        if self._n_groups > 1:
            for recorder in self._rec_mgr:
                recorder.record_on_process = self._problem_comm.rank == 0
        super()._setup_recording()

    def _setup_driver(self, problem: om.Problem) -> None:
        super()._setup_driver(problem)
        self._setup_spaces()
        self._blank_sources = self._recorded_responses(problem)
        if self.options["resume"] and not self._resume_loaded:
            self._resume_records = self._load_resume()
            self._resume_loaded = True
            self._check_same_resume()

    def _check_same_resume(self) -> None:
        """Every rank read its own copy of the resume file: check they read the same."""
        comm = self._problem_comm
        if MPI is None or comm is None or comm.size == 1:
            return
        recs = self._resume_records or []
        mine = (len(recs), [(r.iteration, r.index) for r in recs])
        seen = comm.allgather(mine)
        if any(other != seen[0] for other in seen):
            counts = ", ".join(f"rank {i}: {n}" for i, (n, _) in enumerate(seen))
            raise RuntimeError(
                f"{self.msginfo}: the ranks read different cases from the resume file "
                f"({counts}); put it on a file system every rank sees, unchanged during setup")

    def _setup_spaces(self) -> None:
        """Unit-cube map of the design variables; bounds of the constraints."""
        dv_bounds = self._autoscaler.get_bounds_scaling("design_var")
        lower, upper, layout = [], [], []
        for name, meta in self._designvars.items():
            if meta.get("discrete"):
                raise ValueError(f"{self.msginfo}: design variable '{name}' is discrete; "
                                 "DaimyoBODriver handles continuous variables only")
            size = meta["global_size"] if meta.get("distributed") else meta["size"]
            lo = dv_bounds[name].lower
            hi = dv_bounds[name].upper
            lo = np.full(size, -np.inf) if lo is None else np.broadcast_to(lo, (size,))
            hi = np.full(size, np.inf) if hi is None else np.broadcast_to(hi, (size,))
            bad = ~(np.isfinite(lo) & np.isfinite(hi)) | (np.abs(lo) >= 1e29) | (
                np.abs(hi) >= 1e29)
            if np.any(bad):
                raise ValueError(
                    f"{self.msginfo}: design variable '{name}' is unbounded; DaimyoBODriver "
                    "maps the design space to the unit cube, so give finite lower= and upper= "
                    f"in add_design_var('{name}', lower=..., upper=...)")
            if np.any(hi <= lo):
                raise ValueError(f"{self.msginfo}: design variable '{name}' has upper <= lower")
            lower.append(np.array(lo, dtype=float))
            upper.append(np.array(hi, dtype=float))
            layout.append((name, int(size)))
        if not layout:
            raise RuntimeError(f"{self.msginfo}: the problem has no design variables")
        self._lower = np.concatenate(lower)
        self._span = np.concatenate(upper) - self._lower
        self._dv_layout = tuple(layout)
        self._obj_layout = tuple((n, int(m["size"])) for n, m in self._objs.items())
        tol = self.options["settings"].equality_tolerance
        con_bounds = self._autoscaler.get_bounds_scaling("constraint")
        clo, chi, clayout = [], [], []
        for name, meta in self._cons.items():
            size = int(meta["global_size"] if meta.get("distributed") else meta["size"])
            b = con_bounds[name]
            if b.equals is not None:
                eq = np.broadcast_to(np.asarray(b.equals, dtype=float), (size,))
                lo, hi = eq - tol, eq + tol
            else:
                lo = np.full(size, -np.inf) if b.lower is None else np.broadcast_to(
                    np.asarray(b.lower, dtype=float), (size,))
                hi = np.full(size, np.inf) if b.upper is None else np.broadcast_to(
                    np.asarray(b.upper, dtype=float), (size,))
                lo = np.where(lo <= -1e29, -np.inf, lo)
                hi = np.where(hi >= 1e29, np.inf, hi)
            clo.append(np.array(lo, dtype=float))
            chi.append(np.array(hi, dtype=float))
            clayout.append((name, size))
        self._con_lower = np.concatenate(clo) if clo else np.zeros(0)
        self._con_upper = np.concatenate(chi) if chi else np.zeros(0)
        self._con_layout = tuple(clayout)

    def _recorded_responses(self, problem: om.Problem) -> tuple[str, ...]:
        """Return the outputs an evaluation must compute afresh: responses and named includes.

        The objectives' and constraints' sources, and the outputs the recording options
        name explicitly (``includes`` other than ``"*"``), minus design variables. Before
        each evaluation they are set to NaN (:meth:`_blank_responses`), so that a case
        whose evaluation failed records NaN for them, never the previous design's values.
        """
        sources = [m["source"] for m in (*self._objs.values(), *self._cons.values())]
        desvars = {m["source"] for m in self._designvars.values()}
        patterns = [p for p in self.recording_options["includes"] if p != "*"]
        if patterns:
            meta = problem.model.get_io_metadata(iotypes="output", get_remote=True,
                                                 return_rel_names=False)
            for abs_name, m in meta.items():
                if abs_name.startswith("_auto_ivc.") or abs_name in desvars:
                    continue
                if any(fnmatchcase(m["prom_name"], p) or fnmatchcase(abs_name, p)
                       for p in patterns):
                    sources.append(abs_name)
        return tuple(dict.fromkeys(s for s in sources if s not in desvars))

    def _blank_responses(self) -> None:
        """Set :meth:`_recorded_responses` to NaN before an evaluation."""
        prob = self._problem()
        for name in self._blank_sources:
            prob.set_val(name, np.nan)

    @property
    def _dim(self) -> int:
        return int(self._lower.size)

    # ----------------------------------------------------------------- resume
    def _resume_path(self) -> Path | None:
        if self.options["resume_file"] is not None:
            return Path(self.options["resume_file"])
        for rec in self._rec_mgr._recorders:
            if isinstance(rec, om.SqliteRecorder):
                return Path(rec._filepath)
        raise ValueError(f"{self.msginfo}: resume=True needs option resume_file or an "
                         "om.SqliteRecorder attached to the driver")

    def _load_resume(self) -> list[Record]:
        path = self._resume_path()
        if path is None or not path.exists():
            self._log(f"resume: no case file {path}, starting a new run")
            return []
        reader = om.CaseReader(str(path))
        records = []
        for cid in reader.list_cases("driver", recurse=False, out_stream=None):
            case = reader.get_case(cid)
            rec = Record.from_msg(case.msg, bool(case.success))
            if rec is None:
                continue
            if rec.u.size != self._dim:
                raise ValueError(
                    f"{self.msginfo}: {path} was written for {rec.u.size} design variables, "
                    f"this problem has {self._dim}; resume only the same problem")
            rec.case = case
            rec.x_model = self._flatten(case.get_design_vars(scaled=False), self._dv_layout)
            if rec.success:
                rec.y_model = self._flatten(case.get_objectives(scaled=False), self._obj_layout)
                rec.g_model = self._flatten(case.get_constraints(scaled=False), self._con_layout)
            records.append(rec)
        self._log(f"resume: {len(records)} evaluations read from {path}")
        return records

    @staticmethod
    def _flatten(values: dict[str, Any], layout: tuple[tuple[str, int], ...]) -> np.ndarray:
        parts = []
        for name, size in layout:
            val = values.get(name)
            if val is None:
                parts.append(np.full(size, np.nan))
            else:
                parts.append(np.asarray(val, dtype=float).ravel()[:size])
        return np.concatenate(parts) if parts else np.zeros(0)

    def _rerecord(self, rec: Record) -> None:
        """Record a resumed case again (no evaluation), so the new file is complete."""
        problem = self._problem()
        self._blank_responses()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            problem.load_case(rec.case)
        if not rec.success:
            self._blank_responses()  # a file written before failed cases held NaN
        with RecordingDebugging(self._get_name(), self.iter_count, self):
            self._rec_meta = {"success": int(rec.success), "msg": rec.to_msg()}
        self.iter_count += 1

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

    def _sobol(self, start: int, count: int) -> np.ndarray:
        """Points ``start .. start + count - 1`` of the run's scrambled Sobol sequence."""
        sampler = qmc.Sobol(self._dim, scramble=True,
                            rng=np.random.default_rng([self.options["seed"], 0]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if start:
                sampler.fast_forward(start)
            return sampler.random(count)

    def _initial_points_unit(self) -> np.ndarray:
        """Return the ``initial_points`` option mapped to the unit cube (k, dim)."""
        pts = self.options["initial_points"]
        if pts is None or len(pts) == 0:
            return np.zeros((0, self._dim))
        rows = []
        for p in pts:
            if isinstance(p, dict):
                unknown = sorted(set(p) - {n for n, _ in self._dv_layout})
                if unknown:
                    raise ValueError(f"{self.msginfo}: initial_points name unknown design "
                                     f"variable(s) {', '.join(unknown)}")
                vec = self._flatten(p, self._dv_layout)
            else:
                vec = np.asarray(p, dtype=float).ravel()
            if vec.size != self._dim or not np.all(np.isfinite(vec)):
                raise ValueError(f"{self.msginfo}: each initial point needs {self._dim} finite "
                                 "values (every design variable)")
            u = (vec - self._lower) / self._span
            if np.any(u < -1e-9) or np.any(u > 1 + 1e-9):
                raise ValueError(f"{self.msginfo}: initial point {vec.tolist()} lies outside "
                                 "the design variable bounds")
            rows.append(np.clip(u, 0.0, 1.0))
        return np.asarray(rows)

    def _n_initial(self) -> int:
        n = self.options["n_initial"]
        return max(2, 11 * self._dim - 5) if n is None else n

    # -------------------------------------------------------------- evaluation
    def _new_record(self, task: _Task) -> Record:
        plan = task.plan
        return Record(iteration=task.iteration, index=task.index,
                      u=np.clip(np.asarray(task.u, dtype=float), 0.0, 1.0), success=False,
                      mode=task.mode, hyper=None if plan is None else plan.hyper,
                      log_acq=None if plan is None else float(plan.log_acq[task.j]), q=self._q)

    def _set_point(self, u: np.ndarray) -> None:
        """Set the model's design variables to unit-cube point ``u``."""
        x = self._lower + u * self._span
        self._vectors["design_var"].set_data(x, driver_scaling=True)
        self._set_design_vars(driver_scaling=True)

    def _compute(self, rec: Record) -> None:
        """Run the model at the point set and fill ``rec`` (failure_exceptions: failed)."""
        model = self._problem().model
        self._blank_responses()  # a failed evaluation leaves NaN, not the last design's values
        try:
            with model._relevance.nonlinear_active("iter"):
                self._run_solve_nonlinear()
        except self.options["failure_exceptions"] as err:
            rec.error = f"{type(err).__name__}: {err}"
        rec.x_model = self._flatten(self.get_design_var_values(driver_scaling=False),
                                    self._dv_layout)
        if not rec.error:
            y = self._flatten(self.get_objective_values(), self._obj_layout)
            g = self._flatten(self.get_constraint_values(), self._con_layout)
            if np.all(np.isfinite(y)) and np.all(np.isfinite(g)):
                rec.success, rec.y, rec.g = True, y, g
                rec.y_model = self._flatten(self.get_objective_values(driver_scaling=False),
                                            self._obj_layout)
                rec.g_model = self._flatten(
                    self.get_constraint_values(driver_scaling=False), self._con_layout)
            else:
                rec.error = "non-finite objective or constraint"

    def _evaluate_tasks(self, tasks: list[_Task]) -> None:
        """Evaluate and record ``tasks`` in order, appending to ``self._records``."""
        if self._n_groups == 1:
            if len(tasks) > 1:
                self._prefetch(tasks)
            for task in tasks:
                self._evaluate(task)
        else:
            self._evaluate_parallel(tasks)

    def _prefetch(self, tasks: list[_Task]) -> None:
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

    def _evaluate(self, task: _Task) -> None:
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

    def _run_task(self, task: _Task) -> tuple[_Outcome, BaseException | None]:
        """Evaluate one task in this model group, without recording it (MPI)."""
        rec = self._new_record(task)
        t0 = time.perf_counter()
        fatal, original = None, None
        try:
            self._set_point(rec.u)
            self._compute(rec)
        except Exception as exc:  # raised on every rank once the batch is recorded
            original = exc
            fatal = traceback.format_exc()
            rec.error = f"{type(exc).__name__}: {exc}"
        group = self._model_comm
        if group.size > 1:  # a failure on any process of the group fails the design
            flags = group.allgather((rec.error, fatal))
            errors = [e for e, _ in flags if e]
            fatal = fatal or next((f for _, f in flags if f), None)
            if errors and rec.success:
                rec.success, rec.y, rec.g, rec.y_model, rec.g_model = (
                    False, None, None, None, None)
                rec.error = errors[0]
        rank = self._problem_comm.rank - group.rank * self._n_groups
        return _Outcome(rec, fatal, time.perf_counter() - t0, self._model_state(), rank), original

    def _evaluate_parallel(self, tasks: list[_Task]) -> None:
        """Evaluate ``tasks`` on the model groups and record them in order (MPI).

        Task ``k`` runs on group ``k % n_groups`` (as ``om.DOEDriver`` deals its cases),
        each group working through its tasks without waiting for the others. The other
        groups send each outcome (record and model vectors) to group 0 as soon as it is
        done; group 0 records the cases in task order as soon as they are all there
        (between its own evaluations), then sends the records to every rank, so that all
        hold the same state. A non-failure exception stops its group; the case is
        recorded as incomplete, none after it is recorded, and the exception is raised
        on every rank once the batch is over (the original one where it happened).
        """
        n, n_groups, color = len(tasks), self._n_groups, self._color
        peer = self._peer_comm
        mine = [k for k in range(n) if k % n_groups == color]
        original: BaseException | None = None
        batch = None
        if color == 0:
            batch, original = self._record_parallel(tasks, mine)
        else:
            requests, stopped = [], False
            for k in mine:
                out = None  # skipped after a non-failure exception in this group
                if not stopped:
                    out, exc = self._run_task(tasks[k])
                    original = original or exc
                    stopped = out.fatal is not None
                requests.append(peer.isend((k, out), dest=0, tag=_OUTCOME_TAG))
            for request in requests:
                _sleepy_wait(request)
        wait_for_all(peer)
        records, n_cases, failure = peer.bcast(batch, root=0)
        if color != 0:
            self.iter_count += n_cases
            self._records.extend(records)
        if failure is not None:
            if original is not None:
                raise original
            raise RuntimeError(f"{self.msginfo}: an evaluation on rank {failure[0]} raised "
                               f"(its case is recorded as incomplete):\n{failure[1]}")

    def _record_parallel(self, tasks: list[_Task], mine: list[int]
                         ) -> tuple[tuple[list[Record], int, tuple | None], BaseException | None]:
        """Group 0's part of :meth:`_evaluate_parallel`: evaluate its tasks, record all."""
        n, peer, group = len(tasks), self._peer_comm, self._model_comm
        have: dict[int, _Outcome | None] = {}
        expected = n - len(mine)
        state = {"received": 0, "next": 0, "finished": n == 0}
        records: list[Record] = []
        n_cases = 0
        failure: tuple | None = None
        original: BaseException | None = None
        own_state: tuple | None = None

        def receive(block: bool) -> bool:
            got = False
            while state["received"] < expected and (
                    block or peer.Iprobe(source=MPI.ANY_SOURCE, tag=_OUTCOME_TAG)):
                k, out = peer.recv(source=MPI.ANY_SOURCE, tag=_OUTCOME_TAG)
                have[k] = out
                state["received"] += 1
                got, block = True, False
            return got

        def advance() -> None:
            nonlocal n_cases, failure
            decision = None
            if group.rank == 0:  # the group's first process decides what is recorded
                upto, stop = state["next"], False
                while upto < n and upto in have:
                    out = have[upto]
                    upto += 1
                    if out is None or out.fatal is not None:
                        stop = True
                        break
                decision = (upto, stop or upto == n)
            if group.size > 1:
                wait_for_all(group)
                decision = group.bcast(decision, root=0)
            upto, state["finished"] = decision
            loaded = False
            for k in range(state["next"], upto):
                while k not in have:  # this process's copy from its peer in group k % G
                    receive(block=True)
                out = have.pop(k)
                if out is None:
                    continue
                self._load_model_state(out.state)
                loaded = True
                complete = out.fatal is None
                rec = out.rec
                self._rec_meta = {"success": int(rec.success and complete),
                                  "msg": rec.to_msg(complete=complete)}
                with RecordingDebugging(self._get_name(), self.iter_count, self):
                    pass  # evaluated by another group (or this one): its vectors are loaded
                self.iter_count += 1
                n_cases += 1
                if complete:
                    self._keep(rec, out.seconds, state=out.state, where=f" on rank {out.rank}")
                    records.append(dataclasses.replace(rec, snapshot=None))
                elif failure is None:
                    failure = (out.rank, out.fatal)
            state["next"] = upto
            if loaded and own_state is not None:
                self._load_model_state(own_state)  # go on from this group's own last point

        for k in mine:
            if state["finished"]:
                break  # a non-failure exception stopped the batch: evaluate no more
            out, exc = self._run_task(tasks[k])
            original = original or exc
            own_state = out.state
            have[k] = out
            receive(block=False)
            advance()
            if out.fatal is not None:
                break  # a non-failure exception stops this group
        while not state["finished"]:
            if group.rank == 0:
                delay = 1e-4
                while not receive(block=False):
                    time.sleep(delay)
                    delay = min(2.0 * delay, 0.05)
            advance()
        delay = 1e-4
        while state["received"] < expected:  # outcomes past a stop: take them, drop them
            if not receive(block=False):
                time.sleep(delay)
                delay = min(2.0 * delay, 0.05)
        return (records, n_cases, failure), original

    def _model_state(self) -> tuple:
        """Return copies of the model's nonlinear vectors and discrete variables."""
        model = self._problem().model
        return (model._outputs.asarray(copy=True), model._inputs.asarray(copy=True),
                model._residuals.asarray(copy=True),
                {k: copy.deepcopy(v) for k, v in model._discrete_outputs.items()},
                {k: copy.deepcopy(v) for k, v in model._discrete_inputs.items()})

    def _load_model_state(self, state: tuple) -> None:
        model = self._problem().model
        outputs, inputs, residuals, discrete_out, discrete_in = state
        model._outputs.set_val(outputs)
        model._inputs.set_val(inputs)
        model._residuals.set_val(residuals)
        for k, v in discrete_out.items():
            model._discrete_outputs[k] = copy.deepcopy(v)
        for k, v in discrete_in.items():
            model._discrete_inputs[k] = copy.deepcopy(v)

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
        """Return ``done/planned designs, failures, hypervolume, elapsed, time left``."""
        recs = self._records
        n, n_fail = len(recs), sum(not r.success for r in recs)
        planned = max(getattr(self, "_planned_total", n), n)
        ok = [r for r in recs if r.success and r.y is not None]
        ys = [r.y for r in ok if self._is_feasible(r.g)]
        ref = self._reference_point(np.array([r.y for r in ok]),
                                    np.array([r.iteration == 0 for r in ok], dtype=bool))
        hv = hypervolume(np.array(ys), ref) if ys and ref is not None else 0.0
        elapsed = time.perf_counter() - getattr(self, "_run_t0", time.perf_counter())
        new = n - getattr(self, "_run_n_resumed", 0)
        text = (f"{n}/{planned} designs, {n_fail} failed, hypervolume {hv:.4g}, "
                f"elapsed {_hms(elapsed)}")
        if new > 0 and planned > n:
            text += f", about {_hms(elapsed / new * (planned - n))} left at most"
        return text

    def _is_feasible(self, g: np.ndarray | None) -> bool:
        if g is None:
            return False
        return bool(np.all(g >= self._con_lower) and np.all(g <= self._con_upper))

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
        self._first_log_acq = None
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
                tasks.append(_Task(doe[j], 0, j, "doe"))
        self._evaluate_tasks(tasks)
        self._log(f"initial design: {sum(r.success for r in records)} of {len(records)} ok")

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
                if self._first_log_acq is None and first.mode in IMPROVEMENT_MODES:
                    self._first_log_acq = first.log_acq
                continue
            t0 = time.perf_counter()
            # under MPI rank 0 plans and broadcasts (an exception there is raised everywhere)
            comm = self._problem_comm if self._n_groups > 1 else None
            with _blas_limit(self.options["settings"].blas_threads):
                plan = call_on_root(comm, self._plan, t, before, warm, planned)
            lead = float(plan.log_acq[0])
            if plan.mode in IMPROVEMENT_MODES:
                if self._first_log_acq is None:
                    self._first_log_acq = lead
                elif (self.options["stop_fraction"] > 0.0 and lead < self._first_log_acq
                      + math.log(self.options["stop_fraction"])):
                    self.stop_reason = "acquisition below stop_fraction"
                    self._log(f"it {t}: stop, log acquisition {lead:.3g} below "
                              f"{self._first_log_acq:.3g} + log({self.options['stop_fraction']})")
                    break
            self._log(f"it {t}: {plan.mode}, log acquisition {lead:.4g}, "
                      f"planned in {time.perf_counter() - t0:.2f} s")
            self._evaluate_tasks([_Task(plan.points[j], t, j, plan.mode, plan, j)
                                  for j in range(planned) if j not in existing])
            warm = plan.hyper

        self._finish(records)
        feasible = self.evaluated.feasible
        if self.options["restore_best"]:
            self._restore_best()
        return not bool(np.any(feasible))

    def _batch_size(self, resumed: list[Record]) -> int:
        """Return the run's batch size.

        An explicit ``q > 1``; else the batch size recorded by the resumed run; else one
        proposal per model group.
        """
        q = self.options["q"]
        if q != "auto" and q != 1:
            return int(q)
        for rec in reversed(resumed):
            if rec.q is not None:
                return int(rec.q)
        return self._n_groups

    # ------------------------------------------------------------ proposals
    def _new_surrogate(self) -> Any:
        factory = self.options["surrogate"]
        if factory is not None:
            return factory()
        s = self.options["settings"]
        return KrigingSurrogate(poly=s.trend, noise=s.noise, noise_bounds=s.noise_bounds)

    def _new_classifier(self) -> Any:
        factory = self.options["classifier"]
        return FailureClassifier() if factory is None else factory()

    def _plan(self, t: int, records: list[Record], warm: dict[str, Any] | None,
              planned: int) -> _Plan:
        """Proposals of iteration ``t`` from the records of earlier iterations."""
        rng = np.random.default_rng([self.options["seed"], t])
        settings = self.options["settings"]
        d = self._dim
        u_all = np.array([r.u for r in records]).reshape(-1, d)
        ok = np.array([r.success for r in records], dtype=bool)
        n_ok = int(ok.sum())
        min_points = 3 if settings.trend == "constant" else d + 2
        if n_ok < min_points:
            # too few successes to model: continue the Sobol sequence
            n0 = self._n_initial()
            pts = self._sobol(n0 + (t - 1) * self._q, planned)
            return _Plan(pts, np.zeros(planned), "space-filling", warm)

        u_ok = u_all[ok]
        y_ok = np.array([r.y for r in records if r.success])
        g_ok = np.array([r.g for r in records if r.success]).reshape(n_ok, -1)
        feas = np.array([self._is_feasible(r.g) for r in records if r.success], dtype=bool)
        warm_obj = (warm or {}).get("obj") or [None] * y_ok.shape[1]
        warm_con = (warm or {}).get("con") or [None] * g_ok.shape[1]
        obj_models = [
            self._new_surrogate().fit(u_ok, y_ok[:, k], _hyper(warm_obj, k))
            for k in range(y_ok.shape[1])
        ]
        con_models = [
            self._new_surrogate().fit(u_ok, g_ok[:, k], _hyper(warm_con, k))
            for k in range(g_ok.shape[1])
        ]
        hyper = {
            "obj": [m.hyperparameters_.to_dict() for m in obj_models],
            "con": [m.hyperparameters_.to_dict() for m in con_models],
        }
        classifier = None
        if not np.all(ok):
            classifier = self._new_classifier().fit(u_all, ok)
        optimizer = self.options["acquisition_optimizer"] or DifferentialEvolutionMaximizer()

        n_obj = y_ok.shape[1]
        mode = ("ei" if n_obj == 1 else "hei") if np.any(feas) else "feasibility"
        normals = None
        if mode == "hei" and settings.hei == "mc":
            from scipy.special import ndtri

            base = qmc.Sobol(n_obj, scramble=True, rng=rng).random(settings.n_mc_samples)
            normals = ndtri(np.clip(base, 1e-12, 1.0 - 1e-12))
        ref = None
        if self.options["ref_point"] is not None:
            ref = np.asarray(self.options["ref_point"], dtype=float).ravel()
            if ref.size != n_obj:
                raise ValueError(f"{self.msginfo}: ref_point has {ref.size} entries, "
                                 f"the problem has {n_obj} objectives")

        pending: list[np.ndarray] = []
        feas_u = u_ok[feas]
        points, values = [], []
        for j in range(planned):
            taken = np.vstack([u_all] + pending) if pending else u_all
            acq = SafeAcquisition(obj_models, con_models, self._con_lower, self._con_upper,
                                   classifier, mode, feas_u, ref, settings, normals, taken)
            if ref is None and acq.ref is not None:
                ref = acq.ref  # fixed for the rest of the batch
            seeds = acq.seed_points()
            res = optimizer.maximize(acq, d, rng, seeds)
            if res.value <= LOG_FLOOR and acq.min_success > 0.0:
                # nowhere is success likelier than min_success_probability: fall back to
                # the plain product (the paper's s-EI) rather than a blind point
                acq.min_success = 0.0
                res = optimizer.maximize(acq, d, rng, seeds)
            x = self._distinct(res, taken, rng)
            value = float(acq(x[None, :])[0])
            points.append(x)
            values.append(value)
            pending.append(x[None, :])
            if j + 1 < planned:
                obj_models, con_models, feas_u = self._believe(x, obj_models, con_models,
                                                               feas_u)
        return _Plan(np.array(points), np.array(values), mode, hyper)

    def _distinct(self, res: Any, taken: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Return the best candidate farther than ``min_distance`` from every taken point."""
        tol = self.options["settings"].min_distance
        cands = np.vstack([res.x[None, :], res.candidates])
        for c in cands:
            if taken.size == 0 or np.min(np.linalg.norm(taken - c, axis=1)) > tol:
                return np.clip(c, 0.0, 1.0)
        return rng.random(self._dim)

    def _believe(self, x: np.ndarray, obj_models: list, con_models: list,
                 feas_u: np.ndarray) -> tuple[list, list, np.ndarray]:
        """Condition the surrogates on a pending point (kriging believer / constant liar)."""
        xb = x[None, :]
        if self.options["batch_strategy"] == "kriging_believer":
            y_lie = [float(m.predict(xb, return_variance=False)[0]) for m in obj_models]
        else:
            y_lie = [float(np.min(m.y_train_)) for m in obj_models]
        g_lie = [float(m.predict(xb, return_variance=False)[0]) for m in con_models]
        new_obj = [m.condition(xb, [v]) for m, v in zip(obj_models, y_lie)]
        new_con = [m.condition(xb, [v]) for m, v in zip(con_models, g_lie)]
        g_arr = np.array(g_lie)
        if g_arr.size == 0 or (np.all(g_arr >= self._con_lower)
                               and np.all(g_arr <= self._con_upper)):
            feas_u = np.vstack([feas_u, xb])
        return new_obj, new_con, feas_u

    # --------------------------------------------------------------- results
    def _finish(self, records: list[Record]) -> None:
        n_x, n_y, n_g = self._dim, sum(s for _, s in self._obj_layout), sum(
            s for _, s in self._con_layout)
        n = len(records)
        X = np.full((n, n_x), np.nan)
        Y = np.full((n, n_y), np.nan)
        G = np.full((n, n_g), np.nan)
        for i, r in enumerate(records):
            if r.x_model is not None:
                X[i] = r.x_model
            if r.success:
                Y[i] = r.y_model if r.y_model is not None else r.y
                G[i] = r.g_model if r.g_model is not None else r.g
        success = np.array([r.success for r in records], dtype=bool)
        feasible = np.array([r.success and self._is_feasible(r.g) for r in records], dtype=bool)
        self.evaluated = EvaluatedSet(
            X=X, U=np.array([r.u for r in records]).reshape(n, n_x), Y=Y, G=G,
            success=success, feasible=feasible,
            iteration=np.array([r.iteration for r in records], dtype=int),
            design_vars=self._dv_layout, objectives=self._obj_layout,
            constraints=self._con_layout,
        )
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
        last = int(it.max()) if it.size else 0
        history = []
        for t in range(last + 1):
            sel = feas & (it <= t)
            if ref is None or not np.any(sel):
                history.append(0.0)
            else:
                history.append(hypervolume(ys[sel].reshape(-1, n_y), ref))
        self.hypervolume_history = history

    def _reference_point(self, ys: np.ndarray, initial: np.ndarray) -> np.ndarray | None:
        """Hypervolume reference point: ``ref_point``, or the maxima plus ``ref_margin`` x range.

        ``ys`` are the successful driver-scaled objectives, ``initial`` flags those of
        the initial design (used when there are any, else all of ``ys``).
        """
        ref = self.options["ref_point"]
        if ref is not None:
            return np.asarray(ref, dtype=float).ravel()
        base = ys[initial] if np.any(initial) else ys
        if len(base) == 0:
            return None
        hi, lo = base.max(axis=0), base.min(axis=0)
        return hi + self.options["settings"].ref_margin * np.where(hi > lo, hi - lo, 1.0)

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
        snapshot = rec.snapshot
        if self._n_groups > 1:  # group 0 recorded every case and kept the best one's vectors
            wait_for_all(self._peer_comm)
            snapshot = self._peer_comm.bcast(snapshot if self._color == 0 else None, root=0)
        if snapshot is not None:
            outputs, inputs = snapshot
            model._outputs.set_val(outputs)
            model._inputs.set_val(inputs)
        elif rec.case is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._problem().load_case(rec.case)

    def _update_result(self, result: Any) -> None:
        result.exit_status = f"{'SUCCESS' if result.success else 'FAIL'} ({self.stop_reason})"


def _sleepy_wait(request: Any) -> None:
    """Complete a non-blocking MPI request, sleeping between tests instead of spinning."""
    delay = 1e-4
    while not request.test()[0]:
        time.sleep(delay)
        delay = min(2.0 * delay, 0.05)


@contextlib.contextmanager
def _blas_limit(threads: int | None):
    """Limit BLAS threads within the block (no-op for None)."""
    if threads is None:
        yield
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=threads, user_api="blas"):
        yield


def _hyper(items: list, k: int) -> GPHyperparameters | None:
    if k >= len(items) or items[k] is None:
        return None
    return GPHyperparameters.from_dict(items[k])
