"""One name and one colour per design, the same in ``summary.json`` and in every figure.

A run's designs are named once, here, and every figure (``pareto``, ``planforms``,
``convergence``, ``flights_<label>``, ``reality_gap``) and ``summary.json`` use that
name:

* ``baseline`` -- the problem's baseline design;
* ``D1 .. Dn`` -- the Pareto designs, sorted by increasing mean of the objective
  (ties by increasing variance), :func:`pareto_order`; ``summary.json``'s ``pareto``
  list is in that order and each entry carries its ``label``.

The colour of a design is a function of its label alone (:func:`design_color`), so a
design keeps its colour whichever other designs a figure shows. The palette is
Okabe and Ito's colour-blind-safe set ("Color universal design", 2008) without its
yellow (unreadable as a line on white) and black (kept for annotations):
``baseline`` is orange, ``D1, D2, ...`` cycle through blue, vermillion, bluish
green, reddish purple and sky blue. Nothing here needs matplotlib.
"""

from __future__ import annotations

import re
from typing import Iterable, Sequence

import numpy as np

__all__ = [
    "BASELINE_LABEL",
    "BASELINE_COLOR",
    "DESIGN_PALETTE",
    "COMPONENT_COLORS",
    "NEUTRAL_COLOR",
    "FAILED_COLOR",
    "pareto_order",
    "pareto_label",
    "pareto_number",
    "design_color",
    "design_colors",
    "spread_selection",
]

#: Label of the problem's baseline design.
BASELINE_LABEL = "baseline"

#: Okabe-Ito orange: the baseline.
BASELINE_COLOR = "#E69F00"

#: Okabe-Ito blue, vermillion, bluish green, reddish purple, sky blue: ``D1, D2, ...``.
DESIGN_PALETTE: tuple[str, ...] = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#56B4E9")

#: First, second and third component of a vector (x y z, T1 T2, ...) in the flight figures.
COMPONENT_COLORS: tuple[str, ...] = ("#0072B2", "#D55E00", "#009E73")

#: Evaluated designs that are not named, bound designs.
NEUTRAL_COLOR = "#8C8C8C"

#: Failed evaluations and samples (drawn as crosses).
FAILED_COLOR = "#000000"

_PARETO_RE = re.compile(r"^D([1-9][0-9]*)$")


def pareto_order(means: Sequence[float], variances: Sequence[float]) -> np.ndarray:
    """Return the order of the Pareto designs: increasing mean, ties by variance.

    Parameters
    ----------
    means, variances : sequence of float
        The two objectives of the Pareto designs.

    Returns
    -------
    numpy.ndarray
        Indices into ``means``: ``order[k]`` is design ``D{k+1}`` (stable for ties).
    """
    m = np.asarray(means, dtype=float).ravel()
    v = np.asarray(variances, dtype=float).ravel()
    if m.shape != v.shape:
        raise ValueError(f"{m.size} means but {v.size} variances")
    return np.lexsort((np.arange(m.size), v, m))


def pareto_label(k: int) -> str:
    """Return the label of the ``k``-th Pareto design in :func:`pareto_order` (0-based)."""
    return f"D{int(k) + 1}"


def pareto_number(label: str) -> int | None:
    """Return ``k`` of a label ``Dk`` (1-based), or None for any other label."""
    match = _PARETO_RE.match(str(label))
    return int(match.group(1)) if match else None


def design_color(label: str, fallback: int = 0) -> str:
    """Return the colour of a design label.

    Parameters
    ----------
    label : str
        ``baseline``, ``Dk`` or any other name.
    fallback : int
        Position of a label that is neither (its colour is taken from the palette
        by this position).

    Returns
    -------
    str
        A hex colour: :data:`BASELINE_COLOR`, or ``DESIGN_PALETTE[(k - 1) % 5]`` for
        ``Dk``.
    """
    if label == BASELINE_LABEL:
        return BASELINE_COLOR
    k = pareto_number(label)
    index = (k - 1) if k is not None else int(fallback)
    return DESIGN_PALETTE[index % len(DESIGN_PALETTE)]


def design_colors(labels: Iterable[str]) -> dict[str, str]:
    """Return ``label -> colour`` (:func:`design_color`) for a figure's designs.

    Labels that are neither ``baseline`` nor ``Dk`` are coloured by their position
    among such labels, so that two of them never share a colour (up to five).
    """
    out: dict[str, str] = {}
    other = 0
    for label in labels:
        if label in out:
            continue
        if label == BASELINE_LABEL or pareto_number(label) is not None:
            out[label] = design_color(label)
        else:
            out[label] = design_color(label, fallback=other)
            other += 1
    return out


def spread_selection(n: int, k: int) -> list[int]:
    """Return up to ``k`` indices of ``range(n)`` spread evenly, both ends included.

    The Pareto designs a run flies again and draws (``D1``, the last and evenly
    between), rather than the ``k`` of lowest mean.

    Parameters
    ----------
    n : int
        Number of designs.
    k : int
        How many to pick.

    Returns
    -------
    list of int
        Increasing indices, ``min(n, k)`` of them.
    """
    n, k = int(n), int(k)
    if n <= 0 or k <= 0:
        return []
    if k >= n:
        return list(range(n))
    if k == 1:
        return [0]
    return sorted({int(np.floor(i * (n - 1) / (k - 1) + 0.5)) for i in range(k)})
