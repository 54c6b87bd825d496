"""An aero block whose n-th design fails inside the AVL worker (fault-isolation tests).

Not library code. :class:`FaultyAVLAeroComp` is :class:`AVLAeroComp` with one more
option, ``fault_injection``: comma-separated ``kind:n`` items, e.g.
``"hang:2,crash:4"``, meaning that the ``n``-th design (1-based, counted by the
component's ``n_calls``) fails *inside* the worker process in the given way
(``hang``: blocks until the timeout kills the worker; ``crash``: ``os.abort``;
``exit``: ``os._exit(0)``, as a Fortran ``STOP``; ``segfault``). For that design
the component runs with ``AeroOptions.avl_entry_point`` set to the failing entry
point of :mod:`avl_faults`; every other design runs exactly as in
:class:`AVLAeroComp`.
"""

from __future__ import annotations

from dataclasses import replace

from avl_faults import fault_entry_point, fault_for_call, parse_faults

from daimyo_mdao.components.aero.comp import AVLAeroComp


def _check_spec(name, value):
    if value is not None:
        parse_faults(value)


class FaultyAVLAeroComp(AVLAeroComp):
    """:class:`AVLAeroComp` that fails inside the worker at the designs named by a spec."""

    def initialize(self):
        """Declare the options (the aero block's and ``fault_injection``)."""
        super().initialize()
        self.options.declare("fault_injection", default=None, allow_none=True, types=str,
                             check_valid=_check_spec,
                             desc="kind:n[,kind:n...]: the n-th design fails as kind")

    def compute(self, inputs, outputs):
        """Analyse the design; the scheduled ones through a failing entry point."""
        kind = fault_for_call(self.options["fault_injection"], self.n_calls + 1)
        if kind is None:
            super().compute(inputs, outputs)
            return
        clean = self.options["aero_options"]
        self.options["aero_options"] = replace(clean, avl_entry_point=fault_entry_point(kind))
        try:
            super().compute(inputs, outputs)
        finally:
            self.options["aero_options"] = clean
