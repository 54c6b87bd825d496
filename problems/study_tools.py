"""Small helpers shared by the ablation and parameter-study scripts: JSON, figures, progress."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def progress(tag: str, message: str) -> None:
    """Write one progress line ``[tag] message`` on stderr."""
    sys.stderr.write(f"[{tag}] {message}\n")
    sys.stderr.flush()


def plain(obj: Any) -> Any:
    """Convert numpy values (recursively) to JSON types; non-finite floats become None."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as JSON atomically (a temporary file, then a rename)."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(plain(obj), indent=1), encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_json(path: str | Path, default: Any = None) -> Any:
    """Read a JSON file; ``default`` when it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return default


def new_figure(width: float, height: float) -> "Figure":
    """Return a matplotlib figure on the Agg canvas (never pyplot: no backend change)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: "Figure", path: str | Path) -> list[Path]:
    """Write ``fig`` as PNG and PDF next to ``path`` (suffix replaced); return both paths."""
    base = Path(path)
    if base.suffix.lower() in (".png", ".pdf"):
        base = base.with_suffix("")
    base.parent.mkdir(parents=True, exist_ok=True)
    png = base.parent / (base.name + ".png")
    pdf = base.parent / (base.name + ".pdf")
    fig.savefig(png, dpi=150, bbox_inches="tight", pad_inches=0.05)
    fig.savefig(pdf, bbox_inches="tight", pad_inches=0.05)
    return [png, pdf]


def design_key(design: dict[str, float]) -> str:
    """Return a stable text key of a design (values to 12 significant digits)."""
    return ",".join(f"{k}={float(v):.12g}" for k, v in sorted(design.items()))
