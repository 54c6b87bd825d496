"""Resuming a BO run from its recorded cases, without evaluating them again.

Every evaluation goes through ``RecordingDebugging``: the case holds the design
variables, objectives and constraints as usual, ``success`` and, in ``msg``, a JSON
object ``{"daimyo_bo": {...}}`` (:meth:`~daimyo_mdao.drivers.records.Record.to_msg`)
with the iteration, the batch index, the unit-cube point, the driver-scaled objective
and constraint values, the hyperparameters the proposal was made with and the
acquisition value (floats written with ``repr``, so they round-trip exactly).
``resume=True`` reads those cases from ``resume_file`` (default: the driver's first
``SqliteRecorder``; SQLite recorders cannot append, so the file is read at setup,
before the recorder recreates it, and the old cases are recorded again, unevaluated,
at the start of the run, so the new file holds the whole history). Randomness comes
only from ``np.random.default_rng([seed, iteration])``, the surrogate fits are
deterministic functions of the data and the warm start, and the warm start is read
back from the cases, so a resumed run proposes exactly the points an uninterrupted one
would.

The batch size is fixed when a run starts and recorded with every case; a resumed run
keeps the recorded batch size whatever the number of ranks it now runs on (unless an
explicit ``q > 1`` is given), so a run killed on 2 ranks and resumed serially, or the
reverse, evaluates the same designs as an uninterrupted run. Each rank reads the resume
file itself (it must be on a file system every rank sees); the ranks check that they
read the same cases.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import openmdao.api as om
from openmdao.core.driver import RecordingDebugging
from openmdao.utils.mpi import MPI

from daimyo_mdao.drivers.records import Record, flatten, msg_iteration

__all__ = ["Resume", "recorded_iterations"]


def recorded_iterations(path: str | Path) -> np.ndarray:
    """Return the BO iteration of every driver case of a recorder file, in file order.

    Parameters
    ----------
    path : str or Path
        An ``om.SqliteRecorder`` file written by the BO driver.

    Returns
    -------
    numpy.ndarray
        One integer per driver case (the order of ``CaseReader.list_cases("driver",
        recurse=False)``): 0 for the initial design, then the iteration; -1 for a case
        whose ``msg`` the BO driver did not write.
    """
    reader = om.CaseReader(str(path))
    out = []
    for cid in reader.list_cases("driver", recurse=False, out_stream=None):
        it = msg_iteration(reader.get_case(cid).msg)
        out.append(-1 if it is None else it)
    return np.asarray(out, dtype=int)


class Resume:
    """Mixin of :class:`~daimyo_mdao.drivers.bo_driver.DaimyoBODriver`: the resume.

    The host driver provides ``options["resume_file"]`` and ``options["q"]``,
    ``msginfo``, ``_rec_mgr``, ``_problem()``, ``_get_name()``, ``iter_count``,
    ``_rec_meta``, ``_log()``, ``_blank_responses()``, ``_dim``, the layouts
    ``_dv_layout``, ``_obj_layout``, ``_con_layout`` and ``_problem_comm`` /
    ``_n_groups`` (:class:`~daimyo_mdao.drivers.mpi_dealing.MPIDealing`).
    """

    _resume_records: list[Record] | None = None

    def _resume_path(self) -> Path | None:
        """Return the case file to resume from: ``resume_file`` or the first SQLite one."""
        if self.options["resume_file"] is not None:
            return Path(self.options["resume_file"])
        for rec in self._rec_mgr._recorders:
            if isinstance(rec, om.SqliteRecorder):
                return Path(rec._filepath)
        raise ValueError(f"{self.msginfo}: resume=True needs option resume_file or an "
                         "om.SqliteRecorder attached to the driver")

    def _load_resume(self) -> list[Record]:
        """Read the complete cases of the resume file as records (model values included)."""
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
            rec.x_model = flatten(case.get_design_vars(scaled=False), self._dv_layout)
            if rec.success:
                rec.y_model = flatten(case.get_objectives(scaled=False), self._obj_layout)
                rec.g_model = flatten(case.get_constraints(scaled=False), self._con_layout)
            records.append(rec)
        self._log(f"resume: {len(records)} evaluations read from {path}")
        return records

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

    def _rerecord(self, rec: Record) -> None:
        """Record a resumed case again (no evaluation), so the new file is complete."""
        self._blank_responses()
        self._restore_case(rec.case)
        if not rec.success:
            self._blank_responses()  # a file written before failed cases held NaN
        with RecordingDebugging(self._get_name(), self.iter_count, self):
            self._rec_meta = {"success": int(rec.success), "msg": rec.to_msg()}
        self.iter_count += 1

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

    def _restore_case(self, case: Any) -> None:
        """Load a recorded case into the model (warnings of the reader silenced)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._problem().load_case(case)
