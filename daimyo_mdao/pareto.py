"""Pareto filter, exact hypervolume and the one reference-point rule of the framework.

Everything here is for *minimisation* and plain NumPy (no OpenMDAO):

* :func:`non_dominated` / :func:`pareto_indices`: the non-dominated rows of a set of
  objective vectors (rows with a NaN or an infinite value are never kept, duplicates
  are kept once: the first copy);
* :func:`box_decomposition`: disjoint cells covering the region a front does not
  dominate (Couckuyt, Deschrijver and Dhaene 2014), the basis of the exact
  hypervolume of three or more objectives and of the expected hypervolume improvement
  (:mod:`daimyo_mdao.surrogates.acquisition`);
* :func:`hypervolume`: the exact dominated hypervolume, any number of objectives;
* :func:`reference_point`: **the** reference-point rule, and
  :func:`run_reference_point`, the data of a run it is applied to;
* :func:`hypervolume_history`: the hypervolume of a run after each step.

The reference-point rule
------------------------
``r = y_max + margin * (y_max - y_min)`` per objective (a zero range counts as 1),
the paper's ``y_max + epsilon`` with ``margin = 0.1`` (:data:`DEFAULT_REF_MARGIN`,
``BOSettings.ref_margin``). The hypervolume a run reports -- the driver's
``hypervolume_history`` and progress lines, ``summary.json``'s
``hypervolume_history`` and the convergence plot drawn from it -- applies it to the
successful evaluations of the *initial design* (all successful evaluations when none
of the initial design succeeded), unless the driver is given a fixed ``ref_point``.
The acquisition applies the same rule to the kriging means at the feasible points of
each iteration (:class:`~daimyo_mdao.drivers.safe_acquisition.SafeAcquisition`).

Why this rule: it is fixed once the initial design is evaluated, so the history is
non-decreasing, the progress line can print it while the run goes on, and a resumed
run, a half run or the first half of a longer one report the same numbers for the
same evaluations; it depends on the objectives' range, not their magnitude, so it is
unchanged by an offset and meaningful for objectives that are negative or near zero.
The rule it replaces in ``summarize`` (maxima of *all* evaluations plus 10 % of their
range, pushed out to at least 1.1 times the baseline's values, one value per
evaluation) moved with every new evaluation and could not be printed while the run
went on; the driver and ``summarize`` therefore reported different numbers for the same
run. A known weakness kept from the driver: when one evaluation of the initial design
succeeded the range is zero and the reference is that point plus ``margin`` (in the
objectives' units) in each objective, a box of ``margin ** 2`` = 0.01 until a later
point dominates it by more.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "DEFAULT_REF_MARGIN",
    "non_dominated",
    "pareto_indices",
    "clean_front",
    "box_decomposition",
    "hypervolume",
    "reference_point",
    "run_reference_point",
    "hypervolume_history",
]

#: Margin of :func:`reference_point` (the paper's epsilon: 10 % of the range).
DEFAULT_REF_MARGIN = 0.1


def _finite_rows(points: np.ndarray) -> np.ndarray:
    """Mask of the rows of a 2-D array without NaN or infinite values."""
    return np.all(np.isfinite(points), axis=1)


def non_dominated(points: np.ndarray) -> np.ndarray:
    """Mask of the points no other point dominates (minimisation, duplicates kept once).

    Two objectives: one sort and a running minimum, O(n log n). More: points are
    visited by increasing sum (no point can be dominated by a later one) and checked
    against the kept set. Rows holding a NaN or an infinite value are never kept and
    dominate nothing; of equal rows the first is kept.

    Parameters
    ----------
    points : numpy.ndarray
        Objective vectors, shape (n, m) (or (n,) for one objective).

    Returns
    -------
    numpy.ndarray
        Boolean mask, shape (n,).
    """
    pts = np.asarray(points, dtype=float)
    n = pts.shape[0]
    mask = np.zeros(n, dtype=bool)
    if n == 0:
        return mask
    pts = pts.reshape(n, -1)
    finite = _finite_rows(pts)
    if not np.all(finite):
        rows = np.flatnonzero(finite)
        mask[rows[non_dominated(pts[rows])]] = True
        return mask
    if pts.shape[1] == 1:
        mask[int(np.argmin(pts[:, 0]))] = True
        return mask
    if pts.shape[1] == 2:
        order = np.lexsort((pts[:, 1], pts[:, 0]))  # by f1, then f2
        f2 = pts[order, 1]
        prev_min = np.concatenate([[np.inf], np.minimum.accumulate(f2)[:-1]])
        mask[order[f2 < prev_min]] = True
        return mask
    order = np.lexsort(pts.T[::-1])
    order = order[np.argsort(pts[order].sum(axis=1), kind="stable")]
    kept: list[int] = []
    for i in order:
        p = pts[i]
        if kept and np.any(np.all(pts[kept] <= p, axis=1)):
            continue  # dominated by, or equal to, a kept point
        kept.append(int(i))
    mask[kept] = True
    return mask


def pareto_indices(points: np.ndarray) -> np.ndarray:
    """Sorted indices of the non-dominated rows of ``points`` (see :func:`non_dominated`).

    Parameters
    ----------
    points : numpy.ndarray
        Objective vectors, shape (n, m); rows with a non-finite value are ignored.

    Returns
    -------
    numpy.ndarray
        Increasing integer indices (duplicates kept once: the first).
    """
    return np.flatnonzero(non_dominated(points))


def clean_front(front: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Return the finite, non-dominated points of ``front`` that strictly dominate ``ref``.

    ``front`` has shape (n, m) and ``ref`` shape (m,); the result, shape (k, m), is what
    a hypervolume or a box decomposition counts.
    """
    ref = np.asarray(ref, dtype=float).ravel()
    front = np.atleast_2d(np.asarray(front, dtype=float))
    if front.size == 0:
        return front.reshape(0, ref.size)
    front = front[_finite_rows(front) & np.all(front < ref, axis=1)]
    return front[non_dominated(front)]


def box_decomposition(front: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Disjoint cells covering the part of ``{y <= ref}`` that ``front`` does not dominate.

    Grid cells on the front's coordinates in the first ``m - 1`` objectives (Couckuyt
    et al. 2014), each extended from ``-inf`` to the lowest front value that dominates
    it in the last objective; merged along the last objective, so that two objectives
    give the ``n + 1`` strips of the front.

    Parameters
    ----------
    front : numpy.ndarray
        Objective vectors, shape (n, m); dominated points and points not below
        ``ref`` are ignored.
    ref : numpy.ndarray
        Reference point, shape (m,).

    Returns
    -------
    lower, upper : numpy.ndarray
        Cell corners, shape (n_cells, m); lower corners may be ``-inf``.
    """
    ref = np.asarray(ref, dtype=float).ravel()
    m = ref.size
    pts = clean_front(front, ref)
    if pts.shape[0] == 0:
        return np.full((1, m), -np.inf), ref[None, :].copy()
    if m == 1:
        return np.full((1, 1), -np.inf), np.array([[pts[:, 0].min()]])
    grids = [np.concatenate(([-np.inf], np.unique(pts[:, j]), [ref[j]])) for j in range(m - 1)]
    lows = np.meshgrid(*[g[:-1] for g in grids], indexing="ij")
    highs = np.meshgrid(*[g[1:] for g in grids], indexing="ij")
    lower = np.stack([a.ravel() for a in lows], axis=1)
    upper = np.stack([a.ravel() for a in highs], axis=1)
    covers = np.all(pts[None, :, : m - 1] <= lower[:, None, :], axis=2)  # (cells, n)
    top = np.where(covers, pts[None, :, m - 1], ref[m - 1]).min(axis=1)
    top = np.minimum(top, ref[m - 1])
    keep = np.all(upper > lower, axis=1)
    lower = np.hstack([lower, np.full((lower.shape[0], 1), -np.inf)])[keep]
    upper = np.hstack([upper, top[:, None]])[keep]
    return lower, upper


def hypervolume(points: np.ndarray, ref: np.ndarray) -> float:
    """Hypervolume dominated by ``points`` and bounded by ``ref`` (minimisation).

    Exact for any number of objectives: one objective ``ref - min``, two the area of
    the staircase, more the box of the ideal point minus the cells of
    :func:`box_decomposition`. Rows with a non-finite value, and points not strictly
    below ``ref``, add nothing.

    Parameters
    ----------
    points, ref : numpy.ndarray
        Objective vectors, shape (n, m), and the reference point, shape (m,).

    Returns
    -------
    float
        The Lebesgue measure of ``{y : p <= y <= ref for some p}``.
    """
    ref = np.asarray(ref, dtype=float).ravel()
    pts = clean_front(points, ref)
    if pts.shape[0] == 0:
        return 0.0
    if ref.size == 1:
        return float(ref[0] - pts[:, 0].min())
    if ref.size == 2:
        order = np.argsort(pts[:, 0])
        p = pts[order]
        widths = np.diff(np.append(p[:, 0], ref[0]))
        return float(np.sum(widths * (ref[1] - p[:, 1])))
    ideal = pts.min(axis=0)
    lower, upper = box_decomposition(pts, ref)
    sides = np.clip(upper - np.maximum(lower, ideal), 0.0, None)
    return float(np.prod(ref - ideal) - np.sum(np.prod(sides, axis=1)))


def reference_point(points: np.ndarray, margin: float = DEFAULT_REF_MARGIN
                    ) -> np.ndarray | None:
    """Return the reference point of ``points``: the maxima plus ``margin`` x the range.

    Parameters
    ----------
    points : numpy.ndarray
        Objective vectors, shape (n, m); rows with a non-finite value are ignored.
    margin : float
        Fraction of the range added to the maxima (an objective whose range is zero
        gets ``margin`` itself).

    Returns
    -------
    numpy.ndarray or None
        ``max + margin * range``, shape (m,); None when no row is finite.
    """
    pts = np.asarray(points, dtype=float)
    pts = pts.reshape(pts.shape[0], -1) if pts.size else pts.reshape(0, 1)
    pts = pts[_finite_rows(pts)]
    if pts.shape[0] == 0:
        return None
    hi, lo = pts.max(axis=0), pts.min(axis=0)
    return hi + margin * np.where(hi > lo, hi - lo, 1.0)


def run_reference_point(points: np.ndarray, success: np.ndarray, initial: np.ndarray,
                        margin: float = DEFAULT_REF_MARGIN,
                        fixed: np.ndarray | None = None) -> np.ndarray | None:
    """Return the reference point of a run's reported hypervolume (module docstring).

    Parameters
    ----------
    points : numpy.ndarray
        Objectives of every evaluation, shape (n, m) (anything where failed).
    success : numpy.ndarray
        Whether each evaluation succeeded, shape (n,).
    initial : numpy.ndarray
        Whether each evaluation belongs to the initial design, shape (n,).
    margin : float
        Margin of :func:`reference_point`.
    fixed : array_like, optional
        A given reference point, returned as it is (flattened).

    Returns
    -------
    numpy.ndarray or None
        ``fixed``; else the rule applied to the successful initial-design evaluations,
        or to all successful ones when none of the initial design succeeded; None when
        nothing succeeded.
    """
    if fixed is not None:
        return np.asarray(fixed, dtype=float).ravel()
    pts = np.asarray(points, dtype=float)
    pts = pts.reshape(pts.shape[0], -1) if pts.size else pts.reshape(0, 1)
    ok = np.asarray(success, dtype=bool)
    first = ok & np.asarray(initial, dtype=bool)
    return reference_point(pts[first] if np.any(first) else pts[ok], margin)


def hypervolume_history(points: np.ndarray, feasible: np.ndarray, ref: np.ndarray | None,
                        steps: np.ndarray | None = None) -> list[float]:
    """Hypervolume of the feasible points after each step of a run.

    Parameters
    ----------
    points : numpy.ndarray
        Objectives of every evaluation, shape (n, m), in evaluation order.
    feasible : numpy.ndarray
        Whether each evaluation is successful and feasible, shape (n,).
    ref : numpy.ndarray or None
        Reference point (:func:`run_reference_point`); None gives zeros.
    steps : numpy.ndarray, optional
        Step of each evaluation, non-negative integers (the driver's iteration: 0 for
        the initial design); None: each evaluation is its own step.

    Returns
    -------
    list of float
        For ``t = 0 .. max(steps)`` the hypervolume of the feasible evaluations of
        steps ``<= t`` (a single 0 for no evaluation).
    """
    pts = np.asarray(points, dtype=float)
    n = pts.shape[0]
    pts = pts.reshape(n, -1) if pts.size else pts.reshape(n, 1)
    feas = np.asarray(feasible, dtype=bool)
    steps = np.arange(n) if steps is None else np.asarray(steps, dtype=int)
    last = int(steps.max()) if steps.size else 0
    history = []
    for t in range(last + 1):
        sel = feas & (steps <= t)
        if ref is None or not np.any(sel):
            history.append(0.0)
        else:
            history.append(hypervolume(pts[sel], ref))
    return history
