"""Small helpers shared by the ablation and parameter-study scripts: JSON, figures, progress."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from daimyo_mdao.jsonio import to_jsonable, write_json  # noqa: F401  (re-exported)


def progress(tag: str, message: str) -> None:
    """Write one progress line ``[tag] message`` on stderr."""
    sys.stderr.write(f"[{tag}] {message}\n")
    sys.stderr.flush()


plain = to_jsonable


def read_json(path: str | Path, default: Any = None) -> Any:
    """Read a JSON file; ``default`` when it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return default


def design_key(design: dict[str, float]) -> str:
    """Return a stable text key of a design (values to 12 significant digits)."""
    return ",".join(f"{k}={float(v):.12g}" for k, v in sorted(design.items()))
