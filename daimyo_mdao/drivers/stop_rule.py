"""When a Bayesian-optimisation run has converged: the driver's stop rule.

The paper stops when the maximum acquisition falls below 0.1 % of its value at the
first iteration. On a front still far from converged that fires early: the first
expected improvement is large (the initial design's front is poor and the surrogate
is uncertain everywhere), the next ones collapse as soon as that front is modelled,
and one low iteration says little about the next. A concave two-objective test
problem ended after 3 iterations at 61 % of its true hypervolume.

:class:`StopRule` with ``rule="front"`` (the default) measures convergence against
what the run has already found instead, and asks for it to last:

* the maximum acquisition of each of the last ``patience`` iterations is below
  ``fraction`` times the plan's *scale* (:attr:`~daimyo_mdao.drivers.proposals.Plan.scale`:
  the hypervolume the feasible front dominates, for hypervolume EI; for EI of one
  objective, which has no such natural scale -- the spread of the values is set by
  the worst designs -- the first iteration's acquisition, as in the paper), so the
  surrogates expect no improvement worth having; and
* the observed front did not grow either over those iterations: its hypervolume
  with the run's reference point (one objective: minus the best feasible value) rose
  by at most ``fraction`` times the scale, so the surrogates are not simply wrong
  about where the front still moves.

``rule="first"`` is the paper's rule (with ``patience = 1``: the run stops at the
first iteration below). ``benchmarks/bo.py --stop-rule`` prints where both end on
ZDT1-3 and DTLZ2 and the hypervolume reached there.
"""

from __future__ import annotations

import math

__all__ = ["STOP_RULES", "StopRule"]

#: The stop rules: the default measures against the front, the paper's the first iteration.
STOP_RULES: tuple[str, ...] = ("front", "first")


class StopRule:
    """State of the stop test over a run's improvement iterations.

    Parameters
    ----------
    fraction : float
        ``stop_fraction``; 0 never stops.
    patience : int
        Consecutive iterations the condition must hold.
    rule : str
        ``"front"`` or ``"first"`` (module notes).
    """

    def __init__(self, fraction: float, patience: int = 5, rule: str = "front") -> None:
        if rule not in STOP_RULES:
            raise ValueError(f"stop_rule must be one of {STOP_RULES}, got {rule!r}")
        self.fraction = float(fraction)
        self.patience = int(patience)
        self.rule = rule
        self.first_log_acq: float | None = None
        self.below = 0
        self._fronts: list[float] = []

    def update(self, log_acq: float, scale: float | None, front: float | None) -> bool:
        """Count one improvement iteration; return True when the run has converged.

        Parameters
        ----------
        log_acq : float
            Log of the iteration's maximum acquisition.
        scale : float or None
            The plan's scale (same units as the acquisition); None or not positive:
            the first iteration's acquisition is the scale (as in the paper's rule).
        front : float or None
            The observed front's measure before this iteration's evaluations (module
            notes); None when nothing feasible has been found yet.
        """
        self._fronts.append(-math.inf if front is None else float(front))
        own = self.rule == "front" and scale is not None and scale > 0.0
        if self.first_log_acq is None:
            self.first_log_acq = log_acq
            if not own:  # the first iteration is the scale
                return False
        if self.fraction <= 0.0:
            return False
        log_scale = math.log(scale) if own else self.first_log_acq
        self.below = self.below + 1 if log_acq < log_scale + math.log(self.fraction) else 0
        if self.below < self.patience:
            return False
        if self.rule == "first":
            return True
        if len(self._fronts) <= self.patience:
            return False
        grown = self._fronts[-1] - self._fronts[-1 - self.patience]
        return bool(grown <= self.fraction * math.exp(log_scale))

    def describe(self) -> str:
        """Return what fired, for the run's log."""
        if self.rule == "first":
            return (f"log acquisition below log({self.fraction}) + its first value for "
                    f"{self.below} iteration(s)")
        return (f"acquisition below {self.fraction} x the front for {self.below} iterations "
                f"and the front grew by at most as much over the last {self.patience}")
