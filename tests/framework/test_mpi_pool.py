"""The rank pool: the waiting ranks compute rank 0's tasks; results and errors as if local."""

import json
import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest

from daimyo_mdao.mpi_runtime import launcher_command, launcher_env

SCRIPT = Path(__file__).with_name("mpi_pool_case.py")


def _run(tmp_path, ranks):
    result = tmp_path / f"pool{ranks}"
    cmd = ([] if ranks == 1 else launcher_command(ranks)) + [
        sys.executable, str(SCRIPT), "--result", str(result)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120,
                          env=launcher_env(), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return [json.loads(Path(f"{result}.{r}").read_text()) for r in range(ranks)]


def test_serially_every_task_runs_here(tmp_path):
    (out,) = _run(tmp_path, 1)
    for plan in out:
        assert plan["pooled"] is False
        assert plan["ranks"] == [[10, 0], [11, 0], [12, 0]]
        assert plan["error"] is None


@pytest.mark.mpi
def test_two_ranks_share_the_tasks_and_errors_reach_rank_0(tmp_path):
    if find_spec("mpi4py") is None:
        pytest.skip("mpi4py not installed (make test installs it)")
    root, helper = _run(tmp_path, 2)
    assert root == helper                  # every rank receives rank 0's result
    for plan, tag in zip(root, ("first", "second")):
        assert plan["tag"] == tag and plan["pooled"] is True
        # the last task went to rank 1, the others ran on rank 0, results in order
        assert plan["ranks"] == [[10, 0], [11, 0], [12, 1]]
        assert plan["lambda"] == [[1, "here"], [2, "here"]]     # not picklable: rank 0
        assert plan["error"] == "task 2 failed on rank 1"
        assert plan["after_error"] == [[20, 0], [21, 1]]        # the pool still serves
