"""The aero block as an OpenMDAO component (:class:`AVLAeroComp`) and its surrogate outputs."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.aero.analysis import (
    SCALAR_META,
    SCALAR_OUTPUTS,
    AeroResult,
    analyse_wing,
)
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.aero.surrogates import (
    AeroSurrogates,
    surrogate_array_shapes,
)
from daimyo_mdao.components.aero.wing import WingGeometry


class AVLAeroComp(om.ExplicitComponent):
    """VLM aero block: geometry-block outputs to phi-theory K's and HF surrogates.

    Inputs are the geometry block's section arrays, references and cog plus
    ``f_con``; outputs are :data:`SCALAR_OUTPUTS` and the surrogate arrays
    ``surr_<name>`` of fixed shape (:func:`surrogate_array_shapes`). A design
    that AVL cannot analyse raises ``om.AnalysisError`` (never stale outputs).
    Derivatives are not provided: the block feeds the gradient-free outer BO
    and constant inputs of the inner problems.

    Attributes
    ----------
    n_calls : int
        Designs this component has analysed (counted before the analysis, so a
        design that fails counts too).
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.n_calls = 0
        #: The last design's full result (details such as the static margin), or None.
        self.last_result: AeroResult | None = None

    def initialize(self):
        """Declare options."""
        self.options.declare("aero_options", default=AeroOptions(), types=AeroOptions,
                             desc="Settings of the aero block")

    def setup(self):
        """Declare inputs and outputs."""
        opts: AeroOptions = self.options["aero_options"]
        base = WingGeometry.rectangular(1.0, 0.3)
        for n, units, desc in (
            ("x_le", "m", "Leading-edge x of the symmetry, fuselage and tip sections"),
            ("y_le", "m", "Spanwise station of the three sections"),
            ("z_le", "m", "Leading-edge z of the three sections"),
            ("chord", "m", "Chord of the three sections"),
            ("twist", "rad", "Twist of the three sections"),
        ):
            self.add_input(n, val=getattr(base, n), units=units, desc=desc)
        self.add_input("f_con", val=0.625, desc="Elevon hinge position over the chord")
        self.add_input("S", val=base.S, units="m**2", desc="Reference area")
        self.add_input("b", val=base.b, units="m", desc="Reference span")
        self.add_input("c", val=base.c, units="m", desc="Reference chord S / b")
        self.add_input("x_cog", val=base.x_cog, units="m", desc="Centre of gravity x")
        self.add_input("z_cog", val=0.0, units="m", desc="Centre of gravity z")
        self.add_input("ldelta_x", val=-0.275, units="m", desc="Elevon lever arm in x")
        self.add_input("ldelta_y", val=0.35, units="m", desc="Elevon lever arm in y")
        for n in SCALAR_OUTPUTS:
            units, desc = SCALAR_META[n]
            self.add_output(n, val=0.0, units=units, desc=desc)
        self.add_output("CL_delta", val=0.0, units="1/rad",
                        desc="Lift per radian of symmetric elevon dCL/dsym at the operating "
                             "point (the prop wash's elevon lift)")
        for n, shape in surrogate_array_shapes(opts).items():
            self.add_output(f"surr_{n}", val=np.zeros(shape),
                            desc=f"HF surrogate array {n} (see AeroSurrogates.to_arrays)")

    def compute(self, inputs, outputs):
        """Run AVL, trim, fit and train for the current geometry."""
        opts: AeroOptions = self.options["aero_options"]
        wing = WingGeometry(
            x_le=inputs["x_le"].copy(), y_le=inputs["y_le"].copy(), z_le=inputs["z_le"].copy(),
            chord=inputs["chord"].copy(), twist=inputs["twist"].copy(),
            f_con=float(inputs["f_con"][0]), S=float(inputs["S"][0]), b=float(inputs["b"][0]),
            c=float(inputs["c"][0]), x_cog=float(inputs["x_cog"][0]),
            z_cog=float(inputs["z_cog"][0]),
        )
        self.n_calls += 1
        try:
            res = analyse_wing(wing, opts, (float(inputs["ldelta_x"][0]),
                                            float(inputs["ldelta_y"][0])))
        except Exception as exc:
            if not exc.args or isinstance(exc.args[0], str):
                raise
            # OpenMDAO prepends its msginfo to args[0]: a non-string one (an OSError's
            # errno) would end as "TypeError: can only concatenate str" instead
            raise om.AnalysisError(f"aero: {type(exc).__name__}: {exc}") from exc
        self.last_result = res
        for n, v in res.scalars().items():
            outputs[n] = v
        outputs["CL_delta"] = res.CL_delta
        for n, arr in res.surrogates.to_arrays().items():
            outputs[f"surr_{n}"] = arr


def surrogates_from_outputs(values: Mapping[str, Any], prefix: str = "surr_") -> AeroSurrogates:
    """Rebuild :class:`AeroSurrogates` from :class:`AVLAeroComp` outputs (e.g. ``prob``)."""
    names = ("x_train", "x_offset", "x_scale", "theta", "beta", "gamma", "y_offset", "y_scale",
             "is_linear", "lower", "upper", "refs", "validation_error")
    return AeroSurrogates.from_arrays({n: np.asarray(values[prefix + n]) for n in names})
