"""The output folder of a recorded run: refuse clobbering, validate resumes.

A run folder holds ``run.json`` (what was asked: problem, budget, seed),
``cases.sql`` (the OpenMDAO recorder of every evaluation), ``summary.json``
(written at the end) and plots. Starting a run in a folder that holds another
run is refused (pass ``--resume`` or pick another folder); resuming checks that
``run.json`` matches what is asked and that ``cases.sql`` is a readable
recorder file, and leaves both untouched when it is not.
"""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import tempfile
from pathlib import Path
from typing import Any

from daimyo_mdao.errors import BadInputError

RUN_FILE = "run.json"
CASES_FILE = "cases.sql"
RESUME_SOURCE = "cases.resume-source.sql"
#: Suffix of SQLite's rollback journal; a kill during a commit leaves it "hot".
JOURNAL_SUFFIX = "-journal"


def _journal(path: Path) -> Path:
    return path.with_name(path.name + JOURNAL_SUFFIX)


def _recovered_copy(path: Path, dest: Path) -> None:
    """Copy a recorder file to ``dest``, rolling back the transaction a kill interrupted.

    A kill during a commit leaves a hot rollback journal next to the file, and
    the file itself may hold part of the new pages: only the file together
    with its journal is consistent. Both are copied, and opening the copy
    read-write makes SQLite roll it back to the last committed state. The
    original file and journal are never modified.
    """
    shutil.copyfile(path, dest)
    journal = _journal(path)
    if journal.exists():
        shutil.copyfile(journal, _journal(dest))
        try:
            con = sqlite3.connect(dest)
            try:
                con.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
            finally:
                con.close()
        except sqlite3.Error:
            pass  # check_case_file reports the copy as corrupt


def _check_writable(folder: Path) -> None:
    if folder.exists() and not folder.is_dir():
        raise BadInputError(f"output folder {str(folder)!r} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".daimyo-write-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise BadInputError(
            f"output folder {str(folder)!r} is not writable: {exc.strerror}"
        ) from None


def check_case_file(path: Path) -> int:
    """Check that ``path`` is a complete OpenMDAO sqlite case file.

    Parameters
    ----------
    path : Path
        The recorder file.

    Returns
    -------
    int
        Number of driver cases it holds.

    Raises
    ------
    BadInputError
        When the file is missing, not sqlite, truncated or not an OpenMDAO
        recorder file. The file is opened read-only and never modified.
    """
    if not path.is_file():
        raise BadInputError(f"cannot resume: {str(path)!r} does not exist")
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError as exc:
        raise BadInputError(f"cannot read {str(path)!r}: {exc.strerror}") from None
    if head != b"SQLite format 3\x00":
        raise BadInputError(f"cannot resume: {str(path)!r} is not an sqlite recorder file "
                            "(corrupt or half-written); it was left untouched")
    if _journal(path).exists():
        # a kill during a commit: check the file as SQLite will recover it, on a copy
        with tempfile.TemporaryDirectory() as tmp:
            copy = Path(tmp) / path.name
            _recovered_copy(path, copy)
            return _count_driver_cases(copy, path)
    return _count_driver_cases(path, path)


def _count_driver_cases(path: Path, shown: Path) -> int:
    """Driver cases of a consistent (journal-free) sqlite recorder file, read-only."""
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            ok = con.execute("PRAGMA quick_check").fetchone()[0]
            rows = con.execute("SELECT name FROM sqlite_master WHERE type='table'")
            tables = {r[0] for r in rows}
            if ok != "ok" or not {"driver_iterations", "metadata"} <= tables:
                raise sqlite3.DatabaseError(ok)
            n = con.execute("SELECT COUNT(*) FROM driver_iterations").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        raise BadInputError(f"cannot resume: {str(shown)!r} is corrupt or not an OpenMDAO "
                            "recorder file; it was left untouched") from None
    return int(n)


def check_run_folder(folder: str | Path, metadata: dict[str, Any], resume: bool) -> None:
    """Make every check of :func:`prepare_run_folder` and write nothing.

    For problems that set up (seconds) before they prepare the folder: call
    this first, so bad input is refused before any work, and
    :func:`prepare_run_folder` after the setup.

    Raises
    ------
    BadInputError
        As :func:`prepare_run_folder` would.
    """
    folder = Path(folder)
    run_file = folder / RUN_FILE
    if folder.exists() and not folder.is_dir():
        raise BadInputError(f"output folder {str(folder)!r} exists and is not a folder")
    if not resume:
        if folder.is_dir() and (run_file.exists() or (folder / CASES_FILE).exists()):
            raise BadInputError(
                f"output folder {str(folder)!r} holds another run; pass --resume to continue "
                "it or choose another folder"
            )
    else:
        _check_resume_metadata(folder, metadata)
        source = folder / RESUME_SOURCE
        try:
            source_ok = source.exists() and check_case_file(source) >= 0
        except BadInputError:
            source_ok = False
        if not source_ok:
            check_case_file(folder / CASES_FILE)
    # writable: create and remove a probe folder in the nearest existing ancestor
    base = folder
    while not base.exists() and base != base.parent:
        base = base.parent
    try:
        if not base.is_dir():
            raise NotADirectoryError(20, "Not a directory")
        os.rmdir(tempfile.mkdtemp(prefix=".daimyo-probe-", dir=base))
    except OSError as exc:
        raise BadInputError(
            f"output folder {str(folder)!r} is not writable: {exc.strerror}"
        ) from None


def _check_resume_metadata(folder: Path, metadata: dict[str, Any]) -> None:
    run_file = folder / RUN_FILE
    if not run_file.is_file():
        raise BadInputError(f"cannot resume: {str(folder)!r} holds no run ({RUN_FILE} missing)")
    try:
        old = json.loads(run_file.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        raise BadInputError(f"cannot resume: {str(run_file)!r} is unreadable") from None
    diffs = sorted(k for k in set(old) | set(metadata) if old.get(k) != metadata.get(k))
    if diffs:
        raise BadInputError(
            f"cannot resume: the run in {str(folder)!r} was started with different "
            f"{', '.join(diffs)}; resume with the same settings or choose another folder"
        )


def prepare_run_folder(folder: str | Path, metadata: dict[str, Any], resume: bool) -> Path | None:
    """Prepare ``folder`` for a new or resumed run.

    Parameters
    ----------
    folder : str or Path
        The output folder.
    metadata : dict
        What identifies the run (problem name, budget, seed); stored in
        ``run.json`` and compared on resume.
    resume : bool
        Continue the run recorded in ``folder``.

    Returns
    -------
    Path or None
        On resume, a copy of the old recorder file from which the driver
        rebuilds its state (the live ``cases.sql`` is rewritten by the new
        recorder); None for a new run.
    """
    folder = Path(folder)
    run_file = folder / RUN_FILE
    cases = folder / CASES_FILE
    if not resume:
        if folder.exists() and folder.is_dir() and (run_file.exists() or cases.exists()):
            raise BadInputError(
                f"output folder {str(folder)!r} holds another run; pass --resume to continue "
                "it or choose another folder"
            )
        _check_writable(folder)
        tmp = run_file.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(metadata, indent=1, sort_keys=True), encoding="utf-8")
        os.replace(tmp, run_file)
        return None
    _check_resume_metadata(folder, metadata)
    _check_writable(folder)
    source = folder / RESUME_SOURCE
    src_n = -1
    if source.exists():
        try:
            src_n = check_case_file(source)
        except BadInputError:
            src_n = -1
    try:
        live_n = check_case_file(cases) if cases.exists() else -1
    except BadInputError:
        # A kill just after a resumed run's recorder recreated cases.sql (before its first
        # commit) leaves it empty or half-written while the source holds the history.
        if src_n < 0:
            raise
        live_n = -1
    if live_n < 0 and src_n < 0:
        check_case_file(cases)  # raises the clear error
    # A kill while the new recorder replayed the history can leave cases.sql shorter
    # than the previous source: keep whichever holds more evaluations.
    if live_n >= src_n:
        tmp = source.with_suffix(".tmp")
        _recovered_copy(cases, tmp)
        os.replace(tmp, source)
    return source
