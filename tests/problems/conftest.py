"""Shared fixtures of the problem tests: one recorded tiny run for every module that reads it."""

import warnings

import pytest

from daimyo_mdao.problems.run import run_daimyo


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """Run folder of ``daimyo run --budget tiny --seed 0`` (minutes: made once per session).

    Tests may read it and redraw its plots; they must not change its records. The
    warnings the run issued are written beside the folder, one per line, in
    ``warnings.txt``.
    """
    out = tmp_path_factory.mktemp("run") / "out"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert run_daimyo("tiny", out, seed=0) == 0
    (out.parent / "warnings.txt").write_text(
        "".join(f"{w.category.__name__}: {w.message}\n" for w in caught), encoding="utf-8")
    return out
