"""What a run ran on: interpreter, processor, library versions and the code's commit.

A recorded run is reproducible bit for bit only on the same code and the same
numerical libraries: NumPy's and Numba's exponentials, SMT's and scikit-learn's
fits and the BLAS behind them decide the last digits of every flight, and the
inner BO of the control tuning turns last digits into other gain candidates. So
``summary.json`` records :func:`environment` beside its results, and whoever
repeats a run can see at once whether a difference can come from the machine.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["PACKAGES", "environment"]

#: The distributions whose versions decide a run's numbers (or its recorder files).
PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "smt", "scikit-learn", "openmdao",
            "casadi", "optvl", "mpi4py", "threadpoolctl")

#: Processor features that change which exponential NumPy and Numba run.
_SIMD = ("avx2", "fma", "avx512f")


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _cpu() -> tuple[str, list[str]]:
    """Processor model and its SIMD features (from ``/proc/cpuinfo`` where there is one)."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return model, []
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and value.strip():
            model = value.strip()
        elif key == "flags":
            flags = set(value.split())
            break
    return model, [f for f in _SIMD if f in flags]


def _commit() -> dict[str, Any]:
    """Return the source tree's git commit and whether tracked files differ (None: no git)."""
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return {"commit": None, "modified": None}
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], check=True,
                              capture_output=True, text=True, timeout=10).stdout.strip()
        status = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                 "--untracked-files=no"], check=True, capture_output=True,
                                text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "modified": None}
    return {"commit": head or None, "modified": bool(status.strip())}


def environment(processes: int | None = None) -> dict[str, Any]:
    """Return what this process runs on, for a run's ``summary.json``.

    Parameters
    ----------
    processes : int, optional
        MPI processes of the run (None: not recorded).

    Returns
    -------
    dict
        ``python``, ``platform``, ``cpu``, ``simd`` (of ``avx2 fma avx512f``),
        ``cpu_count`` (the cores this process may use), ``processes``,
        ``packages`` (version per distribution of :data:`PACKAGES`, None where not
        installed) and ``daimyo_mdao`` (``version``, ``commit``: the source tree's git
        commit where it is a git checkout, ``modified``: whether tracked files differ
        from it).
    """
    from daimyo_mdao import __version__

    model, simd = _cpu()
    cores = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
             else os.cpu_count())
    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": model,
        "simd": simd,
        "cpu_count": cores,
        "processes": processes,
        "packages": {name: _version(name) for name in PACKAGES},
        "daimyo_mdao": {"version": __version__, **_commit()},
    }
