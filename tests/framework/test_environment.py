"""The run environment recorded in summary.json: versions, processor, commit."""

import json
import re
import shutil
import subprocess
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import scipy

from daimyo_mdao import __version__
from daimyo_mdao import environment as env_mod
from daimyo_mdao.environment import PACKAGES, environment

ROOT = Path(__file__).resolve().parents[2]


def test_versions_are_those_imported_and_missing_ones_are_null(monkeypatch):
    env = environment(processes=3)
    assert set(env["packages"]) == set(PACKAGES)
    assert env["packages"]["numpy"] == np.__version__
    assert env["packages"]["scipy"] == scipy.__version__
    assert env["packages"]["openmdao"] == metadata.version("openmdao")
    assert env["processes"] == 3
    assert env["daimyo_mdao"]["version"] == __version__
    monkeypatch.setattr(env_mod, "PACKAGES", ("numpy", "no-such-distribution-xyz"))
    assert environment()["packages"] == {"numpy": np.__version__,
                                         "no-such-distribution-xyz": None}


def test_it_is_json_and_names_the_processor():
    env = json.loads(json.dumps(environment()))
    assert env["python"].count(".") == 2
    assert set(env["simd"]) <= {"avx2", "fma", "avx512f"}
    assert env["cpu_count"] >= 1 and env["cpu"]
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        flags = next((line.split(":", 1)[1].split() for line in cpuinfo.read_text().splitlines()
                      if line.startswith("flags")), [])
        assert ("avx512f" in env["simd"]) == ("avx512f" in flags)


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(),
                    reason="the source tree is not a git checkout")
def test_commit_is_the_checkout_head():
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()
    info = environment()["daimyo_mdao"]
    assert info["commit"] == head and re.fullmatch(r"[0-9a-f]{40}", head)
    assert isinstance(info["modified"], bool)


def test_no_git_checkout_gives_null_commit(monkeypatch, tmp_path):
    # a module file outside any checkout: what an installed wheel looks like
    fake = tmp_path / "pkg" / "daimyo_mdao" / "environment.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("")
    monkeypatch.setattr(env_mod, "__file__", str(fake))
    assert environment()["daimyo_mdao"]["commit"] is None
    assert environment()["daimyo_mdao"]["modified"] is None
