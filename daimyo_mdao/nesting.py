"""Nesting helper: an inner OpenMDAO problem, with its own driver, as one component.

``om.SubmodelComp`` runs its inner driver only when that driver reports gradient
support, and it ignores the inner driver's failure flag. For DAIMYO's nested
loops (a trajectory optimisation per mission, a gradient-free tuning loop per
design) both are wrong: a skipped tuning loop or an infeasible trajectory would
silently feed stale numbers to the outer Bayesian optimisation. This component
therefore

* builds the inner :class:`om.Problem` from a factory and sets it up once, as a
  child of the outer problem and without OpenMDAO's command-line hooks, so that
  ``openmdao n2 script.py`` (``tree``, ``list_pre_post`` ...) acts on the outer
  problem: the inner one is an implementation detail of this component,
* names every variable it passes explicitly (outer name -> inner promoted name),
  with units and shapes taken from the inner model,
* always runs the inner driver (``run_driver``; a plain ``om.Driver`` just runs
  the model once),
* turns a failed driver, an :class:`om.AnalysisError` raised inside, a
  non-finite output or a failed user ``check`` into :class:`om.AnalysisError`,
  so the outer driver records a failed design instead of a wrong one.

SciPy's SLSQP keeps module-level state and is not re-entrant: never nest an
SLSQP-driven problem inside another SLSQP-driven problem.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import openmdao.api as om

from daimyo_mdao import mpi

ProblemFactory = Callable[[], om.Problem]
CheckFunction = Callable[[om.Problem], None]


def _remove_command_line_hooks(prob: om.Problem) -> None:
    """Unwrap the hooks OpenMDAO's command-line tools put on every new problem and driver.

    ``openmdao n2 script.py`` and its siblings register a hook on ``Problem.setup`` or
    ``final_setup`` of every problem and exit after the first call. Inner problems are set
    up during the outer setup, so they would be shown instead of the outer one. Hooks
    wrap the instance's methods in ``_HookDecorator`` objects; removing those instance
    attributes restores the class methods.
    """
    from openmdao.utils.hooks import _HookDecorator

    for obj in (prob, prob.driver):
        for name, value in list(vars(obj).items()):
            if isinstance(value, _HookDecorator):
                delattr(obj, name)


class SubproblemComp(om.ExplicitComponent):
    """Run an inner problem (and its driver) as one explicit component.

    Parameters
    ----------
    problem_factory : callable
        Zero-argument callable returning a new, not yet set-up ``om.Problem``
        with its driver attached.
    inputs : mapping
        Outer input name -> inner promoted variable name (an input or an
        independent-variable output of the inner model).
    outputs : mapping
        Outer output name -> inner promoted variable name.
    check : callable or None
        ``check(prob)`` after a successful inner run; raise
        :class:`om.AnalysisError` to fail the point (e.g. infeasible solution).
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("problem_factory", types=object, recordable=False,
                             desc="Zero-argument callable returning an un-setup om.Problem")
        self.options.declare("inputs", types=dict, default={},
                             desc="Outer input name -> inner promoted name")
        self.options.declare("outputs", types=dict, default={},
                             desc="Outer output name -> inner promoted name")
        self.options.declare("check", default=None, allow_none=True, recordable=False,
                             desc="Callable check(prob) raising om.AnalysisError on failure")
        self.options.declare("run_driver", default=True, types=bool,
                             desc="Run the inner driver (True) or only the inner model")
        self.options.declare("describe_failure", default=None, allow_none=True, recordable=False,
                             desc="Callable describe_failure(prob) -> str explaining a failed "
                                  "inner driver in the AnalysisError message")
        self._inner: om.Problem | None = None
        self.last_run_time_s = float("nan")
        self.n_runs = 0
        self.n_failures = 0

    @property
    def inner_problem(self) -> om.Problem:
        """The inner problem (set up on first access)."""
        if self._inner is None:
            self._build_inner()
        return self._inner

    def _build_inner(self) -> None:
        factory = self.options["problem_factory"]
        if not callable(factory):
            raise TypeError(f"{self.msginfo}: problem_factory must be callable")
        prob = factory()
        if not isinstance(prob, om.Problem):
            raise TypeError(f"{self.msginfo}: problem_factory must return an om.Problem")
        # Run every inner component at every inner evaluation: with OpenMDAO's default
        # pre/opt/post grouping, components that feed no objective or constraint run only
        # after the driver, so a passed-out output would not belong to the evaluated points
        # and a failure there would mask the driver's own failure report.
        prob.options["group_by_pre_opt_post"] = False
        # Under MPI the inner problem belongs to this component's processes (one, with the
        # BO driver's default procs_per_model=1), not to COMM_WORLD.
        prob.comm = self.comm
        _remove_command_line_hooks(prob)
        prob.setup(parent=self, **mpi.setup_options())
        prob.final_setup()
        self._inner = prob

    def _meta(self, inner_name: str) -> dict:
        prob = self.inner_problem
        model = prob.model
        meta = model.get_io_metadata(
            iotypes=("input", "output"), metadata_keys=("units", "shape", "val", "desc"),
            get_remote=True, return_rel_names=False,
        )
        for abs_name, m in meta.items():
            if m["prom_name"] == inner_name or abs_name == inner_name:
                return m
        raise KeyError(f"{self.msginfo}: inner problem has no variable {inner_name!r}")

    def setup(self):
        """Declare the passed variables with the inner model's units and shapes."""
        self._build_inner()
        for outer, inner in self.options["inputs"].items():
            m = self._meta(inner)
            self.add_input(outer, val=np.array(m["val"], copy=True), units=m["units"],
                           shape=m["shape"], desc=m.get("desc") or f"passed to inner {inner}")
        for outer, inner in self.options["outputs"].items():
            m = self._meta(inner)
            self.add_output(outer, val=np.array(m["val"], copy=True), units=m["units"],
                            shape=m["shape"], desc=m.get("desc") or f"from inner {inner}")

    def compute(self, inputs, outputs):
        """Copy inputs in, run the inner driver, check, copy outputs out."""
        prob = self.inner_problem
        for outer, inner in self.options["inputs"].items():
            prob.set_val(inner, inputs[outer])
        t0 = time.perf_counter()
        self.n_runs += 1
        try:
            if self.options["run_driver"]:
                result = prob.run_driver()
                # OpenMDAO >= 3.35 returns a DriverResult, older versions a failure flag
                failed = (not result.success) if hasattr(result, "success") else bool(result)
            else:
                prob.run_model()
                failed = False
        except om.AnalysisError as exc:
            self.n_failures += 1
            raise om.AnalysisError(f"{self.pathname}: inner analysis failed: {exc}") from None
        finally:
            self.last_run_time_s = time.perf_counter() - t0
        if failed:
            self.n_failures += 1
            why = ""
            describe = self.options["describe_failure"]
            if describe is not None:
                why = f": {describe(prob)}"
            raise om.AnalysisError(
                f"{self.pathname}: inner driver {type(prob.driver).__name__} reported failure{why}"
            )
        check = self.options["check"]
        if check is not None:
            try:
                check(prob)
            except om.AnalysisError as exc:
                self.n_failures += 1
                raise om.AnalysisError(f"{self.pathname}: {exc}") from None
        for outer, inner in self.options["outputs"].items():
            val = np.asarray(prob.get_val(inner))
            if not np.all(np.isfinite(val)):
                self.n_failures += 1
                raise om.AnalysisError(
                    f"{self.pathname}: inner output {inner} is not finite"
                )
            outputs[outer] = val
