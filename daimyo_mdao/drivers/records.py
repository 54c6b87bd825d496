"""What the BO driver keeps per evaluation, and the evaluated set it reports."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["EvaluatedSet"]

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


def split_vector(vec: np.ndarray, layout: tuple[tuple[str, int], ...]) -> dict[str, np.ndarray]:
    out, i = {}, 0
    for name, size in layout:
        out[name] = np.array(vec[i:i + size])
        i += size
    return out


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
