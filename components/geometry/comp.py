"""The geometry and mass block as an OpenMDAO component (CasADi values and exact partials)."""

from __future__ import annotations

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, DESIGN_VARIABLES, validate_design
from daimyo_mdao.components.geometry.mass import (
    _SCALAR_META,
    _SECTION_META,
    MASS_MODELS,
    PAPER_MASS,
    SCALAR_OUTPUTS,
    SECTION_OUTPUTS,
    MassParameters,
    _casadi_function,
    _unpack,
    inertia_tensor,
)
from daimyo_mdao.errors import BadInputError


class GeometryMassComp(om.ExplicitComponent):
    """Geometry and mass block: the 12 design variables to planform, mass and inertia.

    A design that breaks a rule of :func:`validate_design` raises
    :class:`om.AnalysisError` naming the variable and the rule before any
    output is written.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare(
            "mass_model", default="physical", values=MASS_MODELS,
            desc="Inertia convention: the paper's printed one or a physically complete one",
        )
        self.options.declare(
            "check_bounds", default=True, types=bool,
            desc="Refuse designs outside the bounds (geometric rules always apply)",
        )
        self.options.declare("mass_parameters", default=PAPER_MASS, types=MassParameters,
                             desc="Foam density, section area ratio and fixed masses")
        self.options.declare("variables", default=None, types=(dict, type(None)),
                             allow_none=True, recordable=False,
                             desc="Design-variable specifications and bounds (None: the "
                                  "paper's)")

    def setup(self):
        """Declare inputs and outputs."""
        specs = self.options["variables"] or DESIGN_VARIABLES
        for n in DESIGN_VARIABLE_NAMES:
            spec = specs[n]
            if spec.units == "deg":
                val = np.deg2rad(0.5 * (spec.lower + spec.upper))
                self.add_input(n, val=val, units="rad", desc=spec.desc)
            else:
                self.add_input(n, val=0.5 * (spec.lower + spec.upper), units=spec.units,
                               desc=spec.desc)
        for n in SCALAR_OUTPUTS:
            units, desc = _SCALAR_META[n]
            self.add_output(n, val=0.0, units=units, desc=desc)
        for n in SECTION_OUTPUTS:
            units, desc = _SECTION_META[n]
            self.add_output(n, val=np.zeros(3), units=units, desc=desc)
        self.add_output("inertia", val=np.zeros((3, 3)), units="kg*m**2",
                        desc="Inertia tensor about the cog, body axes")

    def setup_partials(self):
        """Declare the partials (dense, exact from CasADi)."""
        self.declare_partials("*", list(DESIGN_VARIABLE_NAMES))
        self._fun = _casadi_function(self.options["mass_model"], self.options["mass_parameters"])

    def _design(self, inputs) -> np.ndarray:
        return np.array([float(inputs[n][0]) for n in DESIGN_VARIABLE_NAMES])

    def compute(self, inputs, outputs):
        """Evaluate the geometry and mass of the current design."""
        vec = self._design(inputs)
        as_deg = {n: vec[i] for i, n in enumerate(DESIGN_VARIABLE_NAMES)}
        for n in ("gamma_fus", "gamma_tip"):
            as_deg[n] = float(np.rad2deg(as_deg[n]))
        try:
            validate_design(as_deg, check_bounds=self.options["check_bounds"],
                            variables=self.options["variables"])
        except BadInputError as exc:
            raise om.AnalysisError(f"{self.pathname}: {exc}") from None
        flat, _ = self._fun(vec)
        res = _unpack(np.asarray(flat).ravel())
        for n in SCALAR_OUTPUTS + SECTION_OUTPUTS:
            outputs[n] = res[n]
        outputs["inertia"] = inertia_tensor(res)

    def compute_partials(self, inputs, partials):
        """Exact partials from the CasADi Jacobian."""
        _, jac = self._fun(self._design(inputs))
        jac = np.asarray(jac)
        k = len(SCALAR_OUTPUTS)
        for i, n in enumerate(SCALAR_OUTPUTS):
            for j, dv in enumerate(DESIGN_VARIABLE_NAMES):
                partials[n, dv] = jac[i, j]
        for s, n in enumerate(SECTION_OUTPUTS):
            for j, dv in enumerate(DESIGN_VARIABLE_NAMES):
                partials[n, dv] = jac[k + 3 * s : k + 3 * s + 3, j]
        idx = {"I_xx": 0, "I_xy": 1, "I_xz": 2, "I_yz": 5, "I_yy": 4, "I_zz": 8}
        rows = {n: SCALAR_OUTPUTS.index(n) for n in idx}
        for j, dv in enumerate(DESIGN_VARIABLE_NAMES):
            col = np.zeros(9)
            for n, flat_i in idx.items():
                col[flat_i] = jac[rows[n], j]
            col[3], col[6], col[7] = col[1], col[2], col[5]
            partials["inertia", dv] = col
