"""Access to the data files shipped inside the package."""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any


def data_path(*parts: str) -> Path:
    """Return the path of a file shipped in ``daimyo_mdao/data``.

    Parameters
    ----------
    *parts : str
        Path components below the data folder, e.g. ``("airfoils", "mh45.dat")``.

    Returns
    -------
    Path
        Absolute path of the file.
    """
    return Path(str(resources.files("daimyo_mdao").joinpath("data", *parts)))


@lru_cache(maxsize=1)
def paper_tables() -> dict[str, Any]:
    """Return the paper's tables (baseline and design 1) as nested dictionaries.

    Returns
    -------
    dict
        The content of ``paper_tables.json``: ``variables`` (``lower``, ``upper``,
        ``baseline``, ``design1``) and ``missions`` (``baseline``, ``design1``).
    """
    with open(data_path("paper_tables.json"), encoding="utf-8") as fh:
        return json.load(fh)
