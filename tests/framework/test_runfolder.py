import json
import sqlite3

import openmdao.api as om
import pytest

from daimyo_mdao.errors import BadInputError
from daimyo_mdao.runfolder import CASES_FILE, RUN_FILE, check_case_file, prepare_run_folder

META = {"problem": "p", "seed": 1, "budget": {"n": 3}}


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


def test_new_run_writes_metadata_and_refuses_second_run(tmp_path):
    out = tmp_path / "run"
    assert prepare_run_folder(out, META, resume=False) is None
    assert json.loads((out / RUN_FILE).read_text()) == META
    with pytest.raises(BadInputError, match="holds another run"):
        prepare_run_folder(out, META, resume=False)


def test_resume_requires_matching_metadata(tmp_path):
    out = tmp_path / "run"
    prepare_run_folder(out, META, resume=False)
    _record_cases(out / CASES_FILE)
    with pytest.raises(BadInputError, match="different seed"):
        prepare_run_folder(out, {**META, "seed": 2}, resume=True)
    src = prepare_run_folder(out, META, resume=True)
    assert check_case_file(src) == 3


def test_resume_without_run_is_refused(tmp_path):
    with pytest.raises(BadInputError, match="holds no run"):
        prepare_run_folder(tmp_path, META, resume=True)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty-sqlite"])
def test_corrupt_case_file_gives_clear_error_and_is_untouched(tmp_path, damage):
    out = tmp_path / "run"
    prepare_run_folder(out, META, resume=False)
    cases = out / CASES_FILE
    _record_cases(cases)
    data = cases.read_bytes()
    if damage == "truncate":
        cases.write_bytes(data[: len(data) // 3])
    elif damage == "garbage":
        cases.write_bytes(b"not a database at all" * 10)
    else:
        cases.unlink()
        sqlite3.connect(cases).execute("CREATE TABLE x(a)").connection.commit()
    before = cases.read_bytes()
    with pytest.raises(BadInputError, match="cannot resume"):
        prepare_run_folder(out, META, resume=True)
    assert cases.read_bytes() == before


def test_unwritable_or_file_target_is_refused(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(BadInputError, match="not a folder"):
        prepare_run_folder(f, META, resume=False)
    # root ignores permission bits, so use a place nobody can create folders in
    with pytest.raises(BadInputError, match="not writable"):
        prepare_run_folder("/proc/daimyo-out", META, resume=False)
