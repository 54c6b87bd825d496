"""The BO driver's spaces: the unit cube of the design variables, the constraint bounds.

:class:`DesignSpace` maps the driver-scaled design variables to the unit cube from
their bounds (unbounded or discrete ones are refused), holds the column layouts of the
design, objective and constraint vectors and the driver-scaled constraint bounds (an
equality constraint as a band of ``BOSettings.equality_tolerance``), and draws the
run's scrambled Sobol sequence (seeded with ``[seed, 0]``; the initial design is its
first ``n_initial`` points, some replaced by ``initial_points``, and the space-filling
proposals continue it). It also names the outputs an evaluation must compute afresh
(the responses' sources and the recorded includes), which are set to NaN before each
evaluation so that a failed case never records the previous design's values.
"""

from __future__ import annotations

import warnings
from fnmatch import fnmatchcase

import numpy as np
import openmdao.api as om
from scipy.stats import qmc

from daimyo_mdao.drivers.records import flatten, is_feasible

__all__ = ["DesignSpace"]


class DesignSpace:
    """Mixin of :class:`~daimyo_mdao.drivers.bo_driver.DaimyoBODriver`: the spaces.

    The host driver provides ``options`` (``seed``, ``n_initial``, ``initial_points``,
    ``settings``), ``msginfo``, ``_designvars``, ``_objs``, ``_cons``,
    ``_autoscaler``, ``_vectors``, ``_set_design_vars``, ``recording_options`` and
    ``_problem()``.
    """

    def _setup_spaces(self) -> None:
        """Unit-cube map of the design variables; bounds of the constraints."""
        dv_bounds = self._autoscaler.get_bounds_scaling("design_var")
        lower, upper, layout = [], [], []
        for name, meta in self._designvars.items():
            if meta.get("discrete"):
                raise ValueError(f"{self.msginfo}: design variable '{name}' is discrete; "
                                 "DaimyoBODriver handles continuous variables only")
            size = meta["global_size"] if meta.get("distributed") else meta["size"]
            lo = dv_bounds[name].lower
            hi = dv_bounds[name].upper
            lo = np.full(size, -np.inf) if lo is None else np.broadcast_to(lo, (size,))
            hi = np.full(size, np.inf) if hi is None else np.broadcast_to(hi, (size,))
            bad = ~(np.isfinite(lo) & np.isfinite(hi)) | (np.abs(lo) >= 1e29) | (
                np.abs(hi) >= 1e29)
            if np.any(bad):
                raise ValueError(
                    f"{self.msginfo}: design variable '{name}' is unbounded; DaimyoBODriver "
                    "maps the design space to the unit cube, so give finite lower= and upper= "
                    f"in add_design_var('{name}', lower=..., upper=...)")
            if np.any(hi <= lo):
                raise ValueError(f"{self.msginfo}: design variable '{name}' has upper <= lower")
            lower.append(np.array(lo, dtype=float))
            upper.append(np.array(hi, dtype=float))
            layout.append((name, int(size)))
        if not layout:
            raise RuntimeError(f"{self.msginfo}: the problem has no design variables")
        self._lower = np.concatenate(lower)
        self._span = np.concatenate(upper) - self._lower
        self._dv_layout = tuple(layout)
        self._obj_layout = tuple((n, int(m["size"])) for n, m in self._objs.items())
        tol = self.options["settings"].equality_tolerance
        con_bounds = self._autoscaler.get_bounds_scaling("constraint")
        clo, chi, clayout = [], [], []
        for name, meta in self._cons.items():
            size = int(meta["global_size"] if meta.get("distributed") else meta["size"])
            b = con_bounds[name]
            if b.equals is not None:
                eq = np.broadcast_to(np.asarray(b.equals, dtype=float), (size,))
                lo, hi = eq - tol, eq + tol
            else:
                lo = np.full(size, -np.inf) if b.lower is None else np.broadcast_to(
                    np.asarray(b.lower, dtype=float), (size,))
                hi = np.full(size, np.inf) if b.upper is None else np.broadcast_to(
                    np.asarray(b.upper, dtype=float), (size,))
                lo = np.where(lo <= -1e29, -np.inf, lo)
                hi = np.where(hi >= 1e29, np.inf, hi)
            clo.append(np.array(lo, dtype=float))
            chi.append(np.array(hi, dtype=float))
            clayout.append((name, size))
        self._con_lower = np.concatenate(clo) if clo else np.zeros(0)
        self._con_upper = np.concatenate(chi) if chi else np.zeros(0)
        self._con_layout = tuple(clayout)

    def _recorded_responses(self, problem: om.Problem) -> tuple[str, ...]:
        """Return the outputs an evaluation must compute afresh: responses and named includes.

        The objectives' and constraints' sources, and the outputs the recording options
        name explicitly (``includes`` other than ``"*"``), minus design variables. Before
        each evaluation they are set to NaN (:meth:`_blank_responses`), so that a case
        whose evaluation failed records NaN for them, never the previous design's values.
        """
        sources = [m["source"] for m in (*self._objs.values(), *self._cons.values())]
        desvars = {m["source"] for m in self._designvars.values()}
        patterns = [p for p in self.recording_options["includes"] if p != "*"]
        if patterns:
            meta = problem.model.get_io_metadata(iotypes="output", get_remote=True,
                                                 return_rel_names=False)
            for abs_name, m in meta.items():
                if abs_name.startswith("_auto_ivc.") or abs_name in desvars:
                    continue
                if any(fnmatchcase(m["prom_name"], p) or fnmatchcase(abs_name, p)
                       for p in patterns):
                    sources.append(abs_name)
        return tuple(dict.fromkeys(s for s in sources if s not in desvars))

    def _blank_responses(self) -> None:
        """Set :meth:`_recorded_responses` to NaN before an evaluation."""
        prob = self._problem()
        for name in self._blank_sources:
            prob.set_val(name, np.nan)

    @property
    def _dim(self) -> int:
        return int(self._lower.size)

    def _set_point(self, u: np.ndarray) -> None:
        """Set the model's design variables to unit-cube point ``u``."""
        x = self._lower + u * self._span
        self._vectors["design_var"].set_data(x, driver_scaling=True)
        self._set_design_vars(driver_scaling=True)

    def _sobol(self, start: int, count: int) -> np.ndarray:
        """Points ``start .. start + count - 1`` of the run's scrambled Sobol sequence."""
        sampler = qmc.Sobol(self._dim, scramble=True,
                            rng=np.random.default_rng([self.options["seed"], 0]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if start:
                sampler.fast_forward(start)
            return sampler.random(count)

    def _initial_points_unit(self) -> np.ndarray:
        """Return the ``initial_points`` option mapped to the unit cube (k, dim)."""
        pts = self.options["initial_points"]
        if pts is None or len(pts) == 0:
            return np.zeros((0, self._dim))
        rows = []
        for p in pts:
            if isinstance(p, dict):
                unknown = sorted(set(p) - {n for n, _ in self._dv_layout})
                if unknown:
                    raise ValueError(f"{self.msginfo}: initial_points name unknown design "
                                     f"variable(s) {', '.join(unknown)}")
                vec = flatten(p, self._dv_layout)
            else:
                vec = np.asarray(p, dtype=float).ravel()
            if vec.size != self._dim or not np.all(np.isfinite(vec)):
                raise ValueError(f"{self.msginfo}: each initial point needs {self._dim} finite "
                                 "values (every design variable)")
            u = (vec - self._lower) / self._span
            if np.any(u < -1e-9) or np.any(u > 1 + 1e-9):
                raise ValueError(f"{self.msginfo}: initial point {vec.tolist()} lies outside "
                                 "the design variable bounds")
            rows.append(np.clip(u, 0.0, 1.0))
        return np.asarray(rows)

    def _n_initial(self) -> int:
        n = self.options["n_initial"]
        return max(2, 11 * self._dim - 5) if n is None else n

    def _is_feasible(self, g: np.ndarray | None) -> bool:
        return is_feasible(g, self._con_lower, self._con_upper)

    def _volume_factor(self) -> float:
        """Return the factor from driver-scaled to model-unit hypervolumes.

        ``1 / prod |scaler|`` over the objective components (OpenMDAO's total scaler of
        ``ref``/``ref0``/``scaler``; an adder moves no volume).
        """
        factor = 1.0
        for name, size in self._obj_layout:
            scaler = self._objs[name].get("total_scaler")
            if scaler is not None:
                factor /= float(np.prod(np.abs(np.broadcast_to(scaler, (size,)))))
        return factor
