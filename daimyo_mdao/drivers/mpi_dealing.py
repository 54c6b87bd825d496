"""Parallel evaluation of the BO driver's designs under MPI (model groups, dealing).

Run the script with ``mpirun -n P`` (mpi4py installed) and the driver does what
``om.DOEDriver`` does with ``procs_per_model``: :meth:`MPIDealing._split_comm` splits
the problem's communicator into ``P / procs_per_model`` model groups (colour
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

A kill under MPI loses the evaluations done but not yet recorded: those after the
first one still running (group 0 records in order).
"""

from __future__ import annotations

import copy
import dataclasses
import time
import traceback
from dataclasses import dataclass
from typing import Any

from openmdao.core.driver import RecordingDebugging
from openmdao.utils.mpi import MPI

from daimyo_mdao.drivers.records import Record, Task
from daimyo_mdao.mpi import wait_for_all

__all__ = ["MPIDealing"]

#: MPI tag of the evaluation outcomes sent to model group 0.
_OUTCOME_TAG = 3471


@dataclass
class _Outcome:
    """One rank's evaluation of one task, as sent to model group 0 for recording (MPI)."""

    rec: Record
    fatal: str | None  # traceback of a non-failure exception (the run stops)
    seconds: float
    state: tuple  # the model's vectors after the evaluation (see _model_state)
    rank: int  # world rank of the evaluating group's first process


def _sleepy_wait(request: Any) -> None:
    """Complete a non-blocking MPI request, sleeping between tests instead of spinning."""
    delay = 1e-4
    while not request.test()[0]:
        time.sleep(delay)
        delay = min(2.0 * delay, 0.05)


class MPIDealing:
    """Mixin of :class:`~daimyo_mdao.drivers.bo_driver.DaimyoBODriver`: model groups.

    The host driver provides ``options["procs_per_model"]``, ``msginfo``,
    ``iter_count``, ``_records``, ``_rec_meta``, ``_problem()``, ``_get_name()`` and
    the serial steps of an evaluation: ``_new_record(task)``, ``_set_point(u)``,
    ``_compute(rec)`` and ``_keep(rec, seconds, state=, where=)``.
    """

    _problem_comm: Any = None
    _model_comm: Any = None
    _peer_comm: Any = None
    _n_groups: int = 1
    _color: int = 0

    def _split_comm(self, comm: Any) -> Any:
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

    def _record_on_rank_zero(self) -> None:
        """Record on rank 0 of the problem's communicator only (every case passes there)."""
        if self._n_groups > 1:
            for recorder in self._rec_mgr:
                recorder.record_on_process = self._problem_comm.rank == 0

    def _shared_snapshot(self, snapshot: Any) -> Any:
        """Return group 0's ``snapshot`` on every rank (it recorded every case)."""
        if self._n_groups == 1:
            return snapshot
        wait_for_all(self._peer_comm)
        return self._peer_comm.bcast(snapshot if self._color == 0 else None, root=0)

    def _run_task(self, task: Task) -> tuple[_Outcome, BaseException | None]:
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

    def _evaluate_parallel(self, tasks: list[Task]) -> None:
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

    def _record_parallel(self, tasks: list[Task], mine: list[int]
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
        """Set the model's vectors and discrete variables from :meth:`_model_state`."""
        model = self._problem().model
        outputs, inputs, residuals, discrete_out, discrete_in = state
        model._outputs.set_val(outputs)
        model._inputs.set_val(inputs)
        model._residuals.set_val(residuals)
        for k, v in discrete_out.items():
            model._discrete_outputs[k] = copy.deepcopy(v)
        for k, v in discrete_in.items():
            model._discrete_inputs[k] = copy.deepcopy(v)
