"""Tests of ``daimyo trajectory``."""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from daimyo_mdao.cli import main
from daimyo_mdao.components.trajectory.lf_model import LFCoefficients

BASE = LFCoefficients.from_paper("baseline")
KEYS = {"T", "p_in", "p_out", "q_in", "q_out", "v_in", "v_out", "omega_in", "omega_out",
        "thrust_integral", "objective", "feasible", "solve_time_s"}
COLUMNS = ("t,x,y,z,psi,phi,theta,vx,vy,vz,omega_x,omega_y,omega_z,T1,T2,delta1,delta2")


@pytest.fixture()
def lf_file(tmp_path):
    p = tmp_path / "lf.json"
    p.write_text(json.dumps(BASE.to_dict()))
    return p


def independent_lf_rhs(c):
    """The paper's Eqs. (rbd) and (forces) written out again, in DESIGN.md conventions."""

    def rot(psi, phi, th):
        rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
        rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
        ry = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
        return rz @ rx @ ry

    inertia = np.array([c["I_xx"], c["I_yy"], c["I_zz"]])

    def rhs(x, u):
        r = rot(*x[3:6])
        v = x[6:9]
        w = x[9:12]
        vl = r.T @ v
        s = np.linalg.norm(vl)
        t1, t2, d1, d2 = u
        f = r @ np.array([t1 + t2 - c["K_D"] * vl[0] * s, 0.0, -c["K_L"] * vl[2] * s])
        tau = np.array([c["K_phi"] * vl[0] * s * (d2 - d1), c["K_theta"] * vl[0] * s * (d1 + d2),
                        c["K_psi"] * vl[0] * s * (d2 - d1) + c["lT_y"] * (t2 - t1)])
        # omega = Ry^T Rx^T e_z psi' + Ry^T e_x phi' + e_y theta'  ->  solve for q'
        phi, th = x[4], x[5]
        m = np.column_stack([
            np.array([-np.sin(th) * np.cos(phi), np.sin(phi), np.cos(th) * np.cos(phi)]),
            np.array([np.cos(th), 0.0, np.sin(th)]),
            np.array([0.0, 1.0, 0.0]),
        ])
        qd = np.linalg.solve(m, w)
        acc = f / c["m"] - np.array([0, 0, 9.81])
        wd = (tau - np.cross(w, inertia * w)) / inertia
        return np.concatenate([v, qd, acc, wd])

    return rhs


def test_json_save_and_outside_round_trip(tmp_path, lf_file, capsys):
    out = tmp_path / "traj"
    status = main(["trajectory", "--lf-coefficients", str(lf_file), "--mission", "all",
                   "--json", "--save", str(out), "--plot", str(tmp_path / "fig.png")])
    assert status == 0
    cap = capsys.readouterr()
    rec = json.loads(cap.out)
    assert set(rec["missions"]) == {"cruise", "turn", "takeoff", "landing"}
    for m, r in rec["missions"].items():
        assert set(r) >= KEYS
        assert r["feasible"] is True
        assert len(r["q_in"]) == 3 and len(r["omega_out"]) == 3
    cr = rec["missions"]["cruise"]
    assert cr["T"] == pytest.approx(3.63, rel=0.05) and cr["v_in"][0] == pytest.approx(27.5, 0.05)
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    c = BASE.to_dict()
    rhs = independent_lf_rhs(c)
    for m in rec["missions"]:
        path = out / f"{m}.csv"
        assert path.read_text().splitlines()[0] == COLUMNS
        data = np.loadtxt(path, delimiter=",", skiprows=1)
        t, xi, u = data[:, 0], data[:, 1:13], data[:, 13:17]
        assert np.allclose(xi[0, 3:6], rec["missions"][m]["q_in"])
        sol = solve_ivp(lambda tt, x: rhs(x, np.array([np.interp(tt, t, u[:, k])
                                                          for k in range(4)])),
                        (0, t[-1]), xi[0], method="DOP853", rtol=1e-10, atol=1e-10,
                        t_eval=t[::40], max_step=t[-1] / 400)
        err = sol.y.T - xi[::40]
        assert np.abs(err[:, :3]).max() < 0.01, m
        assert np.abs(err[:, 3:6]).max() < 1e-3, m


@pytest.mark.parametrize("change, msg", [
    ({"m": -2.0}, "m must be > 0"),
    ({"K_L": float("nan")}, "not finite"),
    ({"K_theta": None}, "must be a number"),
])
def test_bad_coefficients(tmp_path, capsys, change, msg):
    p = tmp_path / "lf.json"
    p.write_text(json.dumps({**BASE.to_dict(), **change}))
    out = tmp_path / "never"
    assert main(["trajectory", "--lf-coefficients", str(p), "--save", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and msg in err and err.count("\n") == 1
    assert not out.exists()


def test_missing_unreadable_and_bad_choice(tmp_path, capsys):
    d = BASE.to_dict()
    del d["K_psi"]
    p = tmp_path / "lf.json"
    p.write_text(json.dumps(d))
    assert main(["trajectory", "--lf-coefficients", str(p)]) == 2
    assert "missing low-fidelity coefficient(s): K_psi" in capsys.readouterr().err
    assert main(["trajectory", "--lf-coefficients", str(tmp_path / "nope.json")]) == 2
    assert "cannot read" in capsys.readouterr().err
    p.write_text("[1, 2]")
    assert main(["trajectory", "--lf-coefficients", str(p)]) == 2
    assert "JSON object" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["trajectory", "--mission", "loop"])
    assert exc.value.code == 2
    assert main(["trajectory", "--design", "nosuch"]) == 2
    assert "unknown design preset" in capsys.readouterr().err


def test_table_output_single_mission(lf_file, capsys):
    assert main(["trajectory", "--lf-coefficients", str(lf_file), "--mission", "turn"]) == 0
    out = capsys.readouterr().out
    assert "turn" in out and "cruise" not in out


def test_design_preset_uses_aero_block(capsys):
    # geometry + AVL aero block for the baseline, then the cruise
    assert main(["trajectory", "--design", "baseline", "--mission", "cruise", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["lf_coefficients"]["K_L"] == pytest.approx(0.59, rel=0.05)
    assert rec["missions"]["cruise"]["feasible"] is True
