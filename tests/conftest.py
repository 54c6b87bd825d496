"""Suite-wide settings: OpenMDAO's ``<problem>_out/`` folders go to a temp folder.

OpenMDAO writes reports and recorder files under ``OPENMDAO_WORKDIR`` (default: the
current folder); tests that build problems would otherwise litter the checkout.
Subprocesses started by tests inherit the variable.
"""

from __future__ import annotations

import os
import tempfile

import pytest


def pytest_configure(config: pytest.Config) -> None:
    """Point OpenMDAO's output root at a fresh temp folder unless the user chose one."""
    if not os.environ.get("OPENMDAO_WORKDIR"):
        os.environ["OPENMDAO_WORKDIR"] = tempfile.mkdtemp(prefix="daimyo-tests-om-")
