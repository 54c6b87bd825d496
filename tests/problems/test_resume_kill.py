"""Resume after a kill: ``daimyo run`` killed with SIGKILL mid-run, then ``--resume``.

Two runs of the real end-to-end problem with the same seed and a small
budget (the ``tiny`` budget's fields from a TOML file, two initial designs and
one BO iteration) start side by side: one runs uninterrupted, the other is
killed with SIGKILL (its whole process group: the run and its AVL worker, as
``kill -9`` of a job or the OOM killer of a container would) at a seeded random
evaluation count, a seeded random moment into the next evaluation, and then
restarted with ``--resume`` on the same folder. The test checks that

* no evaluation completed before the kill is lost (the resumed file holds
  each of them unchanged) and none is repeated (the resumed run evaluates
  only the missing ones, and every (iteration, index) appears once);
* the resumed run holds the same cases as the uninterrupted one: the same
  designs in the same order, the same success flags and objective values;
* ``summary.json`` lists the same Pareto set.
"""

import json
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.problems.run import read_cases

SEED = 0
#: ``Budget.tiny()`` with two initial designs: three evaluations of ~10 s each.
BUDGET_TOML = """\
name = "resume-test"
n_initial = 2
max_iterations = 1
n_samples = 2
tuning_initial = 2
tuning_iterations = 0
tuning_samples = 1
aero_doe = 60
trajectory_nodes = 41
"""
N_TOTAL = 3
_EVAL_LINE = re.compile(r"^\[DaimyoBO\] it (\d+) #(\d+): (ok|FAILED)", re.MULTILINE)


def _env():
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "RAYON_NUM_THREADS"):
        env[var] = "1"
    return env


def _start(budget, out, *extra, log):
    cmd = [sys.executable, "-m", "daimyo_mdao.cli", "run", "--budget", str(budget), "--out",
           str(out), "--seed", str(SEED), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, env=_env(),
                            cwd=out.parent, start_new_session=True)


def _count_cases(path) -> int:
    """Driver cases committed to a live recorder file (0 while it does not exist yet)."""
    if not path.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=0.5)
        try:
            return int(con.execute("SELECT COUNT(*) FROM driver_iterations").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def _snapshot(path, dest):
    """Copy a recorder file (and a journal left by the kill) and read its cases from the copy."""
    dest.mkdir()
    for suffix in ("", "-journal"):
        if os.path.exists(f"{path}{suffix}"):
            shutil.copyfile(f"{path}{suffix}", dest / f"cases.sql{suffix}")
    return _cases(dest / "cases.sql")


def _cases(path):
    """Per driver case: (iteration, index), unit-cube point, success, objectives, design."""
    reader = om.CaseReader(str(path))
    out = []
    for cid in reader.list_cases("driver", recurse=False, out_stream=None):
        case = reader.get_case(cid)
        info = json.loads(case.msg)["daimyo_bo"]
        out.append({"key": (info["iteration"], info["index"]), "u": info["u"],
                    "success": bool(case.success), "y": info["y"],
                    "complete": info.get("complete", True)})
    return out


def _run_until_killed(budget, out, log, kill_after, delay, *extra):
    """Start a run, SIGKILL it ``delay`` s after ``kill_after`` cases are recorded."""
    victim = _start(budget, out, *extra, log=log)
    try:
        deadline = time.monotonic() + 600.0
        # count 0: wait for the baseline first, so that the kill lands in the first design
        while (_count_cases(out / "cases.sql") < kill_after
               or not (out / "baseline.json").exists()):
            assert victim.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline, "the run did not reach the kill point"
            time.sleep(0.05)
        time.sleep(delay)
        assert victim.poll() is None, "the run ended before it could be killed"
        os.killpg(victim.pid, signal.SIGKILL)   # the run and its AVL worker
        victim.wait(30)
    finally:
        if victim.poll() is None:
            os.killpg(victim.pid, signal.SIGKILL)
            victim.wait(30)
    assert victim.returncode == -signal.SIGKILL
    assert not (out / "summary.json").exists()


def test_killed_run_resumes_without_losing_or_repeating_evaluations(tmp_path):
    # Seeded kill points: the first kill during evaluation k1 + 1 of the first run, the
    # second (when evaluations are left) during the resumed run, after it re-recorded the
    # history and evaluated up to k2; the last restart finishes the run.
    rng = np.random.default_rng(11)  # kills during designs 1 and 2
    budget = tmp_path / "budget.toml"
    budget.write_text(BUDGET_TOML)
    ref_dir, run_dir = tmp_path / "reference", tmp_path / "killed"

    logs = [tmp_path / "reference.log", tmp_path / "killed-1.log"]
    with open(logs[0], "w") as ref_log:
        ref = _start(budget, ref_dir, log=ref_log)
        completed: list[dict] = []      # cases completed before the latest kill
        kill_after = int(rng.integers(0, N_TOTAL - 1))
        attempt = 1
        while True:
            extra = ("--resume",) if attempt > 1 else ()
            with open(logs[-1], "w") as log:
                _run_until_killed(budget, run_dir, log, kill_after,
                                  float(rng.uniform(0.0, 3.0)), *extra)
            at_kill = _snapshot(run_dir / "cases.sql", tmp_path / f"at-kill-{attempt}")
            done = [c for c in at_kill if c["complete"]]
            if len(done) < len(completed):          # killed while it re-recorded the history
                assert done == completed[: len(done)]
                done = completed
            assert done[: len(completed)] == completed, "a completed evaluation was lost"
            completed = done
            if attempt == 2 or len(completed) >= N_TOTAL - 1:
                break
            kill_after = int(rng.integers(len(completed) + 1, N_TOTAL))
            attempt += 1
            logs.append(tmp_path / f"killed-{attempt}.log")
        assert len(completed) < N_TOTAL
        logs.append(tmp_path / "resumed.log")
        with open(logs[-1], "w") as log:
            resumed = _start(budget, run_dir, "--resume", log=log)
            assert resumed.wait(600) == 0, logs[-1].read_text()[-3000:]
        assert ref.wait(600) == 0, logs[0].read_text()[-3000:]

    # the last restart read every completed evaluation and evaluated only the others
    last = logs[-1].read_text()
    assert f"resume: {len(completed)} evaluations read" in last
    evaluated = [(int(i), int(j)) for i, j, _ in _EVAL_LINE.findall(last)]
    assert len(evaluated) == N_TOTAL - len(completed)
    assert not set(evaluated) & {c["key"] for c in completed}, "an evaluation was repeated"

    final, reference = _cases(run_dir / "cases.sql"), _cases(ref_dir / "cases.sql")
    assert len(final) == len(reference) == N_TOTAL
    assert len({c["key"] for c in final}) == N_TOTAL                   # none repeated
    assert final[: len(completed)] == completed                       # none lost or changed
    assert sum(c["success"] for c in reference) >= 1                  # a real Pareto set
    for got, want in zip(final, reference):
        assert got["key"] == want["key"]
        assert got["u"] == want["u"]                                  # same design, exactly
        assert got["success"] == want["success"]
        if want["success"]:
            np.testing.assert_allclose(got["y"], want["y"], rtol=1e-9)

    rows, ref_rows = read_cases(run_dir / "cases.sql"), read_cases(ref_dir / "cases.sql")
    assert [r["design"] for r in rows] == [r["design"] for r in ref_rows]
    s_run = json.loads((run_dir / "summary.json").read_text())
    s_ref = json.loads((ref_dir / "summary.json").read_text())
    assert s_run["n_evaluations"] == s_ref["n_evaluations"] == N_TOTAL
    assert s_run["n_failed"] == s_ref["n_failed"]
    assert s_ref["pareto"]
    assert [p["variables"] for p in s_run["pareto"]] == [p["variables"] for p in s_ref["pareto"]]
    for p, q in zip(s_run["pareto"], s_ref["pareto"]):
        assert p["mean"] == pytest.approx(q["mean"], rel=1e-9)
        assert p["variance"] == pytest.approx(q["variance"], rel=1e-9)
