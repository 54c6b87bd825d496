"""Settings of the aero block: the surrogate DoE box and the block's options."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from daimyo_mdao.components.aero.airfoil import ProfileDrag
from daimyo_mdao.components.aero.wing import Paneling
from daimyo_mdao.components.constants import DELTA_MAX, RHO
from daimyo_mdao.errors import BadInputError

_DEG = math.pi / 180.0

#: The library's AVL worker entry point (default of ``AeroOptions.avl_entry_point``).
DEFAULT_AVL_ENTRY_POINT: str = "daimyo_mdao.components.aero.avl_worker:analyse_avl"

_DOTTED = r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*"
_ENTRY_POINT = re.compile(rf"{_DOTTED}:{_DOTTED}")


@dataclass(frozen=True)
class StateRanges:
    """Box of the surrogate DoE (rad for angles, nondimensional rates).

    Attributes
    ----------
    alpha, beta, delta, p_hat, q_hat, r_hat : tuple of float
        ``(lower, upper)`` of each input; ``delta`` applies to both elevons.
    """

    alpha: tuple[float, float] = (-30.0 * _DEG, 90.0 * _DEG)
    beta: tuple[float, float] = (-30.0 * _DEG, 30.0 * _DEG)
    delta: tuple[float, float] = (-15.0 * _DEG, 15.0 * _DEG)
    p_hat: tuple[float, float] = (-0.25, 0.25)
    q_hat: tuple[float, float] = (-0.1, 0.1)
    r_hat: tuple[float, float] = (-0.25, 0.25)

    def __post_init__(self):  # noqa: D105
        for n in ("alpha", "beta", "delta", "p_hat", "q_hat", "r_hat"):
            lo, hi = getattr(self, n)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise BadInputError(f"state range {n} must be finite with lower < upper")

    @property
    def lower(self) -> np.ndarray:
        """Lower corner in :data:`STATE_NAMES` order."""
        return np.array([self.alpha[0], self.beta[0], self.delta[0], self.delta[0],
                         self.p_hat[0], self.q_hat[0], self.r_hat[0]])

    @property
    def upper(self) -> np.ndarray:
        """Upper corner in :data:`STATE_NAMES` order."""
        return np.array([self.alpha[1], self.beta[1], self.delta[1], self.delta[1],
                         self.p_hat[1], self.q_hat[1], self.r_hat[1]])


@dataclass(frozen=True)
class AeroOptions:
    """Settings of the aero block (frozen, passed as one typed option).

    Attributes
    ----------
    paneling : Paneling
        Vortex lattice (fixed per worker solver).
    airfoil_file : str or None
        Airfoil coordinates (Selig format); None: the packaged MH45.
    drag : ProfileDrag
        Profile-drag estimate (``ProfileDrag(enabled=False)``: inviscid AVL).
    cl_grid : tuple of float
        Trimmed lift coefficients of the polar fit and the C_L/C_D search.
    n_doe : int
        Flight states of the surrogate DoE (paper: 100).
    n_validation : int
        Fresh AVL states for the validation error (0: no validation).
    ranges : StateRanges
        DoE box.
    surrogate : {"gpx", "krg"}
        SMT model: ``GPX`` (egobox, fast) or ``KRG`` (SMT's own, slower).
    trend : {"linear", "constant"}
        Kriging trend; linear suits the nearly linear AVL coefficients and
        extrapolates smoothly.
    n_start : int
        Hyper-parameter optimiser restarts.
    seed : int
        Seed of the DoE and of the optimiser restarts.
    rho : float
        Air density [kg/m^3].
    timeout : float
        Seconds the AVL worker may take for one design.
    align_thrust : bool
        Mount the wing at the incidence that puts the phi-theory zero-lift
        direction on the thrust axis (default; see
        :func:`~daimyo_mdao.components.aero.avl_worker.analyse_avl`): the surrogates
        are then about the body (thrust-axis) frame. False: wing axes.
    max_trim_deflection : float
        Largest symmetric elevon deflection of a trimmed point [rad] (default:
        the elevon limit). The operating point (maximum C_L / C_D in trimmed
        flight) is sought among the polar's points that need no more; a design
        with fewer than three such points fails here, before any trajectory or
        tuning (it cannot fly trimmed).
    symmetric : bool
        Export each surrogate as its exact even or odd part under the mirror image
        (see the module notes): twice the training points in the prediction.
    avl_entry_point : str
        The function the AVL worker process runs for each design, as
        ``"package.module:function"`` (default :data:`DEFAULT_AVL_ENTRY_POINT`,
        :func:`~daimyo_mdao.components.aero.avl_worker.analyse_avl`). The worker
        imports the module (with the parent's ``sys.path``) and calls the function
        with the design's :class:`~daimyo_mdao.components.aero.avl_worker.AVLRequest`;
        it must return what ``analyse_avl`` returns. A wrapper of your own plugs in
        here (logging, caching, a patched solver); the fault-isolation tests plug in
        one that hangs or kills the worker. A module the worker cannot import is an
        error of the run, not a failed design.
    """

    paneling: Paneling = field(default_factory=Paneling)
    airfoil_file: str | None = None
    drag: ProfileDrag = field(default_factory=ProfileDrag)
    cl_grid: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
    n_doe: int = 100
    n_validation: int = 0
    ranges: StateRanges = field(default_factory=StateRanges)
    surrogate: str = "gpx"
    trend: str = "linear"
    n_start: int = 3
    seed: int = 0
    rho: float = RHO
    timeout: float = 60.0
    align_thrust: bool = True
    max_trim_deflection: float = DELTA_MAX
    symmetric: bool = True
    avl_entry_point: str = DEFAULT_AVL_ENTRY_POINT

    def __post_init__(self):  # noqa: D105
        if self.surrogate not in ("gpx", "krg"):
            raise BadInputError(f"unknown surrogate {self.surrogate!r}; choose gpx or krg")
        if self.trend not in ("linear", "constant"):
            raise BadInputError(f"unknown trend {self.trend!r}; choose linear or constant")
        if self.n_doe < 10:
            raise BadInputError(f"n_doe must be >= 10, got {self.n_doe}")
        if self.n_validation < 0:
            raise BadInputError(f"n_validation must be >= 0, got {self.n_validation}")
        if len(self.cl_grid) < 3:
            raise BadInputError("cl_grid needs at least 3 lift coefficients")
        if not (self.rho > 0 and self.timeout > 0):
            raise BadInputError("rho and timeout must be > 0")
        if not isinstance(self.avl_entry_point, str) or not _ENTRY_POINT.fullmatch(
                self.avl_entry_point):
            raise BadInputError(f"avl_entry_point must be a 'package.module:function' string, "
                                f"got {self.avl_entry_point!r}")

    @property
    def n_train(self) -> int:
        """Training points of each exported surrogate (the DoE and, if symmetric, its images)."""
        return 2 * self.n_doe if self.symmetric else self.n_doe
