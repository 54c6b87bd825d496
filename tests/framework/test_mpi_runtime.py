"""The MPI runtime: the venv's launcher, and serial runs that survive a missing MPI library."""

import json
import os
import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest

from daimyo_mdao import mpi_runtime

needs_mpi4py = pytest.mark.skipif(find_spec("mpi4py") is None,
                                  reason="mpi4py not installed (make test installs it)")

#: mpi4py 4 reads this variable to find libmpi: a path that does not exist is exactly the
#: state of a machine with mpi4py installed and no MPI library.
NO_LIBMPI = {"MPI4PY_LIBMPI": "/nonexistent/libmpi.so.40"}


def _env(**extra):
    env = mpi_runtime.launcher_env()
    env.update(extra)
    return env


@needs_mpi4py
def test_the_missing_library_really_breaks_a_plain_openmdao_problem():
    # the state the guard exists for: OpenMDAO alone dies with mpi4py's RuntimeError
    code = "import openmdao.api as om; om.Problem()"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(**NO_LIBMPI), timeout=120)
    assert proc.returncode != 0
    assert "cannot load MPI library" in proc.stderr


@needs_mpi4py
def test_a_serial_problem_runs_serially_without_an_mpi_library():
    code = ("import daimyo_mdao, openmdao.api as om; p = om.Problem(); "
            "print(type(p.comm).__name__)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(**NO_LIBMPI), timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "FakeComm"
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "running serially" in lines[0], proc.stderr


@needs_mpi4py
def test_a_serial_command_says_so_in_one_line_and_keeps_its_json():
    daimyo = Path(sys.executable).with_name("daimyo")
    proc = subprocess.run([str(daimyo), "geometry", "--design", "baseline", "--json"],
                          capture_output=True, text=True, env=_env(**NO_LIBMPI), timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["m"] == pytest.approx(2.3779, abs=1e-3)
    assert sum("running serially" in ln for ln in proc.stderr.splitlines()) == 1


@needs_mpi4py
def test_with_the_library_nothing_is_printed_and_mpi_is_not_initialised():
    code = ("import sys, daimyo_mdao, daimyo_mdao.mpi_runtime as r; "
            "print(r.guard_serial_mpi(), 'mpi4py.MPI' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=_env(), timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["ok", "False"]
    assert proc.stderr == ""


def test_an_explicit_choice_or_a_launcher_is_left_alone(monkeypatch):
    monkeypatch.setattr(mpi_runtime, "_checked", None)
    monkeypatch.setenv("OPENMDAO_USE_MPI", "1")
    assert mpi_runtime.guard_serial_mpi() == "unchecked"
    assert os.environ["OPENMDAO_USE_MPI"] == "1"
    assert mpi_runtime.started_by_launcher({"OMPI_COMM_WORLD_SIZE": "2"})
    assert not mpi_runtime.started_by_launcher({"PATH": "/bin"})


@needs_mpi4py
def test_the_launcher_is_the_venvs_own():
    cmd = mpi_runtime.launcher_command(2)
    assert Path(cmd[0]).parent == Path(sys.executable).parent, cmd
    assert cmd[-2:] == ["-n", "2"]
    env = mpi_runtime.launcher_env({"OMPI_COMM_WORLD_RANK": "0", "OPENMDAO_USE_MPI": "0",
                                    "HOME": "/root"})
    assert "OMPI_COMM_WORLD_RANK" not in env and "OPENMDAO_USE_MPI" not in env
    assert env["HOME"] == "/root"
