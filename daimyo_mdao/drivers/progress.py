"""The time a BO run has left: the initial design and the iterations timed apart.

The two phases of a run cost differently per design. The initial design is dealt
out to every model group at once and most of its designs fail early and cheaply
(in the paper-budget run 64 % of them, at a fifth of the time of a successful
one); an iteration waits for its planning (the surrogate fits and the acquisition,
which grow with the data) and for the slowest of its designs, most of which
succeed. A rate of designs per second measured over the initial design and carried
over to the iterations therefore promises a fraction of the real time (on the
paper budget a third). :class:`RunClock` keeps the phases apart:

* the initial design's remaining designs at its own wall time per design so far;
* each remaining iteration at the wall time of the iterations so far (planning
  and waiting included): their mean, and from 20 iterations on their linear trend
  where it rises (the planning's cost grows with the number of evaluations; a level
  or falling trend counts as the last 20 iterations' mean); before the first
  iteration, at the mean time of a successful evaluation of the initial design
  (an iteration lasts about as long as its slowest design, and proposals mostly
  succeed).

It is an estimate of the budget's remainder: the stop rule may end the run sooner.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["RunClock"]

#: Iterations from which their duration's linear trend is extrapolated (before: mean).
TREND_FROM = 20


class RunClock:
    """Wall times of a run's phases and the time left (see the module notes)."""

    def __init__(self) -> None:
        self.doe_seconds = 0.0
        self.doe_designs = 0
        self.success_seconds: list[float] = []
        self.all_seconds: list[float] = []
        self.iterations: list[tuple[int, float]] = []

    def evaluated(self, success: bool, seconds: float) -> None:
        """Count one evaluation's own time (one model group's)."""
        self.all_seconds.append(float(seconds))
        if success:
            self.success_seconds.append(float(seconds))

    def initial_design(self, designs: int, seconds: float) -> None:
        """Set the initial design's progress: designs evaluated in this run, wall time."""
        self.doe_designs, self.doe_seconds = int(designs), float(seconds)

    def iteration(self, t: int, seconds: float) -> None:
        """Add iteration ``t``'s wall time (planning, evaluation and waiting)."""
        self.iterations.append((int(t), float(seconds)))

    def _iteration_seconds(self, first: int, count: int) -> float | None:
        """Total wall time of iterations ``first .. first + count - 1`` (None: no data)."""
        if count <= 0:
            return 0.0
        if self.iterations:
            t = np.array([i for i, _ in self.iterations], dtype=float)
            s = np.array([d for _, d in self.iterations])
            if len(s) >= TREND_FROM and np.ptp(t) > 0:
                slope, intercept = np.polyfit(t, s, 1)
                recent = float(np.mean(s[-TREND_FROM:]))
                if slope <= 0.0:               # not growing: the recent level
                    return count * recent
                ahead = first + np.arange(count, dtype=float)
                return float(np.sum(np.maximum(intercept + slope * ahead, 0.5 * recent)))
            return count * float(np.mean(s))
        per = self.success_seconds or self.all_seconds
        return count * float(np.mean(per)) if per else None

    def seconds_left(self, doe_left: int, next_iteration: int,
                     iterations_left: int) -> float | None:
        """Estimated wall time of the rest of the budget (None: nothing timed yet).

        Parameters
        ----------
        doe_left : int
            Designs of the initial design still to evaluate.
        next_iteration : int
            The next BO iteration's number (1 while the initial design runs).
        iterations_left : int
            BO iterations still in the budget.
        """
        doe = 0.0
        if doe_left > 0:
            if self.doe_designs == 0:
                return None
            doe = doe_left * self.doe_seconds / self.doe_designs
        rest = self._iteration_seconds(next_iteration, iterations_left)
        if rest is None or not math.isfinite(doe + rest):
            return None
        return doe + rest
