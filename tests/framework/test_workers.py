"""Persistent worker: results, exceptions, timeouts, crashes and restarts."""

import os
import time

import numpy as np
import pytest

from daimyo_mdao.workers import (
    PersistentWorker,
    WorkerCrashed,
    WorkerTimeout,
    function_path,
)

# --- functions run in the child (module level, so the child can import them) ---
_STATE = {"calls": 0}


def add(a, b=0.0):
    return a + b


def count_calls():
    """Per-process state survives between calls."""
    _STATE["calls"] += 1
    return _STATE["calls"], os.getpid()


def big_array(n):
    return np.arange(n, dtype=float)


def raise_value_error(msg):
    raise ValueError(msg)


def hang(seconds):
    time.sleep(seconds)
    return "woke"


def hard_exit(code):
    os._exit(code)


def chatter():
    """Print on stdout from Python and at the file-descriptor level, as Fortran would."""
    print("python noise on stdout", flush=True)
    os.write(1, b"fortran noise on fd 1\n")
    return "quiet"


@pytest.fixture(scope="module")
def worker():
    w = PersistentWorker(timeout=20.0, start_timeout=60.0, name="test-worker")
    yield w
    w.close()


def test_result_and_state_persist(worker):
    assert worker.call(add, 2.0, b=3.5) == 5.5
    n1, pid1 = worker.call(count_calls)
    n2, pid2 = worker.call(count_calls)
    assert pid1 == pid2 == worker.pid != os.getpid()
    assert n2 == n1 + 1


def test_large_result_round_trip(worker):
    out = worker.call(big_array, 300_000)  # 2.4 MB through the pipe
    np.testing.assert_array_equal(out, np.arange(300_000, dtype=float))


def test_exception_is_reraised_and_worker_survives(worker):
    pid = worker.call(count_calls)[1]
    with pytest.raises(ValueError, match="bad input 42") as info:
        worker.call(raise_value_error, "bad input 42")
    assert any("raised in test-worker" in n for n in getattr(info.value, "__notes__", []))
    assert worker.call(count_calls)[1] == pid


def test_child_stdout_never_reaches_parent(worker, capfd):
    assert worker.call(chatter) == "quiet"
    out, _ = capfd.readouterr()
    assert "noise" not in out


def test_timeout_kills_and_next_call_restarts():
    w = PersistentWorker(timeout=1.0, start_timeout=60.0, name="hang-worker")
    try:
        pid = w.call(count_calls)[1]
        t0 = time.monotonic()
        with pytest.raises(WorkerTimeout, match="did not answer within 1 s"):
            w.call(hang, 30.0)
        assert time.monotonic() - t0 < 5.0
        assert w.pid is None
        n, pid2 = w.call(count_calls)
        assert pid2 != pid and n == 1  # fresh process, fresh state
        assert w.call(hang, 0.01, timeout=5.0) == "woke"
        assert w.n_restarts == 1
    finally:
        w.close()


def test_crash_is_reported_and_next_call_restarts(worker):
    pid = worker.call(count_calls)[1]
    with pytest.raises(WorkerCrashed, match="exit code 3"):
        worker.call(hard_exit, 3)
    assert worker.call(add, 1.0) == 1.0
    assert worker.pid != pid


def test_close_ends_the_child():
    w = PersistentWorker(timeout=10.0, name="closing")
    pid = w.call(count_calls)[1]
    w.close()
    assert w.pid is None
    with pytest.raises(ProcessLookupError):
        for _ in range(50):  # the child has been reaped; its pid is gone
            os.kill(pid, 0)
            time.sleep(0.05)


def test_function_path_rejects_what_the_child_cannot_import():
    assert function_path(add).endswith(":add")
    assert function_path("pkg.mod:fn") == "pkg.mod:fn"
    with pytest.raises(ValueError, match="module-level"):
        function_path(lambda x: x)
    with pytest.raises(ValueError):
        function_path("no_colon")
    with pytest.raises(ValueError):
        PersistentWorker(timeout=0.0)
