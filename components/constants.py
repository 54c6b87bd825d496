"""Physical constants and the actuator limits of the tail-sitter (one definition for all blocks).

Values from the paper (DESIGN.md, "Physics conventions"): gravity along -z, sea-level air,
thrust per propeller in ``[0, 25] N`` and elevons within ``+-15 deg`` (the printed
``+15`` for ``delta_min`` is a misprint). A user's own vehicle sets its limits in its
problem file (:class:`ActuatorLimits`, passed to every block that saturates or
constrains the inputs); these are the defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from daimyo_mdao.errors import BadInputError

#: Gravitational acceleration [m/s^2].
G: float = 9.81
#: Air density [kg/m^3].
RHO: float = 1.225
#: Thrust limits per propeller [N].
T_MIN: float = 0.0
T_MAX: float = 25.0
#: Elevon deflection limit [rad] (15 deg).
DELTA_MAX: float = math.radians(15.0)


@dataclass(frozen=True)
class ActuatorLimits:
    """Input limits of a vehicle: thrust per propeller and elevon deflection.

    Parameters
    ----------
    thrust_min, thrust_max : float
        Thrust of each propeller [N].
    elevon : float
        Largest elevon deflection either way [rad].
    """

    thrust_min: float = T_MIN
    thrust_max: float = T_MAX
    elevon: float = DELTA_MAX

    def __post_init__(self) -> None:
        """Validate."""
        vals = (self.thrust_min, self.thrust_max, self.elevon)
        if not all(math.isfinite(v) for v in vals):
            raise BadInputError("actuator limits must be finite")
        if not 0.0 <= self.thrust_min < self.thrust_max:
            raise BadInputError(f"thrust limits must satisfy 0 <= min < max, got "
                                f"{self.thrust_min}, {self.thrust_max}")
        if not 0.0 < self.elevon < math.pi / 2:
            raise BadInputError(f"the elevon limit must lie in (0, 90) deg, got "
                                f"{math.degrees(self.elevon):g} deg")

    @property
    def lower(self) -> np.ndarray:
        """Lower limits of ``u = (T1, T2, delta1, delta2)``."""
        return np.array([self.thrust_min, self.thrust_min, -self.elevon, -self.elevon])

    @property
    def upper(self) -> np.ndarray:
        """Upper limits of ``u``."""
        return np.array([self.thrust_max, self.thrust_max, self.elevon, self.elevon])

    @property
    def scale(self) -> np.ndarray:
        """Reference magnitude of each input (for scaled violations)."""
        return np.array([self.thrust_max, self.thrust_max, self.elevon, self.elevon])


#: The paper's limits.
PAPER_LIMITS = ActuatorLimits()
