"""What the BO driver keeps per evaluation, and the evaluated set it reports.

:class:`Task` is a design to evaluate, :class:`Record` its outcome as the driver keeps
it and writes it into the recorded case's ``msg`` (:data:`MSG_KEY`), and
:class:`EvaluatedSet` the evaluations of a run as the driver reports them.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["EvaluatedSet", "Record", "Task", "flatten", "is_feasible", "recorded_cases",
           "split_vector"]

#: key of the driver's JSON object in a recorded case's ``msg``
MSG_KEY = "daimyo_bo"


@dataclass(frozen=True)
class EvaluatedSet:
    """Every evaluation of a run, in evaluation order.

    Attributes
    ----------
    X : numpy.ndarray
        Design vectors in model units (design variables concatenated in the driver's
        order), shape (n, n_x).
    U : numpy.ndarray
        The same points in the unit cube, shape (n, n_x).
    Y : numpy.ndarray
        Objectives in model units, NaN where the evaluation failed, shape (n, n_obj).
    G : numpy.ndarray
        Constraints in model units, NaN where failed, shape (n, n_con).
    success : numpy.ndarray
        Whether the evaluation succeeded, shape (n,).
    feasible : numpy.ndarray
        Successful and within every constraint bound, shape (n,).
    iteration : numpy.ndarray
        0 for the initial design, then the BO iteration, shape (n,).
    design_vars, objectives, constraints : tuple of (str, int)
        Names and sizes, giving the column layout of ``X``, ``Y`` and ``G``.
    """

    X: np.ndarray
    U: np.ndarray
    Y: np.ndarray
    G: np.ndarray
    success: np.ndarray
    feasible: np.ndarray
    iteration: np.ndarray
    design_vars: tuple[tuple[str, int], ...] = ()
    objectives: tuple[tuple[str, int], ...] = ()
    constraints: tuple[tuple[str, int], ...] = ()

    def __len__(self) -> int:
        """Return the number of evaluations."""
        return int(self.success.shape[0])

    def subset(self, rows: np.ndarray) -> "EvaluatedSet":
        """Return the evaluations selected by an index or boolean array."""
        return EvaluatedSet(
            self.X[rows], self.U[rows], self.Y[rows], self.G[rows], self.success[rows],
            self.feasible[rows], self.iteration[rows], self.design_vars, self.objectives,
            self.constraints,
        )

    def design_dict(self, row: int) -> dict[str, np.ndarray]:
        """Design variables of one evaluation, by name, in model units."""
        return split_vector(self.X[row], self.design_vars)

    @classmethod
    def from_records(cls, records: Sequence["Record"],
                     design_vars: tuple[tuple[str, int], ...],
                     objectives: tuple[tuple[str, int], ...],
                     constraints: tuple[tuple[str, int], ...],
                     feasible: Callable[[np.ndarray | None], bool]) -> "EvaluatedSet":
        """Return the evaluated set of the driver's records.

        Parameters
        ----------
        records : sequence of Record
            The evaluations, in order.
        design_vars, objectives, constraints : tuple of (str, int)
            Column layouts.
        feasible : callable
            ``feasible(g)`` of driver-scaled constraint values.

        Returns
        -------
        EvaluatedSet
            Model values (driver-scaled where a record has none), NaN where failed.
        """
        n = len(records)
        n_x, n_y, n_g = (sum(s for _, s in lay) for lay in (design_vars, objectives,
                                                             constraints))
        X = np.full((n, n_x), np.nan)
        Y = np.full((n, n_y), np.nan)
        G = np.full((n, n_g), np.nan)
        for i, r in enumerate(records):
            if r.x_model is not None:
                X[i] = r.x_model
            if r.success:
                Y[i] = r.y_model if r.y_model is not None else r.y
                G[i] = r.g_model if r.g_model is not None else r.g
        return cls(
            X=X, U=np.array([r.u for r in records]).reshape(n, n_x), Y=Y, G=G,
            success=np.array([r.success for r in records], dtype=bool),
            feasible=np.array([r.success and feasible(r.g) for r in records], dtype=bool),
            iteration=np.array([r.iteration for r in records], dtype=int),
            design_vars=design_vars, objectives=objectives, constraints=constraints,
        )


def split_vector(vec: np.ndarray, layout: tuple[tuple[str, int], ...]) -> dict[str, np.ndarray]:
    """Split a concatenated vector into named parts of the sizes in ``layout``."""
    out, i = {}, 0
    for name, size in layout:
        out[name] = np.array(vec[i:i + size])
        i += size
    return out


def flatten(values: dict[str, Any], layout: tuple[tuple[str, int], ...]) -> np.ndarray:
    """Concatenate named values in the order of ``layout`` (NaN for a missing name).

    The inverse of :func:`split_vector`.
    """
    parts = []
    for name, size in layout:
        val = values.get(name)
        if val is None:
            parts.append(np.full(size, np.nan))
        else:
            parts.append(np.asarray(val, dtype=float).ravel()[:size])
    return np.concatenate(parts) if parts else np.zeros(0)


def is_feasible(g: np.ndarray | None, lower: np.ndarray, upper: np.ndarray) -> bool:
    """Whether driver-scaled constraint values ``g`` lie within their bounds (None: no)."""
    if g is None:
        return False
    return bool(np.all(g >= lower) and np.all(g <= upper))


@dataclass
class Task:
    """One design to evaluate: unit-cube point and its place in the run.

    ``hyper`` and ``log_acq`` are the hyperparameters and the acquisition value of the
    proposal it comes from (None for the initial design), written into its record.
    """

    u: np.ndarray
    iteration: int
    index: int
    mode: str
    hyper: dict[str, Any] | None = None
    log_acq: float | None = None


@dataclass
class Record:
    """One evaluation, as the driver keeps it and writes it into the case ``msg``."""

    iteration: int
    index: int
    u: np.ndarray
    success: bool
    mode: str
    y: np.ndarray | None = None  # driver-scaled objectives
    g: np.ndarray | None = None  # driver-scaled constraints
    hyper: dict[str, Any] | None = None
    log_acq: float | None = None
    error: str = ""
    q: int | None = None  # the run's batch size (fixed at its start, kept on resume)
    x_model: np.ndarray | None = None
    y_model: np.ndarray | None = None
    g_model: np.ndarray | None = None
    case: Any = None  # the Case a resumed record came from
    snapshot: Any = field(default=None, repr=False)

    def to_msg(self, complete: bool = True) -> str:
        """Return the case ``msg``: ``{"daimyo_bo": {...}}``.

        ``complete=False`` marks an evaluation that did not finish (a resume evaluates
        it again).
        """
        info = {
            "complete": complete,
            "iteration": self.iteration,
            "index": self.index,
            "mode": self.mode,
            "u": [float(v) for v in self.u],
            "y": None if self.y is None else [float(v) for v in self.y],
            "g": None if self.g is None else [float(v) for v in self.g],
            "hyper": self.hyper,
            "log_acq": self.log_acq,
            "error": self.error,
            "q": self.q,
        }
        return json.dumps({MSG_KEY: info})

    @classmethod
    def from_msg(cls, msg: str, success: bool) -> "Record | None":
        """Return the record a case ``msg`` holds.

        None for a case of another driver or an incomplete one.
        """
        try:
            info = json.loads(msg)[MSG_KEY]
        except (TypeError, ValueError, KeyError):
            return None
        if not info.get("complete", True):
            return None  # the run stopped inside this evaluation: evaluate it again
        return cls(
            iteration=int(info["iteration"]),
            index=int(info["index"]),
            u=np.asarray(info["u"], dtype=float),
            success=bool(success),
            mode=str(info["mode"]),
            y=None if info["y"] is None else np.asarray(info["y"], dtype=float),
            g=None if info["g"] is None else np.asarray(info["g"], dtype=float),
            hyper=info["hyper"],
            log_acq=None if info["log_acq"] is None else float(info["log_acq"]),
            error=str(info.get("error", "")),
            q=None if info.get("q") is None else int(info["q"]),
        )


def msg_iteration(msg: str) -> int | None:
    """Return the driver iteration a case ``msg`` names (0: initial design), else None.

    Incomplete cases (the run stopped inside them) count too.
    """
    try:
        return int(json.loads(msg)[MSG_KEY]["iteration"])
    except (TypeError, ValueError, KeyError):
        return None


def recorded_cases(path: str | Path) -> Iterator[tuple[Any, dict[str, Any]]]:
    """Yield each case of this driver in a recorder file with its driver information.

    Parameters
    ----------
    path : str or Path
        An OpenMDAO ``SqliteRecorder`` file (a run folder's ``cases.sql``).

    Yields
    ------
    case : openmdao Case
        A driver case whose ``msg`` holds :data:`MSG_KEY`, in the recorder's order.
    info : dict
        That ``msg``'s JSON object: ``iteration``, ``index``, ``mode``, ``hyper``,
        ``error``, ... (an incomplete case, the run stopped inside it, has
        ``complete`` False).
    """
    import openmdao.api as om

    reader = om.CaseReader(str(path))
    for cid in reader.list_cases("driver", recurse=False, out_stream=None):
        case = reader.get_case(cid)
        try:
            info = json.loads(case.msg)[MSG_KEY]
        except (TypeError, ValueError, KeyError):
            continue
        yield case, info
