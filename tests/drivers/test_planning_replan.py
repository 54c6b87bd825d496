"""``benchmarks/planning.py``: a recorded iteration replanned reproduces the run's proposals.

The run is the MPI tests' Branin case (``bo_mpi_case.py``, serial, with failures), 6 Sobol
points and 3 iterations; replanning its last iteration from the recorder file, with the
run's seed, must give the recorded log acquisition to the last digits, and another seed
must not (the iteration's random stream is part of what is replayed).
"""

import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest

from daimyo_mdao.mpi_runtime import launcher_command, launcher_env

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks"))
import planning  # noqa: E402


@pytest.fixture(scope="module")
def branin_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("branin")
    proc = subprocess.run(
        [sys.executable, str(REPO / "tests" / "drivers" / "bo_mpi_case.py"),
         "--out", str(folder / "cases.sql"), "--result", str(folder / "result.json"),
         "--n-initial", "6", "--iterations", "3", "--sleep", "0", "--seed", "3"],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return folder


def test_replan_reproduces_the_recorded_iteration(branin_run):
    res = planning.replan(branin_run, 3, seed=3, repeat=1)
    assert res["same"], (res["log_acq"], res["recorded_log_acq"])
    assert res["n_records"] == 6 + 2
    parts = res["parts"]
    assert all(v > 0.0 for v in parts.values()), parts
    assert sum(parts.values()) <= res["seconds"] * 1.01


def test_another_random_stream_gives_another_plan(branin_run):
    assert not planning.replan(branin_run, 3, seed=4, repeat=1)["same"]


def test_the_initial_design_is_not_planned(branin_run):
    with pytest.raises(ValueError, match="iteration must be 1 or more"):
        planning.replan(branin_run, 0, seed=3)
    with pytest.raises(ValueError, match="no case of iteration 9"):
        planning.replan(branin_run, 9, seed=3)


@pytest.mark.mpi
def test_replan_on_two_ranks_gives_the_same_proposals(branin_run):
    # under mpiexec the other rank fits the failure classifier (daimyo_mdao/mpi_pool.py)
    if find_spec("mpi4py") is None:
        pytest.skip("mpi4py not installed (make test installs it)")
    cmd = launcher_command(2) + [sys.executable, str(REPO / "benchmarks" / "planning.py"),
                                 str(branin_run), "--iteration", "3", "--seed", "3",
                                 "--repeat", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env=launcher_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "2 MPI processes" in proc.stdout
    assert "the same" in proc.stdout and "DIFFERENT" not in proc.stdout
