"""The flights figure from synthetic flights: median sample, band, crashes, absolute elevons."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.colors import to_hex

from daimyo_mdao import plot_style
from daimyo_mdao.components.constants import ActuatorLimits
from daimyo_mdao.components.trajectory.reference import ReferenceTrajectory
from daimyo_mdao.design_labels import COMPONENT_COLORS, FAILED_COLOR
from daimyo_mdao.problems import figures

K, S = 51, 5
CRASH = {0: 30, 3: 12}                # failed sample -> last recorded step
THRUST = [9.0, 5.0, 3.0, 7.0, 4.0]     # per-sample thrust integral (failed ones NaN)


def _reference(name, rng):
    t = np.linspace(0.0, 2.0, 41)
    xi = rng.normal(size=(41, 12)) * 0.1
    xi[:, 6] = 12.0                    # forward flight
    u = np.column_stack([np.full(41, 3.0), np.full(41, 3.2), np.full(41, 0.01),
                         np.full(41, -0.02)])
    return ReferenceTrajectory(mission=name, t=t, xi=xi, u=u, acc=np.zeros((41, 3)),
                               omega_dot=np.zeros((41, 3)), T=2.0, thrust_integral=12.4)


def _flights(missions=2, all_fail=False, seed=0):
    rng = np.random.default_rng(seed)
    t = [np.linspace(0.0, 2.0, K) for _ in range(missions)]
    xi = [rng.normal(size=(S, 1, K, 12)) for _ in range(missions)]
    u = [rng.normal(size=(S, 1, K, 4)) * 0.05 for _ in range(missions)]
    success = np.ones((missions, S, 1), bool)
    crash_time = np.full((missions, S, 1), np.nan)
    crash = dict(CRASH) if not all_fail else {s: 5 + 4 * s for s in range(S)}
    for m in range(missions):
        for s, k in crash.items():
            xi[m][s, 0, k + 1:] = np.nan
            u[m][s, 0, k + 1:] = np.nan
            success[m, s, 0] = False
            crash_time[m, s, 0] = t[m][k]
    thrust = np.array(THRUST)[None, :, None] * np.ones((missions, 1, 1))
    thrust[~success] = np.nan
    return SimpleNamespace(success=success, crash_time=crash_time, thrust_integral=thrust,
                           t=t, xi=xi, u=u)


@pytest.fixture
def captured(monkeypatch):
    figs = []
    monkeypatch.setattr(plot_style, "save_figure",
                        lambda fig, path, **kw: figs.append(fig) or [path])
    return figs


def test_median_sample_band_and_crashes():
    rng = np.random.default_rng(1)
    refs = [_reference("cruise", rng), _reference("turn", rng)]
    res = _flights()
    data = figures.flight_figure_data(refs, res, label="D2")
    assert data.label == "D2" and not data.elevons_absolute
    for j, m in enumerate(data.missions):
        # flown samples 1, 2, 4 with thrust 5, 3, 4: the median is sample 4 (4.0)
        np.testing.assert_array_equal(m.median_xi, res.xi[j][4, 0])
        np.testing.assert_array_equal(m.median_u, res.u[j][4, 0])
        flown = res.xi[j][[1, 2, 4], 0]
        np.testing.assert_allclose(m.low_xi, flown.min(axis=0))
        np.testing.assert_allclose(m.high_xi, flown.max(axis=0))
        assert (m.n_samples, m.n_flown, m.solid) == (S, 3, "median")
        np.testing.assert_allclose(m.crash_t, [res.t[j][30], res.t[j][12]])
        np.testing.assert_array_equal(m.crash_xi[1], res.xi[j][3, 0, 12])
        np.testing.assert_array_equal(m.crash_u[0], res.u[j][0, 0, 30])
        # the reference as it is, its Euler angles unwrapped
        np.testing.assert_array_equal(m.ref_u, refs[j].u)
        np.testing.assert_allclose(m.ref_xi[:, 3:6], np.unwrap(refs[j].xi[:, 3:6], axis=0))


def test_reference_elevons_absolute_with_the_trim():
    rng = np.random.default_rng(2)
    refs = [_reference("cruise", rng)]
    trims = [np.linspace(0.05, 0.07, 41)]
    data = figures.flight_figure_data(refs, _flights(1), label="baseline", trims=trims)
    m = data.missions[0]
    assert data.elevons_absolute
    np.testing.assert_allclose(m.ref_u[:, 2], refs[0].u[:, 2] + trims[0])
    np.testing.assert_allclose(m.ref_u[:, 3], refs[0].u[:, 3] + trims[0])
    np.testing.assert_array_equal(m.ref_u[:, :2], refs[0].u[:, :2])


def test_reference_trims_use_the_body_frame_velocity():
    """Pitch theta, level flight at V: body air velocity (V cos, 0, V sin), alpha = -theta."""
    theta = np.linspace(-0.3, 0.4, 7)
    xi = np.zeros((7, 12))
    xi[:, 5] = theta
    xi[:, 6] = 15.0
    ref = SimpleNamespace(xi=xi)

    class Controller:
        def trim_deflection(self, v_loc):
            return np.arctan2(-v_loc[2], v_loc[0])

    (alpha,) = figures.reference_trims([ref], Controller())
    np.testing.assert_allclose(alpha, -theta, atol=1e-12)


def test_record_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    refs = [_reference("cruise", rng), _reference("landing", rng)]
    limits = ActuatorLimits(thrust_min=0.5, thrust_max=20.0, elevon=math.radians(12))
    data = figures.flight_figure_data(refs, _flights(), label="D1",
                                      trims=[np.full(41, 0.1)] * 2, limits=limits)
    path = data.save(tmp_path / "flights_D1.png")
    assert path.name == "flights_D1.npz" and path.stat().st_size < 200_000
    back = figures.FlightFigureData.load(path)
    assert (back.label, back.elevons_absolute, back.limits) == ("D1", True, limits)
    for a, b in zip(data.missions, back.missions):
        assert (a.mission, a.n_samples, a.n_flown, a.solid) == (
            b.mission, b.n_samples, b.n_flown, b.solid)
        for key in ("t", "median_xi", "low_u", "ref_u", "crash_t", "crash_xi"):
            np.testing.assert_allclose(getattr(b, key), getattr(a, key), rtol=1e-6,
                                       atol=1e-6, equal_nan=True)


def test_drawn_figure_labels_lines_and_marks(tmp_path, captured):
    rng = np.random.default_rng(4)
    refs = [_reference("cruise", rng), _reference("turn", rng)]
    res = _flights()
    data = figures.flight_figure_data(refs, res, label="D3", trims=[np.full(41, 0.08)] * 2)
    figures.draw_flights(data, tmp_path / "flights_D3.png")
    (fig,) = captured
    axes = np.array(fig.axes).reshape(len(figures.ROWS), 2)
    assert fig._suptitle.get_text() == "D3: flights in the reality emulator"
    # the column titles count the samples, none repeats the legend
    assert [ax.get_title() for ax in axes[0]] == ["cruise: 3/5 samples flew",
                                                 "turn: 3/5 samples flew"]
    assert all("dashed" not in ax.get_title() for ax in axes.flat)
    assert [ax.get_ylabel() for ax in axes[:, 0]] == [r[0] for r in figures.ROWS]
    assert all(ax.get_ylabel().endswith("]") for ax in axes[:, 0])
    legend = [t.get_text() for t in fig.legends[0].texts]
    assert "reference (low fidelity; elevons: trim + deviation)" in legend
    assert "crash of a failed sample" in legend
    for r, (_, cols, scale, is_input, _) in enumerate(figures.ROWS):
        for j in range(2):
            ax = axes[r, j]
            solid = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
            crosses = [ln for ln in ax.lines if ln.get_marker() == "x"]
            assert len(solid) == len(cols) and len(crosses) == len(cols)
            src = res.u[j] if is_input else res.xi[j]
            for i, col in enumerate(cols):
                np.testing.assert_allclose(solid[i].get_ydata(), src[4, 0, :, col] * scale)
                assert len(crosses[i].get_xdata()) == 2
            # colour-blind-safe component colours, no yellow
            for ln in solid + crosses:
                assert to_hex(ln.get_color()).upper() in COMPONENT_COLORS
    # elevons: the dashed reference is absolute (LF deviation + trim), in degrees
    dashed = [ln for ln in axes[4, 0].lines if ln.get_linestyle() == "--"]
    np.testing.assert_allclose(dashed[0].get_ydata(), np.degrees(refs[0].u[:, 2] + 0.08))
    assert FAILED_COLOR == "#000000"


def test_no_sample_flew_draws_the_longest_failed(tmp_path, captured):
    rng = np.random.default_rng(5)
    res = _flights(1, all_fail=True)
    data = figures.flight_figure_data([_reference("takeoff", rng)], res, label="baseline")
    m = data.missions[0]
    assert (m.solid, m.n_flown) == ("longest failed", 0)
    np.testing.assert_array_equal(m.median_xi, res.xi[0][S - 1, 0])  # crashes last
    assert np.isnan(m.low_xi).all() and m.crash_t.size == S
    figures.draw_flights(data, tmp_path / "f.png")
    title = captured[0].axes[0].get_title()
    assert title.startswith("takeoff: 0/5 samples flew") and "longest failed" in title


def test_design_trims_follow_the_controllers_trim_schedule():
    """At the operating point's angle of attack the trim is delta_star; off it the slope acts."""
    from daimyo_mdao.components.trajectory.lf_model import LFCoefficients

    coefficients = LFCoefficients(m=1.0, I_xx=0.01, I_yy=0.02, I_zz=0.03, lT_y=0.2, K_L=0.5,
                                  K_D=0.05, K_phi=0.02, K_theta=0.03, K_psi=0.01)
    aero = {"delta_star": 0.07, "alpha_star": 0.10, "incidence": 0.02, "trim_slope": -0.5}
    theta = np.array([-0.08, -0.03, -0.13])        # alpha = -theta: 0.08 (trim), 0.03, 0.13
    xi = np.zeros((3, 12))
    xi[:, 5] = theta
    xi[:, 6] = 15.0                                # well above the fade-in speeds
    (trim,) = figures.design_trims([SimpleNamespace(xi=xi)], coefficients, aero)
    np.testing.assert_allclose(trim, 0.07 - 0.5 * (-theta - 0.08), atol=1e-12)
