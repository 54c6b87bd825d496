"""Prop wash: the propellers' slipstream over the elevons (the paper's future work).

Each elevon spans the trailing edge of an outer panel, behind the propeller at the
panel's leading edge (the paper's layout), so it sees the free stream plus that
propeller's slipstream. Without it the phi-theory elevon moments vanish with
``v_x |v|`` and the landing's final pitch-up into hover cannot be flown (the paper's
"violent behaviour near the end of the mission").

Model (momentum theory in the phi-theory form)
----------------------------------------------
Actuator-disk theory gives the far-wake velocity ``V_w^2 = V_0^2 + 2 T / (rho A_p)``
of a propeller of disk area ``A_p`` and thrust ``T`` in an axial inflow ``V_0``: the
slipstream's dynamic pressure exceeds the free stream's by ``T / A_p`` far behind the
disk. The phi-theory moments are ``K v_x |v| delta``, i.e. proportional to the
elevon's dynamic pressure over ``rho / 2``, so the slipstream adds to each elevon's
``v_x |v|`` the term ``kappa T_j`` of the propeller ``j`` in front of it::

    w_1 = v_x |v| + kappa T_2      (delta1, right elevon, behind T2, right propeller)
    w_2 = v_x |v| + kappa T_1      (delta2, left elevon,  behind T1, left propeller)
    kappa = k_w eta 2 / (rho A_p)                                     [m/kg]

with ``eta`` the fraction of the elevon span inside the contracted slipstream and
``k_w`` the fraction of the far-wake dynamic-pressure increment reached at the
elevon. The low-fidelity torques (:func:`~daimyo_mdao.components.trajectory.lf_model.lf_torque`)
become ``tau_x = K_phi (w_2 d_2 - w_1 d_1)``, ``tau_y = K_theta (w_1 d_1 + w_2 d_2) +
K_muT (T_1 + T_2)``, ``tau_z = K_psi (w_2 d_2 - w_1 d_1) + lT_y (T_2 - T_1)``; the
force equation is unchanged (no elevon force in phi-theory), so the flat map's
attitude and total thrust are unchanged and the elevons follow algebraically. This
is the structure Tal, Ryou & Karaman (T-RO 2023, the paper's ``tal:2023``) identify
empirically (a thrust-induced flap force and a ``c_muT`` thrust moment); here the
coefficients come from momentum theory and AVL instead of a wind tunnel, as the
open-source tail-sitter autopilots scale their elevon gains with the slipstream.

The thrust moment ``K_muT``: the thrust axis lies on the zero-lift line of the wing
trimmed at its operating point (``incidence = alpha_star - C_L_star / CL_alpha``),
so the wing strip immersed in the slipstream flies at zero lift, where the trimmed
wing's pitching moment is ``Cm_0 = -Cm_alpha C_L_star / CL_alpha`` (nose up for a
stable wing). Spreading that moment evenly over the wing area, the strip behind
each disk (width ``eta`` times the outer-panel span, the local chord) adds
``-k_w (T_j / A_p) S_strip c Cm_0`` about body y. With AVL's ``Cm_alpha = -trim_slope
Cm_delta`` and ``K_theta = rho S c (-Cm_delta) / 4`` this is ``K_muT T_j`` with::

    K_muT = kappa K_theta trim_slope (alpha_star - incidence) S_outer / S      [m]

(``S_outer / S``: the two outer panels' share of the reference area). In hover the
pitch trim then needs ``delta = -K_muT / (K_theta kappa)`` besides ``delta_star``
(0.25 deg for the baseline): small, but it is what the strip needs.

Parameters and their defaults (:class:`PropWash`)
-------------------------------------------------
* ``propeller_diameter = 12 in`` (0.3048 m). The paper gives none; 12 in is what
  the paper's baseline fits: the disk is centred on the outer panel (``lT_y = 0.35
  m``) whose span is 0.30 m, so a 12 in disk spans it, and its hover disk loading
  (11.7 N on 0.073 m^2, 160 N/m^2, induced velocity 8 m/s) is a usual one for a
  2.4 kg vehicle with 25 N per motor.
* ``wake_factor k_w = 0.8``. Behind an actuator disk the axial induced velocity on
  the axis grows as ``(1 + x / sqrt(x^2 + R^2)) / 2`` of its far-wake value
  (semi-infinite vortex cylinder): 0.5 at the disk, 0.85 one radius and 0.95 one
  diameter behind it. The elevon's centre lies ``(1 + f_con) c / 2 + 3 cm`` = 0.21 m
  (0.69 D) behind the baseline's disk, where the factor is 0.907. In hover the
  dynamic-pressure increment goes with its square (0.82); in fast flight with the
  factor itself (0.9). The elevons matter at low speed: 0.8.
* ``immersed_span_fraction eta = 0.75``. Continuity in hover makes the slipstream's
  area ``A_p / (2 x 0.907)`` at the elevon: a diameter of 0.74 D = 0.23 m over the
  0.30 m elevon span of the baseline.
* ``kappa`` is uncertain (the factors above are tens of per cent estimates): the
  reality emulator flies a scattered kappa (``Disturbances.prop_wash_scale``).

These give ``kappa = 13.4 m/kg``: at hover thrust (11.7 N per propeller) ``kappa T =
156 m^2/s^2``, the elevon authority of 12.5 m/s of airspeed; at the baseline's
cruise (27 m/s, 1.8 N per propeller) it adds 3 % to ``v_x |v| = 740 m^2/s^2``.

The reality emulator (:class:`~daimyo_mdao.components.flight.emulator_types.Slipstream`)
adds, per side, the slipstream's dynamic pressure from momentum theory with the
axial inflow ``max(v_x, 0)`` times AVL's own control derivatives of that elevon and
the strip's zero-lift moment. Descent through the own wake (``v_x < 0``: the
vortex-ring and windmill-brake states, where momentum theory does not hold) is
treated as hover: the inflow is taken as 0 and the static slipstream is added to
the reversed free stream that the AVL surrogates already hold. The low-fidelity
model keeps ``w = v_x |v| + kappa T`` for every ``v_x`` (smooth, so the flat map
stays differentiable); the missions never fly tail first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.constants import RHO
from daimyo_mdao.errors import BadInputError

__all__ = ["PropWash", "PropWashComp", "outer_panel_fraction", "thrust_moment_coefficient"]

#: One inch [m].
INCH: float = 0.0254


@dataclass(frozen=True)
class PropWash:
    """Prop-wash settings of a vehicle (the problem file's ``[vehicle]`` prop-wash keys).

    Parameters
    ----------
    enabled : bool
        Model the slipstream over the elevons (default False: the paper's model,
        today's numbers exactly).
    propeller_diameter : float
        Propeller diameter [m] (default 12 in; see the module notes).
    immersed_span_fraction : float
        Fraction ``eta`` of each elevon's span inside the contracted slipstream, in
        (0, 1].
    wake_factor : float
        Fraction ``k_w`` of the far-wake dynamic-pressure increment reached at the
        elevon, in (0, 1] (0.25 at the disk in hover, 1 far behind it).
    """

    enabled: bool = False
    propeller_diameter: float = 12.0 * INCH
    immersed_span_fraction: float = 0.75
    wake_factor: float = 0.8

    def __post_init__(self) -> None:
        """Validate."""
        if not isinstance(self.enabled, bool):
            raise BadInputError(f"prop_wash must be true or false, got {self.enabled!r}")
        d = self.propeller_diameter
        if not (math.isfinite(d) and 0.0 < d <= 2.0):
            raise BadInputError(f"propeller_diameter must lie in (0, 2] m, got {d}")
        for name in ("immersed_span_fraction", "wake_factor"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v <= 1.0):
                raise BadInputError(f"{name} must lie in (0, 1], got {v}")

    @property
    def disk_area(self) -> float:
        """Propeller disk area ``A_p = pi D^2 / 4`` [m^2]."""
        return math.pi * self.propeller_diameter**2 / 4.0

    @property
    def kappa(self) -> float:
        """``kappa = k_w eta 2 / (rho A_p)`` [m/kg] (0 when disabled)."""
        if not self.enabled:
            return 0.0
        return self.wake_factor * self.immersed_span_fraction * 2.0 / (RHO * self.disk_area)

    def switched(self, enabled: bool) -> PropWash:
        """Return the same settings with the switch set."""
        return PropWash(bool(enabled), self.propeller_diameter, self.immersed_span_fraction,
                        self.wake_factor)


def outer_panel_fraction(chord, y_le):
    """Share ``S_outer / S`` of the two outer panels in the reference area.

    Parameters
    ----------
    chord : array_like, shape (3,)
        ``c_sym, c_fus, c_tip`` [m].
    y_le : array_like, shape (3,)
        ``0, y_fus, y_tip`` [m].

    Returns
    -------
    float
        Trapezoid areas: ``(y_tip - y_fus)(c_fus + c_tip)`` over that plus
        ``y_fus (c_sym + c_fus)``.
    """
    c0, c1, c2 = (float(v) for v in np.ravel(chord)[:3])
    y1, y2 = (float(v) for v in np.ravel(y_le)[1:3])
    outer = (y2 - y1) * (c1 + c2)
    return outer / (y1 * (c0 + c1) + outer)


def thrust_moment_coefficient(kappa: float, K_theta: float, trim_slope: float,
                              alpha_star: float, incidence: float,
                              outer_fraction: float) -> float:
    """``K_muT = kappa K_theta trim_slope (alpha_star - incidence) S_outer / S`` [m].

    The pitching moment about body y (positive nose down) per newton of thrust of
    the wing strip immersed in the slipstream at zero lift (see the module notes).
    """
    if kappa == 0.0:  # no prop wash: exactly 0 (not -0.0)
        return 0.0
    return kappa * K_theta * trim_slope * (alpha_star - incidence) * outer_fraction


class PropWashComp(om.ExplicitComponent):
    """Prop-wash coefficients ``kappa`` and ``K_muT`` of a design (exact partials)."""

    def initialize(self):
        """Declare options."""
        self.options.declare("prop_wash", default=PropWash(), types=PropWash,
                             desc="Propeller diameter, immersed span fraction, wake factor")

    def setup(self):
        """Declare inputs and outputs."""
        self.add_input("K_theta", val=0.01, units="kg", desc="Phi-theory pitch coefficient")
        self.add_input("trim_slope", val=0.0, desc="d delta_trim / d alpha of the trim schedule")
        self.add_input("alpha_star", val=0.0, units="rad", desc="Operating-point angle of attack")
        self.add_input("incidence", val=0.0, units="rad", desc="Wing incidence to the thrust axis")
        self.add_input("chord", val=np.array([0.6, 0.3, 0.15]), units="m",
                       desc="Chord of the three sections")
        self.add_input("y_le", val=np.array([0.0, 0.2, 0.5]), units="m",
                       desc="Spanwise position of the three sections")
        self.add_output("kappa", val=0.0, units="m/kg",
                        desc="Elevon v_x |v| increment per newton of its propeller's thrust")
        self.add_output("K_muT", val=0.0, units="m",
                        desc="Pitching moment (nose down) per newton of total thrust")
        self.declare_partials("K_muT", ["K_theta", "trim_slope", "alpha_star", "incidence",
                                        "chord", "y_le"])

    def compute(self, inputs, outputs):
        """Evaluate the coefficients."""
        kappa = self.options["prop_wash"].kappa
        f = outer_panel_fraction(inputs["chord"], inputs["y_le"])
        outputs["kappa"] = kappa
        outputs["K_muT"] = thrust_moment_coefficient(
            kappa, float(inputs["K_theta"][0]), float(inputs["trim_slope"][0]),
            float(inputs["alpha_star"][0]), float(inputs["incidence"][0]), f)

    def compute_partials(self, inputs, partials):
        """Product rule; the area share by the quotient rule."""
        kappa = self.options["prop_wash"].kappa
        kt, s = float(inputs["K_theta"][0]), float(inputs["trim_slope"][0])
        a = float(inputs["alpha_star"][0]) - float(inputs["incidence"][0])
        c0, c1, c2 = (float(v) for v in inputs["chord"])
        y1, y2 = (float(v) for v in inputs["y_le"][1:3])
        n = (y2 - y1) * (c1 + c2)
        d = y1 * (c0 + c1) + n
        f = n / d
        partials["K_muT", "K_theta"] = kappa * s * a * f
        partials["K_muT", "trim_slope"] = kappa * kt * a * f
        partials["K_muT", "alpha_star"] = kappa * kt * s * f
        partials["K_muT", "incidence"] = -kappa * kt * s * f
        # f = n / d with d = y1 (c0 + c1) + n: df = (dn d - n dd) / d^2, dd = d(y1 (c0+c1)) + dn
        dn = {"c0": 0.0, "c1": y2 - y1, "c2": y2 - y1, "y1": -(c1 + c2), "y2": c1 + c2}
        dm = {"c0": y1, "c1": y1, "c2": 0.0, "y1": c0 + c1, "y2": 0.0}
        df = {k: (dn[k] * d - n * (dm[k] + dn[k])) / d**2 for k in dn}
        g = kappa * kt * s * a
        partials["K_muT", "chord"] = g * np.array([[df["c0"], df["c1"], df["c2"]]])
        partials["K_muT", "y_le"] = g * np.array([[0.0, df["y1"], df["y2"]]])
