"""Computational budgets of the DAIMYO run, as frozen dataclasses.

A budget fixes every knob that trades run time for fidelity. Three are named
(:data:`BUDGET_NAMES`):

``tiny``
    Smoke tests: 3 Sobol designs and one BO iteration, 2 Monte Carlo samples (a few
    minutes on 2 cores; not a meaningful front).
``quick``
    The default of ``make run``: about 5 to 7 minutes on a 2-core machine with two MPI
    processes (``daimyo run --ranks 2``), about 13 minutes serially (measured before the
    controller's compiled loop), and still shows a real
    Pareto front (10 Sobol designs and 20 BO iterations of 4 proposals: 90 evaluations,
    the paper's 16 Monte Carlo samples, a small tuning budget). With fewer samples the variance
    objective is so noisy that one design can dominate all others (README, "The quick
    budget, measured").
``paper``
    The paper's settings: Sobol DoE of 11 d - 5 = 127 designs, up to 200 BO
    iterations, stop at 0.1 % of the first iteration's improvement, the
    paper's 100-state aero DoE and its tuning loop (hours).

Other budgets come from a TOML file whose keys are the field names below
(``name`` optional); unknown keys, wrong types and out-of-range values are
bad input.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from daimyo_mdao.errors import BadInputError

#: The named budgets, smallest first.
BUDGET_NAMES: tuple[str, ...] = ("tiny", "quick", "paper")


@dataclass(frozen=True)
class Budget:
    """Every knob of one DAIMYO run.

    Attributes
    ----------
    name : str
        Label written to ``summary.json``.
    n_initial : int
        Designs of the outer Sobol DoE (paper: 11 d - 5 = 127).
    max_iterations : int
        Outer BO iterations after the DoE (paper: 200).
    stop_fraction : float
        Stop when the maximum acquisition drops below this fraction of its
        first-iteration value (paper: 0.001).
    batch_size : int
        Proposals per outer BO iteration (q); evaluated in parallel under MPI.
    n_samples : int
        Monte Carlo samples of the emulator's stochasticity per design (UP).
    tuning_initial : int
        Sobol DoE size of the inner gain-tuning BO.
    tuning_iterations : int
        Gain candidates the inner gain-tuning BO proposes after its DoE (in batches of
        ``TuningSettings.batch_size``, flown together).
    tuning_samples : int
        Monte Carlo samples per gain candidate during tuning (common random
        numbers: the first ``tuning_samples`` of the UP's ``n_samples``). The
        named budgets use ``tuning_samples == n_samples``, so the final UP flies
        exactly the samples the tuned gains were chosen on; fewer tuning samples
        are cheaper but the tuned gains may then crash on an unseen sample,
        which fails the design.
    aero_doe : int
        AVL states sampled per design for the force/moment surrogates (paper: 100).
    trajectory_nodes : int
        Node count of each mission's reference grid.
    """

    name: str = "custom"
    n_initial: int = 8
    max_iterations: int = 8
    stop_fraction: float = 1e-3
    batch_size: int = 1
    n_samples: int = 8
    tuning_initial: int = 8
    tuning_iterations: int = 6
    tuning_samples: int = 4
    aero_doe: int = 100
    trajectory_nodes: int = 101

    def __post_init__(self) -> None:
        """Validate every field."""
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type in ("int", int):
                if isinstance(v, bool) or not isinstance(v, int):
                    raise BadInputError(f"budget field {f.name} must be an integer, got {v!r}")
            elif f.type in ("float", float):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise BadInputError(f"budget field {f.name} must be a finite number, got {v!r}")
            elif f.type in ("str", str) and not isinstance(v, str):
                raise BadInputError(f"budget field {f.name} must be a string, got {v!r}")
        minimum = {
            "n_initial": 2, "max_iterations": 0, "batch_size": 1, "n_samples": 2,
            "tuning_initial": 2, "tuning_iterations": 0, "tuning_samples": 1, "aero_doe": 20,
            "trajectory_nodes": 21,
        }
        for k, lo in minimum.items():
            if getattr(self, k) < lo:
                raise BadInputError(f"budget field {k} must be >= {lo}, got {getattr(self, k)}")
        # about 100 times the paper's settings: beyond, a typo (extra zeros), not a budget
        maximum = {
            "n_initial": 20_000, "max_iterations": 20_000, "batch_size": 1024,
            "n_samples": 10_000, "tuning_initial": 10_000, "tuning_iterations": 10_000,
            "tuning_samples": 10_000, "aero_doe": 10_000, "trajectory_nodes": 100_001,
        }
        for k, hi in maximum.items():
            if getattr(self, k) > hi:
                raise BadInputError(f"budget field {k} must be <= {hi}, got {getattr(self, k)}")
        if not 0.0 <= self.stop_fraction < 1.0:
            raise BadInputError(f"budget field stop_fraction must lie in [0, 1), got "
                                f"{self.stop_fraction}")

    @classmethod
    def quick(cls) -> "Budget":
        """Return the ``quick`` budget (the default of ``make run``)."""
        return cls(name="quick", n_initial=10, max_iterations=20, batch_size=4, n_samples=16,
                   tuning_initial=6, tuning_iterations=6, tuning_samples=16, aero_doe=60)

    @classmethod
    def paper(cls) -> "Budget":
        """Return the paper's budget (hours of run time)."""
        return cls(name="paper", n_initial=11 * 12 - 5, max_iterations=200, stop_fraction=1e-3,
                   n_samples=16, tuning_initial=12, tuning_iterations=24, tuning_samples=16,
                   aero_doe=100)

    @classmethod
    def tiny(cls) -> "Budget":
        """Return a minimal budget for smoke tests (seconds, not a meaningful front)."""
        return cls(name="tiny", n_initial=3, max_iterations=1, n_samples=2, tuning_initial=2,
                   tuning_iterations=0, tuning_samples=2, aero_doe=60, trajectory_nodes=41)

    @classmethod
    def named(cls, spec: str | Path) -> "Budget":
        """Return a named budget (:data:`BUDGET_NAMES`) or load a TOML file."""
        if isinstance(spec, str) and spec in BUDGET_NAMES:
            return getattr(cls, spec)()
        path = Path(spec)
        if path.suffix.lower() != ".toml" and not path.exists():
            raise BadInputError(f"unknown budget {str(spec)!r}; choose "
                                f"{', '.join(BUDGET_NAMES)} or a TOML file of Budget fields")
        return cls.from_toml(path)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Budget":
        """Load a budget from a TOML file of field names (see the class docstring)."""
        path = Path(path)
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise BadInputError(f"cannot read budget file {str(path)!r}: {exc.strerror}") from None
        try:
            data: dict[str, Any] = tomllib.loads(raw.decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise BadInputError(f"budget file {str(path)!r} is not valid TOML: {exc}") from None
        data.setdefault("name", path.stem)
        return cls.from_mapping(data, where=repr(str(path)))

    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str = "the budget") -> "Budget":
        """Build a budget from field names (unknown fields are bad input).

        Parameters
        ----------
        data : dict
            Field name -> value (a TOML table).
        where : str
            Where the fields come from, for the error message.

        Returns
        -------
        Budget
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise BadInputError(f"unknown budget field(s) in {where}: {', '.join(unknown)}; "
                                f"known: {', '.join(f.name for f in fields(cls))}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        """Return the budget as a plain dictionary."""
        return dataclasses.asdict(self)
