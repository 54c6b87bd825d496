"""The driver's ``proposal`` option: a strategy object, checked, used as given."""

import json

import numpy as np
import openmdao.api as om
import pytest

from daimyo_mdao.drivers import BOSettings, DaimyoBODriver
from daimyo_mdao.drivers.proposals import (
    Plan,
    ProposalContext,
    ProposalStrategy,
    SurrogateProposal,
)


def quadratic_problem(recorder=None, **driver_options):
    prob = om.Problem()
    prob.model.add_subsystem("c", om.ExecComp("f = (x - 0.3)**2 + (y - 0.6)**2"),
                             promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_design_var("y", lower=0.0, upper=1.0)
    prob.model.add_objective("f")
    prob.driver = DaimyoBODriver(seed=0, stop_fraction=0.0, **driver_options)
    if recorder is not None:
        prob.driver.add_recorder(om.SqliteRecorder(str(recorder)))
    prob.setup()
    return prob


class Grid(ProposalStrategy):
    """Propose points on the diagonal; remember what it was asked."""

    def __init__(self):
        self.calls = []

    def propose(self, records, n, rng, context):
        assert isinstance(context, ProposalContext) and isinstance(rng, np.random.Generator)
        self.calls.append((len(records), n, context.iteration, context.warm, context.dim))
        t = context.iteration
        pts = np.array([[0.1 * t + 0.01 * j] * context.dim for j in range(n)])
        return Plan(pts, np.full(n, -1.0 * t), "grid", {"iteration": t})


def test_a_custom_strategy_object_is_used(tmp_path):
    grid = Grid()
    path = tmp_path / "cases.sql"
    prob = quadratic_problem(recorder=path, n_initial=4, max_iterations=3, q=2, proposal=grid)
    prob.run_driver()
    prob.cleanup()
    ev = prob.driver.evaluated
    assert len(ev) == 4 + 3 * 2
    # asked once per iteration with the records of the earlier ones and its own warm start
    assert grid.calls == [(4, 2, 1, None, 2), (6, 2, 2, {"iteration": 1}, 2),
                          (8, 2, 3, {"iteration": 2}, 2)]
    for t in (1, 2, 3):
        np.testing.assert_allclose(ev.U[ev.iteration == t],
                                   [[0.1 * t] * 2, [0.1 * t + 0.01] * 2])
    # its mode, values and state are recorded with the cases
    reader = om.CaseReader(str(path))
    infos = [json.loads(reader.get_case(c).msg)["daimyo_bo"]
             for c in reader.list_cases("driver", out_stream=None)]
    assert [i["mode"] for i in infos[4:]] == ["grid"] * 6
    assert [i["log_acq"] for i in infos[4:]] == [-1.0, -1.0, -2.0, -2.0, -3.0, -3.0]
    assert infos[-1]["hyper"] == {"iteration": 3}
    # a mode other than ei/hei never stops the run on stop_fraction
    assert prob.driver.stop_reason == "max_iterations"


def test_the_default_is_the_surrogate_strategy_built_from_the_options():
    opts = dict(max_evaluations=20, settings=BOSettings(min_distance=1e-2),
                batch_strategy="constant_liar", q=2)
    default = quadratic_problem(**opts)
    default.run_driver()
    explicit = quadratic_problem(proposal=SurrogateProposal(
        settings=BOSettings(min_distance=1e-2), batch_strategy="constant_liar"), **opts)
    explicit.run_driver()
    a, b = default.driver.evaluated, explicit.driver.evaluated
    np.testing.assert_array_equal(a.U, b.U)
    assert {r.mode for r in default.driver._records[17:]} == {"ei"}


@pytest.mark.parametrize("bad", ["hei", object(), SurrogateProposal, 3])
def test_bad_proposal_types_are_refused(bad):
    with pytest.raises(TypeError, match="proposal"):
        DaimyoBODriver(proposal=bad)
    driver = DaimyoBODriver()
    with pytest.raises(TypeError, match="proposal"):
        driver.options["proposal"] = bad


def test_a_duck_typed_object_is_refused_a_subclass_is_not():
    class Duck:
        def propose(self, records, n, rng, context):
            raise AssertionError("never called")

    with pytest.raises(TypeError, match="ProposalStrategy"):
        DaimyoBODriver(proposal=Duck())
    with pytest.raises(TypeError, match="abstract"):
        ProposalStrategy()
    DaimyoBODriver(proposal=Grid())


def test_a_strategy_returning_the_wrong_plan_is_refused():
    class Short(ProposalStrategy):
        def propose(self, records, n, rng, context):
            return Plan(np.zeros((n - 1, context.dim)), np.zeros(n - 1), "short", None)

    prob = quadratic_problem(n_initial=3, max_iterations=1, q=2, proposal=Short())
    with pytest.raises(TypeError, match="must return a Plan of 2 points of dimension 2"):
        prob.run_driver()


def test_surrogate_proposal_checks_its_arguments():
    with pytest.raises(ValueError, match="batch_strategy"):
        SurrogateProposal(batch_strategy="believer")
    with pytest.raises(TypeError, match="surrogate"):
        SurrogateProposal(surrogate=3)
    with pytest.raises(TypeError, match="maximize"):
        SurrogateProposal(optimizer=object())
    with pytest.raises(TypeError, match="BOSettings"):
        SurrogateProposal(settings={"hei": "mc"})


class FailLeft(om.ExplicitComponent):
    """f = (x - 0.7)^2 + (y - 0.5)^2, failing (AnalysisError) for x < 0.4."""

    def setup(self):
        self.add_input("x", 0.5)
        self.add_input("y", 0.5)
        self.add_output("f", 0.0)

    def compute(self, inputs, outputs):
        if inputs["x"][0] < 0.4:
            raise om.AnalysisError("left half fails")
        outputs["f"] = (inputs["x"][0] - 0.7) ** 2 + (inputs["y"][0] - 0.5) ** 2


def test_the_classifiers_probability_of_success_is_recorded_with_each_proposal(tmp_path):
    from daimyo_mdao.drivers.records import Record
    from daimyo_mdao.surrogates.classifier import FailureClassifier

    prob = om.Problem()
    prob.model.add_subsystem("c", FailLeft(), promotes=["*"])
    prob.model.add_design_var("x", lower=0.0, upper=1.0)
    prob.model.add_design_var("y", lower=0.0, upper=1.0)
    prob.model.add_objective("f")
    path = tmp_path / "cases.sql"
    prob.driver = DaimyoBODriver(seed=1, stop_fraction=0.0, n_initial=8, max_iterations=4)
    prob.driver.add_recorder(om.SqliteRecorder(str(path)))
    prob.setup()
    prob.run_driver()
    prob.cleanup()
    reader = om.CaseReader(str(path))
    cases = [reader.get_case(c) for c in reader.list_cases("driver", out_stream=None)]
    recs = [Record.from_msg(c.msg, c.success) for c in cases]
    assert 0 < sum(not r.success for r in recs[:8]) < 8
    for k in range(8, len(recs)):
        p = recs[k].hyper["p_success"][recs[k].index]
        # the classifier the driver fitted on the records before the proposal
        before = recs[:k]
        clf = FailureClassifier().fit(np.array([r.u for r in before]),
                                      np.array([r.success for r in before]))
        assert p == pytest.approx(float(clf.predict(recs[k].u[None])[0]), abs=1e-9)
        assert 0.0 <= p <= 1.0
