"""Shared fixtures of the problem tests: one recorded tiny run for every module that reads it."""

import pytest

from daimyo_mdao.problems.run import run_daimyo


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """Run folder of ``daimyo run --budget tiny --seed 0`` (minutes: made once per session).

    Tests may read it and redraw its plots; they must not change its records.
    """
    out = tmp_path_factory.mktemp("run") / "out"
    assert run_daimyo("tiny", out, seed=0) == 0
    return out
