"""AVL isolated from the machine: OptVL's ``/tmp/optvl.libs`` never matters, and stays as it was.

OptVL's own loader (``optvl.MExt``) makes one machine-wide link ``/tmp/optvl.libs`` to the
first environment's libraries and leaves a copy of libavl per solver in the temp folder;
:mod:`daimyo_mdao.components.aero.optvl_isolation` loads every solver's private copy of this
environment's library instead. The CLI tests run in a private mount namespace (``unshare``
with a tmpfs over /tmp), so the machine's /tmp is never touched.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

import daimyo_mdao.components.aero.comp as aero_comp
import daimyo_mdao.components.aero.optvl_isolation as isolation
from daimyo_mdao.cli import main
from daimyo_mdao.components.aero.airfoil import load_airfoil
from daimyo_mdao.components.aero.analysis import AVLEnvironmentFailure, call_avl, default_worker
from daimyo_mdao.components.aero.avl_wing import AVLWing
from daimyo_mdao.components.aero.comp import AVLAeroComp
from daimyo_mdao.components.aero.errors import AVLEnvironmentError
from daimyo_mdao.components.aero.options import AeroOptions
from daimyo_mdao.components.aero.wing import Paneling
from daimyo_mdao.components.design import DESIGN_VARIABLE_NAMES, DESIGN_VARIABLES, preset_design
from daimyo_mdao.components.geometry.comp import GeometryMassComp
from daimyo_mdao.workers import PersistentWorker

LIBS = isolation.optvl_paths().libs_dir
LIB_NAMES = sorted(os.listdir(LIBS))
_DAIMYO = Path(sys.executable).with_name("daimyo")
DAIMYO = [str(_DAIMYO)] if _DAIMYO.exists() else [sys.executable, "-m", "daimyo_mdao.cli"]
# the CLI the issue names, with the cheapest DoE it accepts (start-up dominates anyway)
AERO = [*DAIMYO, "aero", "--design", "baseline", "--json", "--n-doe", "10", "--validation", "0"]
GEOMETRY_TO_AERO = ("x_le", "y_le", "z_le", "chord", "twist", "S", "b", "c", "x_cog", "z_cog",
                    "ldelta_x", "ldelta_y")

# Runs inside the namespace: make /tmp/optvl.libs's state, run the commands at once,
# report what they printed and what /tmp holds before and after, as one JSON object.
_DRIVER = r"""
import json, os, shutil, subprocess, sys
from pathlib import Path

spec = json.loads(sys.argv[1])
TMP, LINK = Path("/tmp"), Path("/tmp/optvl.libs")

def describe(p):
    if os.path.islink(p):
        return {"kind": "link", "target": os.readlink(p)}
    if os.path.isfile(p):
        return {"kind": "file", "data": p.read_bytes().hex()}
    if os.path.isdir(p):
        return {"kind": "dir", "entries": sorted(os.listdir(p))}
    return {"kind": "absent"}

def tree():
    out = []
    for root, dirs, files in os.walk(TMP):
        out += [os.path.join(root, n) for n in dirs + files]
    return out

state, names = spec["state"], spec["names"]
if state == "dangling":
    os.symlink("/gone-env/lib/python3.11/site-packages/optvl.libs", LINK)
elif state == "other-env":
    other = TMP / "other-env" / "site-packages" / "optvl.libs"
    other.mkdir(parents=True)
    for n in names:  # named like the real libraries, but not loadable
        (other / n).write_bytes(b"not a shared library\n" * 64)
    os.symlink(other, LINK)
elif state == "empty":
    (TMP / "empty-libs").mkdir()
    os.symlink(TMP / "empty-libs", LINK)
elif state == "file":
    LINK.write_text("a plain file\n")
elif state == "link":
    os.symlink(spec["target"], LINK)
elif state != "absent":
    raise SystemExit(f"unknown state {state}")
for src, dst in spec.get("copies", []):
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"), symlinks=True)

before, before_tree = describe(LINK), set(tree())
procs = [subprocess.Popen(cmd, env={**os.environ, **extra}, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE) for cmd, extra in spec["commands"]]
results = []
for p in procs:
    out, err = p.communicate(timeout=spec["timeout"])
    results.append({"rc": p.returncode, "stdout": out.decode(), "stderr": err.decode()})
print(json.dumps({"before": before, "after": describe(LINK), "results": results,
                  "new": sorted(set(tree()) - before_tree),
                  "libavl": sorted(p for p in tree() if os.path.basename(p).startswith("libavl")
                                   and p not in before_tree)}))
"""

# Runs inside the namespace: which optvl and which of its libraries a solver really loaded.
_PROBE = r"""
import json, optvl
from daimyo_mdao.components.aero.avl_wing import AVLWing
from daimyo_mdao.components.aero.wing import Paneling
from daimyo_mdao.components.aero.airfoil import load_airfoil
from daimyo_mdao.components.aero.optvl_isolation import mapped_paths
wing = AVLWing(Paneling(), load_airfoil())
print(json.dumps({"optvl": optvl.__file__, "mapped": mapped_paths(),
                  "nvor": int(wing._solver.avl.CASE_I.NVOR)}))
"""


@pytest.fixture(scope="module")
def unshare():
    """The ``unshare`` command that gives a private mount namespace, or skip."""
    tool = shutil.which("unshare")
    if tool is None:
        pytest.skip("unshare (util-linux) is not installed")
    errors = []
    for flags in (["-m"], ["-rm"]):
        probe = [tool, *flags, "sh", "-c", "mount -t tmpfs tmpfs /tmp && touch /tmp/probe"]
        res = subprocess.run(probe, capture_output=True, text=True, timeout=60)
        if res.returncode == 0:
            return [tool, *flags]
        errors.append(f"unshare {' '.join(flags)}: {res.stderr.strip() or res.returncode}")
    pytest.skip("no private mount namespace with a tmpfs on /tmp: " + "; ".join(errors))


def _in_namespace(unshare, state, commands, copies=(), target=None, timeout=300.0):
    env = {k: v for k, v in os.environ.items() if k not in ("TMPDIR", "TEMP", "TMP")}
    env["OMP_NUM_THREADS"] = "1"
    spec = {"state": state, "names": LIB_NAMES, "commands": commands, "copies": list(copies),
            "target": target, "timeout": timeout}
    cmd = [*unshare, "sh", "-c", 'mount -t tmpfs tmpfs /tmp && exec "$0" "$@"',
           sys.executable, "-c", _DRIVER, json.dumps(spec)]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout + 60)
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout)


def _assert_aero_ok(result):
    assert result["rc"] == 0, result["stderr"][-3000:]
    data = json.loads(result["stdout"])
    assert data["K_L"] > 0 and np.isfinite(data["alpha_star"])
    assert "Traceback" not in result["stderr"]


# ------------------------------------------------------- /tmp/optvl.libs never matters
@pytest.mark.parametrize("state", ["absent", "dangling", "other-env", "empty", "file"])
def test_aero_cli_runs_whatever_tmp_optvl_libs_is_and_leaves_it_alone(unshare, state):
    report = _in_namespace(unshare, state, [[AERO, {}]])
    _assert_aero_ok(report["results"][0])
    assert report["after"] == report["before"]          # same link target, file or absence
    assert report["new"] == []                          # no tmp*/daimyo-optvl-* folder left
    assert report["libavl"] == []                       # no copy of libavl left


def test_two_environments_run_avl_at_the_same_time(unshare):
    # a second environment's OptVL (a copy of this one's, put first on the path), and a
    # /tmp/optvl.libs that points at it: each process must load its own libraries
    env2 = "/tmp/env2/site-packages"
    pkg = Path(isolation.optvl_paths().package_dir)
    other = {"PYTHONPATH": os.pathsep.join(
        [env2, *filter(None, [os.environ.get("PYTHONPATH")])])}
    probe = [sys.executable, "-c", _PROBE]
    report = _in_namespace(
        unshare, "link", [[AERO, {}], [AERO, other], [probe, {}], [probe, other]],
        copies=[(str(pkg), f"{env2}/optvl"), (str(LIBS), f"{env2}/optvl.libs")],
        target=f"{env2}/optvl.libs")
    aero1, aero2, probe1, probe2 = report["results"]
    _assert_aero_ok(aero1)
    _assert_aero_ok(aero2)
    assert report["after"] == report["before"] == {"kind": "link",
                                                   "target": f"{env2}/optvl.libs"}
    assert report["new"] == [] and report["libavl"] == []
    for res, optvl_dir, libs in ((probe1, pkg, LIBS),
                                 (probe2, Path(f"{env2}/optvl"), Path(f"{env2}/optvl.libs"))):
        assert res["rc"] == 0, res["stderr"][-3000:]
        data = json.loads(res["stdout"].strip().splitlines()[-1])
        assert Path(data["optvl"]).parent == optvl_dir
        ours = [p for p in data["mapped"] if os.path.basename(p) in LIB_NAMES]
        assert any(os.path.basename(p).startswith("libgfortran") for p in ours)
        assert {Path(p).parent for p in ours} == {libs}
        assert data["nvor"] > 0


# ------------------------------------------------------------------ in-process checks
def test_solver_maps_this_environments_libgfortran():
    import optvl

    wing = AVLWing(Paneling(), load_airfoil())
    assert int(wing._solver.avl.CASE_I.NVOR) > 0
    libs = (Path(optvl.__file__).resolve().parent.parent / "optvl.libs").resolve()
    gfortran = [p for p in isolation.mapped_paths()
                if os.path.basename(p).startswith("libgfortran") and os.path.basename(p)
                in os.listdir(libs)]
    assert gfortran and all(Path(os.path.realpath(p)).parent == libs for p in gfortran)
    assert any(p.startswith("libgfortran") for p in
               map(os.path.basename, isolation.check_loaded_libraries(libs)))


def test_solvers_are_independent_and_leave_nothing_in_the_temp_folder(tmp_path, monkeypatch):
    # a private temp folder (also: OptVL's own loader cannot run with TMPDIR outside /tmp)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    fine, coarse = Paneling(), Paneling(n_chord=4, n_span_inner=4, n_span_outer=6)
    wings, errors = {}, []

    def build(key, paneling):
        try:
            wings[key] = AVLWing(paneling, load_airfoil())
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=build, args=a) for a in (("fine", fine),
                                                                 ("coarse", coarse))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert list(tmp_path.iterdir()) == []               # removed while the solvers live
    a, b = wings["fine"]._solver.avl, wings["coarse"]._solver.avl
    assert a is not b and a.__file__ != b.__file__
    assert not os.path.exists(a.__file__)               # the mapped copy is already gone
    assert int(a.CASE_I.NVOR) == fine.n_vortices != int(b.CASE_I.NVOR) == coarse.n_vortices
    assert "MExt" in repr(__import__("optvl").optvl_class.MExt)  # OptVL's loader is back


def test_copy_is_gone_while_the_solver_lives_and_tmpdir_outside_tmp_works(tmp_path):
    # OptVL's own loader needs <temp dir>/optvl.libs, i.e. the temp dir to be /tmp; and
    # the worker may be killed (timeouts): nothing may be left in its temp folder then
    tmp = tmp_path / "private-tmp"
    tmp.mkdir()
    code = _PROBE + textwrap.dedent("""
        import os, signal, sys, tempfile
        print(json.dumps({"during": os.listdir(tempfile.gettempdir())}), flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    env = {**os.environ, "TMPDIR": str(tmp), "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=120)
    assert res.returncode == -signal.SIGKILL, res.stderr[-3000:]
    lines = [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]
    data, during = lines[-2], lines[-1]["during"]
    ours = [p for p in data["mapped"] if os.path.basename(p) in LIB_NAMES]
    assert ours and {Path(p).parent for p in ours} == {LIBS}
    assert during == [] and list(tmp.iterdir()) == []


# ------------------------------------------------------------ failures of the environment
def break_optvl_libs_lookup() -> None:
    """Worker entry: from now on, this worker finds no optvl.libs next to optvl."""
    isolation.LIBS_DIR_NAME = "optvl.libs-missing-for-test"


def raise_os_error() -> None:
    """Worker entry: fail as OptVL's MExt did on a dangling /tmp/optvl.libs."""
    raise FileExistsError(17, "File exists", "/x/optvl.libs", None, "/tmp/optvl.libs")


def _broken_default_worker(timeout):
    worker = default_worker(timeout)
    worker.close()                      # a fresh worker: no solver built yet
    worker.call(break_optvl_libs_lookup)
    return worker


def test_cli_missing_libs_is_one_error_line_and_exit_2(monkeypatch, capfd):
    monkeypatch.setattr(isolation, "LIBS_DIR_NAME", "optvl.libs-missing-for-test")
    assert main(["aero", "--design", "baseline", "--json"]) == 2
    out, err = capfd.readouterr()
    assert out == ""
    assert len(err.splitlines()) == 1 and err.startswith("error: ")
    assert "optvl.libs-missing-for-test" in err and "is missing" in err


def test_cli_environment_failure_in_the_worker_exits_2(capfd):
    worker = _broken_default_worker(AeroOptions().timeout)
    try:
        status = main(AERO[len(DAIMYO):])
    finally:
        worker.close()
    out, err = capfd.readouterr()
    assert status == 2 and out == ""
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and err.splitlines()[-1] == errors[0]
    assert "cannot run in this environment" in errors[0] and "is missing" in errors[0]
    assert "Traceback" not in err


def test_component_records_environment_failure_as_failed_design():
    timeout = 61.25                      # its own default worker
    worker = _broken_default_worker(timeout)
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("geometry", GeometryMassComp(),
                             promotes_inputs=list(DESIGN_VARIABLE_NAMES))
    prob.model.add_subsystem("aero", AVLAeroComp(
        aero_options=AeroOptions(n_doe=10, n_validation=0, timeout=timeout)))
    for n in GEOMETRY_TO_AERO:
        prob.model.connect(f"geometry.{n}", f"aero.{n}")
    prob.model.connect("f_con", "aero.f_con")
    prob.setup()
    for n, v in preset_design("baseline").items():
        prob.set_val(n, v, units=DESIGN_VARIABLES[n].units)
    try:
        with pytest.raises(om.AnalysisError) as info:
            prob.run_model()
    finally:
        worker.close()
    assert isinstance(info.value, AVLEnvironmentFailure)
    msg = info.value.args[0]
    assert isinstance(msg, str) and "Error calling compute()" in msg
    assert "cannot run in this environment" in msg and "optvl.libs-missing-for-test" in msg


def test_os_errors_never_reach_openmdao_with_an_errno_first(monkeypatch):
    with PersistentWorker(timeout=30.0, name="test-oserror") as worker:
        with pytest.raises(om.AnalysisError, match="FileExistsError"):
            call_avl(worker, raise_os_error)

    def analyse_wing(*args, **kwargs):
        raise_os_error()

    monkeypatch.setattr(aero_comp, "analyse_wing", analyse_wing)
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("aero", AVLAeroComp())
    prob.setup()
    # OpenMDAO prepends its msginfo to args[0]: an errno there was a TypeError
    with pytest.raises(om.AnalysisError, match="Error calling compute.*FileExistsError"):
        prob.run_model()


def test_missing_library_folder_and_changed_internals_are_named(tmp_path, monkeypatch):
    (tmp_path / "optvl").mkdir()
    with pytest.raises(AVLEnvironmentError, match="optvl.libs is missing"):
        isolation.optvl_paths(tmp_path / "optvl")
    from optvl import optvl_class

    monkeypatch.setattr(optvl_class, "MExt", object())
    with pytest.raises(AVLEnvironmentError, match="internals changed"):
        AVLWing(Paneling(), load_airfoil())
