"""Tests of ``daimyo fly``."""

import json

import numpy as np
import pytest

from daimyo_mdao.cli import main
from daimyo_mdao.components.design import TUNED_GAINS

MISSION_KEYS = {"success", "n_failed", "rms_position_error", "max_position_error",
                "rms_attitude_error", "thrust_integral_mean", "thrust_integral_std"}


@pytest.mark.parametrize("argv, message", [
    (["fly", "--samples", "0"], "--samples"),
    (["fly", "--gains", "missing.json"], "cannot read"),
    (["fly", "--design", "nonsense"], "unknown design preset"),
    (["fly", "--tune-iterations", "-1"], "--tune-iterations"),
])
def test_bad_input_exits_2_and_writes_nothing(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv + ["--save", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and message in err
    assert not (tmp_path / "out").exists()


def test_plot_path_must_not_be_a_folder(tmp_path, capsys):
    assert main(["fly", "--plot", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_deterministic_baseline_flight(tmp_path, capsys):
    # the paper's trajectory-figure setting: no stochasticity, one flight per mission
    out = tmp_path / "runs"
    argv = ["fly", "--design", "baseline", "--gains", "paper", "--no-disturbances", "--json",
            "--save", str(out), "--plot", str(tmp_path / "fig.png")]
    rc = main(argv)
    captured = capsys.readouterr()
    rec = json.loads(captured.out)                      # exactly one JSON object on stdout
    assert set(rec["missions"]) == {"cruise", "turn", "takeoff", "landing"}
    for m in rec["missions"].values():
        assert set(m) == MISSION_KEYS
    assert set(rec["gains"]) == {"kq_p", "kq_d", "kq_i", "kp_p", "kp_d", "kp_i"}
    assert rec["gains"]["kq_p"] == pytest.approx(1508.0752)
    assert rc == (0 if rec["success"] else 1)
    if rec["success"]:
        total = sum(m["thrust_integral_mean"] for m in rec["missions"].values())
        assert rec["mean"] == pytest.approx(total)
        assert rec["variance"] == pytest.approx(0.0, abs=1e-12)
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    header = (out / "cruise.csv").read_text().splitlines()[0]
    assert header == ("sample,t,x,y,z,psi,phi,theta,vx,vy,vz,omega_x,omega_y,omega_z,"
                      "T1,T2,delta1,delta2")
    data = np.loadtxt(out / "cruise.csv", delimiter=",", skiprows=1)
    assert np.all(data[:, 0] == 0) and data[0, 1] == 0.0
    assert np.all(np.diff(data[:, 1]) > 0)


def test_a_first_flight_flies(capsys):
    # what a newcomer types first: the project's tuned gains, 16 samples, disturbances
    rc = main(["fly", "--design", "baseline", "--json"])
    rec = json.loads(capsys.readouterr().out)
    assert rec["samples"] == 16 and rec["disturbances"]
    assert rec["gains"] == pytest.approx(dict(TUNED_GAINS))
    assert rec["success"] and rc == 0, {m: v["n_failed"] for m, v in rec["missions"].items()}


def test_help_documents_gain_sets_and_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["fly", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "'tuned' (default)" in text and "'paper'" in text
    assert "0 every flight flew, 1 a flight" in text and "2 bad input" in text
