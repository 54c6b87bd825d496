"""Small helpers shared by the ablation and parameter-study scripts: JSON, figures, progress."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from daimyo_mdao.jsonio import to_jsonable, write_json  # noqa: F401  (re-exported)

if TYPE_CHECKING:
    from matplotlib.figure import Figure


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
