"""Physical constants and the actuator limits of the tail-sitter (one definition for all blocks).

Values from the paper (DESIGN.md, "Physics conventions"): gravity along -z, sea-level air,
thrust per propeller in ``[0, 25] N`` and elevons within ``+-15 deg`` (the printed
``+15`` for ``delta_min`` is a misprint). A user's own vehicle changes the limits in its
problem file; these are the defaults.
"""

from __future__ import annotations

import math

#: Gravitational acceleration [m/s^2].
G: float = 9.81
#: Air density [kg/m^3].
RHO: float = 1.225
#: Thrust limits per propeller [N].
T_MIN: float = 0.0
T_MAX: float = 25.0
#: Elevon deflection limit [rad] (15 deg).
DELTA_MAX: float = math.radians(15.0)
