"""The landing with and without prop wash in the reality emulator (issue 16; slow: AVL + OCP)."""

import math

import numpy as np
import pytest

from daimyo_mdao.components.constants import PAPER_LIMITS
from daimyo_mdao.components.design import load_gains, preset_design
from daimyo_mdao.problems.emulator_check import StageFailure
from daimyo_mdao.problems.problem_spec import ProblemSpec
from daimyo_mdao.problems.prop_wash_study import fly_landing, hover_landing, landing_figures

GAINS = load_gains("tuned")


@pytest.mark.slow
def test_hover_end_landing_needs_prop_wash():
    # ending near hover (0.2..1 m/s per axis): the paper's model has no elevon authority
    # left there, so no reference exists; with the slipstream the baseline plans the
    # landing within the elevon limits and flies it to the end
    problem = ProblemSpec.paper().replace(missions=(hover_landing(),))
    with pytest.raises(StageFailure) as err:
        fly_landing(preset_design("baseline"), GAINS, False, problem)
    assert err.value.stage == "trajectory"
    models, res = fly_landing(preset_design("baseline"), GAINS, True, problem)
    ref = models.references[0]
    assert np.linalg.norm(ref.xi[-1, 6:9]) < 1.5
    assert np.abs(ref.u[:, 2:4]).max() <= PAPER_LIMITS.elevon * (1 + 1e-5)  # SLSQP tolerance
    fig = landing_figures(models, res, PAPER_LIMITS.elevon)
    assert fig.success


@pytest.mark.slow
def test_standard_landing_prop_wash_does_not_degrade_tracking():
    # the paper's landing (ends at 5 m/s per axis, v_x |v| ~ 36 m^2/s^2): the baseline's
    # elevons never reach their limit there, so the slipstream changes little
    figs = {}
    for on in (False, True):
        models, res = fly_landing(preset_design("baseline"), GAINS, on)
        figs[on] = landing_figures(models, res, PAPER_LIMITS.elevon)
    assert figs[False].success and figs[True].success
    assert figs[True].rms_attitude_error_last <= figs[False].rms_attitude_error_last * 1.02
    assert figs[True].elevon_limit_time <= figs[False].elevon_limit_time
    assert math.degrees(figs[True].rms_attitude_error_last) < 10.0
