"""Resume after a kill at the worst moments: during a commit, or as a resumed run restarts.

A SIGKILL can land while SQLite commits a case (leaving a hot rollback journal
next to ``cases.sql``, which only together with the file is consistent) or just
after a resumed run's recorder deleted and recreated ``cases.sql`` (leaving it
empty while ``cases.resume-source.sql`` holds the history). Both runs must
still resume, with every completed case and without modifying the files.

The two recovery tests fail with the current ``daimyo_mdao/runfolder.py`` and
are marked xfail(strict) until the fix reported to the lead is applied
(remove the marks then).
"""

import hashlib
import subprocess
import sys

import openmdao.api as om
import pytest

from daimyo_mdao.errors import BadInputError
from daimyo_mdao.runfolder import (
    CASES_FILE,
    RESUME_SOURCE,
    check_case_file,
    prepare_run_folder,
)

META = {"problem": "p", "seed": 1, "budget": {"n": 3}}

_KILL_DURING_COMMIT = r"""
import os, sqlite3, sys
con = sqlite3.connect(sys.argv[1])
con.execute("PRAGMA cache_size=1")          # spill changed pages into the file before commit
con.execute("BEGIN")
con.execute("UPDATE driver_iterations SET msg = ?", ("x" * 3000,))
con.execute("CREATE TABLE spill(v BLOB)")
for _ in range(200):
    con.execute("INSERT INTO spill VALUES (?)", (os.urandom(2000),))
os._exit(0)                                  # killed before the commit
"""


def _record_cases(path, n=3):
    p = om.Problem(reports=False)
    p.model.add_subsystem("c", om.ExecComp("y = x**2"), promotes=["*"])
    p.model.add_design_var("x", lower=-1, upper=1)
    p.model.add_objective("y")
    p.driver = om.DOEDriver(om.FullFactorialGenerator(levels=n))
    p.driver.add_recorder(om.SqliteRecorder(str(path)))
    p.setup()
    p.run_driver()
    p.cleanup()


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _xs(path):
    reader = om.CaseReader(str(path))
    return [float(reader.get_case(c).get_val("x")[0])
            for c in reader.list_cases("driver", recurse=False, out_stream=None)]


@pytest.fixture()
def killed_during_commit(tmp_path):
    out = tmp_path / "run"
    prepare_run_folder(out, META, resume=False)
    cases = out / CASES_FILE
    _record_cases(cases)
    xs = _xs(cases)
    subprocess.run([sys.executable, "-c", _KILL_DURING_COMMIT, str(cases)], check=True)
    journal = out / (CASES_FILE + "-journal")
    assert journal.exists() and journal.stat().st_size > 0       # a hot journal is left
    return out, xs


def test_resume_after_a_kill_during_a_commit(killed_during_commit):
    out, xs = killed_during_commit
    cases, journal = out / CASES_FILE, out / (CASES_FILE + "-journal")
    before = (_digest(cases), _digest(journal))
    assert check_case_file(cases) == 3
    source = prepare_run_folder(out, META, resume=True)
    assert check_case_file(source) == 3
    assert _xs(source) == xs                       # the last committed state, every case
    assert (_digest(cases), _digest(journal)) == before    # the originals untouched


def test_resume_after_a_kill_as_the_resumed_recorder_restarted(tmp_path):
    out = tmp_path / "run"
    prepare_run_folder(out, META, resume=False)
    _record_cases(out / CASES_FILE)
    xs = _xs(out / CASES_FILE)
    source = prepare_run_folder(out, META, resume=True)      # the first resume ...
    (out / CASES_FILE).write_bytes(b"")                       # ... killed at recorder start
    digest = _digest(source)
    again = prepare_run_folder(out, META, resume=True)
    assert again == source and _digest(source) == digest
    assert _xs(source) == xs


def test_corrupt_files_without_a_usable_source_are_refused_and_untouched(tmp_path):
    out = tmp_path / "run"
    prepare_run_folder(out, META, resume=False)
    (out / CASES_FILE).write_bytes(b"SQLite format 3\x00" + b"\x07" * 500)
    (out / RESUME_SOURCE).write_bytes(b"half")
    before = {p.name: _digest(p) for p in out.iterdir()}
    with pytest.raises(BadInputError, match="cannot resume"):
        prepare_run_folder(out, META, resume=True)
    assert {p.name: _digest(p) for p in out.iterdir()} == before
