"""The time a BO run has left: the initial design and the iterations timed apart.

The two phases of a run cost differently per design. The initial design is dealt
out to every model group at once, and in the tail-sitter's design space most of its
designs fail early and cheaply; an iteration waits for its planning (the surrogate
fits and the acquisition, which grow with the data) and for the slowest of its
designs, most of which succeed, and the designs the optimiser proposes are not those
of the initial design. A rate of designs per second measured over the initial design
and carried over to the iterations therefore promises a fraction of the real time,
and no measurement of the initial design predicts the iterations well (the README's
"The paper budget's reference run" gives the numbers). :class:`RunClock` keeps the
phases apart:

* while the initial design runs, its own remaining designs at its wall time per
  design so far (the progress line says so: "initial design about ... left");
* once iterations have run, each remaining iteration at the wall time of the
  iterations so far (planning and waiting included): their mean, and from 20
  iterations on their linear trend where it rises (a level or falling trend counts
  as the last 20 iterations' mean).

It is an estimate of the budget's remainder: the stop rule may end the run sooner.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RunClock"]

#: Iterations from which their duration's linear trend is extrapolated (before: mean).
TREND_FROM = 20


class RunClock:
    """Wall times of a run's phases and the time left (see the module notes)."""

    def __init__(self) -> None:
        self.iterations: list[tuple[int, float]] = []

    def iteration(self, t: int, seconds: float) -> None:
        """Add one iteration's wall time.

        Parameters
        ----------
        t : int
            The iteration's number (1, 2, ...).
        seconds : float
            Its wall time: planning, evaluations and the wait for the slowest [s].
        """
        self.iterations.append((int(t), float(seconds)))

    @staticmethod
    def initial_design_left(done: int, seconds: float, designs_left: int) -> float | None:
        """Return the estimated wall time of the initial design's remaining designs.

        Parameters
        ----------
        done : int
            Designs of the initial design evaluated in this run (a resumed run's
            recorded ones not counted).
        seconds : float
            Wall time of this run so far [s].
        designs_left : int
            Designs of the initial design still to evaluate.

        Returns
        -------
        float or None
            Seconds; None before any design of it was evaluated in this run.
        """
        if designs_left <= 0:
            return 0.0
        if done <= 0:
            return None
        return designs_left * float(seconds) / done

    def iterations_left(self, first: int, count: int) -> float | None:
        """Return the estimated wall time of the iterations still in the budget.

        Parameters
        ----------
        first : int
            The next iteration's number.
        count : int
            Iterations left (``first .. first + count - 1``).

        Returns
        -------
        float or None
            Seconds; None before any iteration was timed.
        """
        if count <= 0:
            return 0.0
        if not self.iterations:
            return None
        t = np.array([i for i, _ in self.iterations], dtype=float)
        s = np.array([d for _, d in self.iterations])
        if len(s) >= TREND_FROM and np.ptp(t) > 0:
            slope, intercept = np.polyfit(t, s, 1)
            recent = float(np.mean(s[-TREND_FROM:]))
            if slope <= 0.0:                   # not growing: the recent level
                return count * recent
            ahead = first + np.arange(count, dtype=float)
            return float(np.sum(np.maximum(intercept + slope * ahead, 0.5 * recent)))
        return count * float(np.mean(s))
