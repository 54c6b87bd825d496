"""AVL worker entry points that fail inside the worker, for the fault-isolation tests.

Not library code. The aero block runs ``AeroOptions.avl_entry_point`` in its worker
process; the tests point that option at one of :func:`fault_entry_point`'s functions,
which put the geometry into AVL as the library's ``analyse_avl`` does and then fail
where a Fortran hang or ``STOP`` would (see :func:`inject_fault`).
:class:`faulty_aero.FaultyAVLAeroComp` picks the entry point per design (its
``fault_injection`` spec, e.g. ``"hang:2,crash:3"``).

The worker imports this module as ``avl_faults``: it starts with the parent's
``sys.path``, which holds this folder once a test has imported the module. The module
imports only what the worker needs (no OpenMDAO), so a fresh worker starts as fast as
with the library's entry point.
"""

from __future__ import annotations

import os
import time

import numpy as np

from daimyo_mdao.components.aero.airfoil import Airfoil, ProfileDrag
from daimyo_mdao.components.aero.avl_worker import AVLRequest, _wing
from daimyo_mdao.components.aero.wing import Paneling, WingGeometry
from daimyo_mdao.errors import BadInputError

#: Faults :func:`inject_fault` can simulate inside the worker.
FAULT_KINDS: tuple[str, ...] = ("hang", "crash", "exit", "segfault")


def inject_fault(kind: str | None) -> None:
    """Simulate a native-code failure inside the AVL worker.

    ``hang``: block forever (as AVL does on a degenerate panel); ``crash``:
    ``os.abort()`` (SIGABRT, as a failed native assertion); ``exit``: ``os._exit(0)``
    (what a Fortran ``STOP`` does: the process ends with status 0 and no reply);
    ``segfault``: read address 0 (SIGSEGV). None: nothing.
    """
    if kind is None:
        return
    if kind == "hang":
        while True:
            time.sleep(3600.0)
    if kind == "crash":
        os.abort()
    if kind == "exit":
        os._exit(0)
    if kind == "segfault":
        import ctypes

        ctypes.string_at(0)
    raise ValueError(f"unknown fault kind {kind!r}; choose one of {', '.join(FAULT_KINDS)}")


def _fail_in_avl(request: AVLRequest, kind: str) -> dict:
    """The start of ``analyse_avl`` (the geometry into AVL), then the fault."""
    wing = _wing(request.paneling, request.airfoil)
    wing.set_geometry(request.geometry, request.drag)
    inject_fault(kind)
    raise AssertionError("unreachable")  # pragma: no cover


def analyse_avl_hang(request: AVLRequest) -> dict:
    """Worker entry point: AVL hangs on this design."""
    return _fail_in_avl(request, "hang")


def analyse_avl_crash(request: AVLRequest) -> dict:
    """Worker entry point: the worker aborts on this design."""
    return _fail_in_avl(request, "crash")


def analyse_avl_exit(request: AVLRequest) -> dict:
    """Worker entry point: the worker exits with status 0 (a Fortran STOP)."""
    return _fail_in_avl(request, "exit")


def analyse_avl_segfault(request: AVLRequest) -> dict:
    """Worker entry point: the worker segfaults on this design."""
    return _fail_in_avl(request, "segfault")


def fault_entry_point(kind: str) -> str:
    """``AeroOptions.avl_entry_point`` of the worker entry point failing as ``kind``."""
    if kind not in FAULT_KINDS:
        raise ValueError(f"unknown fault kind {kind!r}; choose one of {', '.join(FAULT_KINDS)}")
    return f"{__name__}:analyse_avl_{kind}"


def parse_faults(spec: str) -> dict[int, str]:
    """Parse a ``fault_injection`` spec ``"kind:n[,kind:n...]"`` into ``{n: kind}``.

    The ``n``-th AVL call (1-based) fails in the given way (a kind of
    :data:`FAULT_KINDS`).
    """
    faults: dict[int, str] = {}
    if not isinstance(spec, str) or not spec.strip():
        raise BadInputError(f"fault_injection must be a 'kind:n' string, got {spec!r}")
    for item in spec.split(","):
        kind, sep, num = item.strip().partition(":")
        if not sep or kind not in FAULT_KINDS or not num.strip().isdigit() or int(num) < 1:
            raise BadInputError(
                f"fault_injection item {item.strip()!r} must be kind:n with kind one of "
                f"{', '.join(FAULT_KINDS)} and n >= 1"
            )
        faults[int(num)] = kind
    return faults


def fault_for_call(spec: str | None, call_index: int) -> str | None:
    """Fault kind of the ``call_index``-th AVL call under ``spec`` (None: no fault)."""
    if spec is None:
        return None
    return parse_faults(spec).get(int(call_index))


def unchecked_run_avl(geometry: WingGeometry, paneling: Paneling, airfoil: Airfoil) -> np.ndarray:
    """Worker entry point: push geometry into AVL *without* validation and run.

    A NaN chord or a zero-width panel makes AVL hang inside Fortran; the test
    suite uses this to check that the worker's timeout turns such a hang into
    an error while the next design still evaluates.
    """
    wing = _wing(paneling, airfoil)
    wing.set_geometry(geometry, ProfileDrag(), validate=False)
    return wing.run_avl(2.0)
