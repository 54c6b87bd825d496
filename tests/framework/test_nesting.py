import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.nesting import SubproblemComp


class _Paraboloid(om.ExplicitComponent):
    def setup(self):
        self.add_input("x", 0.0, units="m")
        self.add_input("a", 0.0, units="m")
        self.add_output("f", 0.0, units="m**2")
        self.declare_partials("f", ["x", "a"])

    def compute(self, inputs, outputs):
        if inputs["a"][0] > 100.0:
            raise om.AnalysisError("a too large")
        outputs["f"] = (inputs["x"] - inputs["a"]) ** 2 + 1.0

    def compute_partials(self, inputs, partials):
        partials["f", "x"] = 2 * (inputs["x"] - inputs["a"])
        partials["f", "a"] = -2 * (inputs["x"] - inputs["a"])


def _inner(driver_cls=om.ScipyOptimizeDriver, **driver_opts):
    def factory():
        p = om.Problem(reports=False)
        p.model.add_subsystem("parab", _Paraboloid(), promotes=["*"])
        p.model.add_design_var("x", lower=-50, upper=50)
        p.model.add_objective("f")
        p.driver = driver_cls(**driver_opts)
        return p
    return factory


def _outer(factory, check=None):
    p = om.Problem(reports=False)
    p.model.add_subsystem(
        "sub", SubproblemComp(problem_factory=factory, inputs={"a": "a"},
                              outputs={"x_opt": "x", "f_opt": "f"}, check=check),
        promotes=["*"],
    )
    p.setup()
    return p


def test_inner_gradient_driver_runs_and_units_pass():
    p = _outer(_inner(optimizer="SLSQP", tol=1e-10, disp=False))
    p.set_val("a", 3.0)
    p.run_model()
    assert p.get_val("x_opt") == pytest.approx(3.0, abs=1e-5)
    assert p.get_val("f_opt") == pytest.approx(1.0, abs=1e-8)
    assert p.model.sub._var_rel2meta["f_opt"]["units"] == "m**2"


def test_gradient_free_inner_driver_is_run():
    # SubmodelComp would skip this driver (no gradient support); the helper must not.
    factory = _inner(om.DOEDriver, generator=om.FullFactorialGenerator(levels=5))
    p = _outer(factory)
    p.set_val("a", 7.0)
    p.run_model()
    inner = p.model.sub.inner_problem
    assert inner.driver.iter_count == 5


def test_inner_analysis_error_becomes_analysis_error():
    p = _outer(_inner(optimizer="SLSQP", disp=False))
    p.set_val("a", 1000.0)
    with pytest.raises(om.AnalysisError, match="inner analysis failed"):
        p.run_model()


def test_failed_inner_driver_becomes_analysis_error():
    # one SLSQP iteration cannot converge from x=0 to a=40: the driver reports failure
    p = _outer(_inner(optimizer="SLSQP", maxiter=1, disp=False))
    p.set_val("a", 40.0)
    with pytest.raises(om.AnalysisError, match="reported failure"):
        p.run_model()


def test_check_callable_fails_the_point():
    def check(prob):
        if prob.get_val("f")[0] > 0.5:
            raise om.AnalysisError("objective above threshold")

    p = _outer(_inner(optimizer="SLSQP", disp=False), check=check)
    p.set_val("a", 2.0)
    with pytest.raises(om.AnalysisError, match="threshold"):
        p.run_model()
    assert np.isfinite(p.model.sub.last_run_time_s)
