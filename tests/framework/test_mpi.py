"""daimyo_mdao.mpi: one-process answers without MPI, and the real thing on 2 ranks."""

import json
import subprocess
import sys
from importlib.util import find_spec

import pytest

from daimyo_mdao import mpi
from daimyo_mdao.errors import BadInputError
from daimyo_mdao.mpi_runtime import launcher_command, launcher_env

RANK_SCRIPT = r'''
import json
import sys

from daimyo_mdao import mpi
from daimyo_mdao.errors import BadInputError

out = {"rank": mpi.world_rank(), "size": mpi.world_size(), "root": mpi.is_root(),
       "under_mpi": mpi.under_mpi()}
calls = []


def work(x):
    calls.append(x)
    return {"x": 2 * x, "rank": mpi.world_rank()}


out["on_root"] = mpi.on_root(work, 21)
out["calls"] = len(calls)


def bad():
    raise BadInputError("output folder holds another run")


try:
    mpi.on_root(bad)
except BadInputError as exc:
    out["error"] = str(exc)


class Unpicklable(Exception):
    def __reduce__(self):
        raise TypeError("cannot pickle")


def worse():
    raise Unpicklable("local only")


try:
    mpi.on_root(worse)
except Exception as exc:
    out["error2"] = type(exc).__name__
out["bcast"] = mpi.bcast(10 + mpi.world_rank())
out["setup_options"] = sorted(mpi.setup_options())
out["default_comm_size"] = mpi.default_comm().size
out["self_comm_size"] = mpi.self_comm().size
mpi.barrier()
with open(f"{sys.argv[1]}.{mpi.world_rank()}", "w") as fh:
    json.dump(out, fh)
'''


def test_without_mpi_every_helper_gives_the_one_process_answer():
    assert mpi.world_comm() is None
    assert (mpi.world_rank(), mpi.world_size(), mpi.is_root(), mpi.under_mpi()) == (
        0, 1, True, False)
    obj = object()
    assert mpi.bcast(obj) is obj
    mpi.barrier()
    assert mpi.on_root(lambda a, b=0: a + b, 2, b=3) == 5
    with pytest.raises(BadInputError, match="another run"):
        mpi.on_root(lambda: (_ for _ in ()).throw(BadInputError("another run")))
    assert mpi.setup_options() == {}
    assert mpi.default_comm().size == 1 and mpi.self_comm().size == 1


def test_the_petsc_stand_in_refuses_to_become_a_vector():
    assert mpi.ReplicatedOnlyVector.distributed
    with pytest.raises(RuntimeError, match="petsc4py"):
        mpi.ReplicatedOnlyVector("nonlinear", "output", None)


@pytest.mark.mpi
def test_helpers_on_two_ranks(tmp_path):
    if find_spec("mpi4py") is None:
        pytest.skip("mpi4py not installed (pip install -e '.[mpi]'; make test installs it)")
    script = tmp_path / "ranks.py"
    script.write_text(RANK_SCRIPT)
    proc = subprocess.run([*launcher_command(2), sys.executable, str(script),
                           str(tmp_path / "out")], capture_output=True, text=True,
                          timeout=300, env=launcher_env(), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r0, r1 = (json.loads((tmp_path / f"out.{r}").read_text()) for r in (0, 1))
    assert (r0["rank"], r1["rank"], r0["size"], r0["root"], r1["root"]) == (0, 1, 2, True, False)
    assert r0["under_mpi"] and r1["under_mpi"]
    # the work ran once, on the root, and every rank got its result
    assert r0["on_root"] == r1["on_root"] == {"x": 42, "rank": 0}
    assert (r0["calls"], r1["calls"]) == (1, 0)
    # the root's bad input stops every rank the same way
    assert r0["error"] == r1["error"] == "output folder holds another run"
    assert (r0["error2"], r1["error2"]) == ("Unpicklable", "RootError")
    assert r0["bcast"] == r1["bcast"] == 10
    expected = [] if find_spec("petsc4py") else ["distributed_vector_class"]
    assert r0["setup_options"] == expected
    assert r0["default_comm_size"] == 2 and r0["self_comm_size"] == 1
