"""Tests of hedgedyn.paper.calibration: the fitting machinery against known answers.

The independent oracle of the fit is a synthetic PID row: MAE values produced by the public
path (``hd.simulate`` of a ``PID`` with gains and initial state chosen here), so the scales
that produced them are known; the calibration must recover them. Expected values of the
helpers are hand arithmetic from their definitions (cited per test); the end-to-end CLI test
checks the fit against the published PID row of Table 1 (``hedgedyn.paper.TABLE1``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import hedgedyn as hd
from hedgedyn.cli import main
from hedgedyn.control import PID, PIDGains
from hedgedyn.errors import InputError, PhysicsError
from hedgedyn.paper import calibration as cb

# Known scales of the synthetic rows: one per joint, spread over two decades, each chosen where
# the oracle run stays physical on the default arm (every engine stops a run at the first
# sample outside physics with PhysicsError), at least a factor 2.9 from the nearest failing
# scale. One-joint scans (the other joints at the tuned gains; rk4; C_ip = 1e-14 m^3/(s Pa) on
# joints 2-4, issue 12) put joint 2 into its lower stroke end (1.05 rad) for scales of about
# 0.05-0.17, joint 3 into its upper one (-0.7 rad) for about 0.007-0.07, and load pressures
# beyond the supply pressure above about 3 (joint 1), 5 (joint 2) and 10 (joints 3 and 4); so
# joints 2 and 3 sit above their bands. At these scales each joint's MAE is monotone in its
# scale (locally MAE ~ s^-0.4 for joint 4 to s^-1.4 for joint 2), so the fit is well posed; the
# synthetic MAE row is 0.0345, 0.0280, 0.0128, 0.133 rad, of the order of the paper's PID row.
KNOWN_SCALE = np.array([3e-3, 0.5, 0.3, 0.05])
# A coarse scan (2 points per decade over 1e-4..1) keeps the tests to about 140 runs per fit.
COARSE = np.logspace(-4.0, 0.0, 9)


@pytest.fixture(scope="module")
def arm():
    return hd.HydraulicArm.default()


@pytest.fixture(scope="module")
def tuned(arm):
    return hd.paper.base_gains("top", arm)


def _synthetic_mae(arm, tuned, scale, x0):
    """MAE row of a PID with known gains, through the public API only."""
    g = tuned.gains
    gains = PIDGains(kp=g.kp * scale, ki=g.ki * scale, kd=g.kd * scale)
    pid = PID(gains, dt=1e-3, u_max=arm.rated_voltage)
    res = hd.simulate(arm, pid, hd.paper.reference("top"), x0=x0, engine="rk4")
    return res.metrics().mae


def test_scaled_gains_definition(tuned):
    # Definition (module docstring): Kp = s Kp_t, Ki = c_i s Ki_t, Kd = c_d s Kd_t.
    s = np.array([0.5, 2.0, 1.0, 0.1])
    g = cb.scaled_gains(tuned.gains, s, cb.Setup(integral_ratio=0.25, derivative_ratio=4.0))
    t = tuned.gains
    np.testing.assert_allclose(g.kp, t.kp * s, rtol=1e-15)
    np.testing.assert_allclose(g.ki, t.ki * s * 0.25, rtol=1e-15)
    np.testing.assert_allclose(g.kd, t.kd * s * 4.0, rtol=1e-15)
    with pytest.raises(InputError, match="scale"):
        cb.scaled_gains(tuned.gains, [1.0, 1.0, 1.0])
    with pytest.raises(InputError, match="scale"):
        cb.scaled_gains(tuned.gains, [1.0, 0.0, 1.0, 1.0])


@pytest.mark.parametrize("bad", [{"offset": -0.1}, {"integral_ratio": np.nan}, {"offset": "1"}])
def test_setup_rejects_bad_values(bad):
    with pytest.raises(InputError):
        cb.Setup(**bad)


def test_offset_state_moves_towards_zero_within_strokes(arm):
    # Eq. (6) starts at q0 = (0, 2.1, -2.1, -1.1) rad (PRINTED_COEFFICIENTS["top"][0]); the
    # strokes of joints 2 and 3 are [1.05, 2.2] and [-2.41, -0.7] rad (HydraulicArm.
    # stroke_limits), so the point nearest zero inside them (margin 0.02 rad) is
    # (0, 1.07, -0.72, 0): 0.1 rad towards it gives (0, 2.0, -2.0, -1.0); 3 rad reaches it.
    for offset, q in ((0.0, [0.0, 2.1, -2.1, -1.1]), (0.1, [0.0, 2.0, -2.0, -1.0])):
        x = cb.offset_state("top", arm, offset)
        np.testing.assert_allclose(x[:4], q, atol=1e-12)
        np.testing.assert_array_equal(x[4:8], 0.0)  # at rest
    x = cb.offset_state("top", arm, 3.0)
    np.testing.assert_allclose(x[:4], [0.0, 1.07, -0.72, 0.0], atol=1e-12)
    # offset 0 is the reproduction's start (hedgedyn.paper.initial_state, "rest")
    np.testing.assert_allclose(
        cb.offset_state("top", arm, 0.0), hd.paper.initial_state("top", arm), rtol=1e-12
    )
    with pytest.raises(InputError, match="offset"):
        cb.offset_state("top", arm, -1.0)


def test_crossings_of_a_power_law_are_exact():
    # values = grid**-1 crosses target 0.05 at grid = 20 exactly: log-log interpolation is
    # exact for a power law; NaN (a failed run) next to a point gives no crossing there.
    grid = np.logspace(0.0, 3.0, 7)
    np.testing.assert_allclose(cb._crossings(grid, 1.0 / grid, 0.05), [20.0], rtol=1e-12)
    vals = 1.0 / grid
    vals[2:4] = np.nan  # grid[2] = 10 and grid[3] = 31.6 failed: the crossing is lost
    assert cb._crossings(grid, vals, 0.05) == []


def test_failed_run_gets_the_failed_residual(arm, tuned):
    # Every scale at 1e-2: joint 3 overshoots past its stroke's upper end -0.7 rad at about
    # t = 9.0 s (inside its end-stop band of scales 0.007-0.07, see KNOWN_SCALE), so the run
    # stops with PhysicsError and fails.
    model = cb.PidRowModel(arm, "top", cb.Setup(), tuned)
    x = np.full(4, np.log(1e-2))
    np.testing.assert_array_equal(model.residual(x, cb.PAPER_PID_MAE), cb.FAILED_RESIDUAL)
    assert "stroke" in model.message(x)
    assert model.mae(x) is None


def test_scan_holds_the_other_joints_where_their_run_is_physical(arm, tuned):
    # From 0.5 rad off the start the tuned gains drive a cylinder beyond the supply pressure
    # within about 0.02 s (joint 4's load pressure below -16 MPa; oracle: the public hd.simulate
    # raises PhysicsError). The one-joint scan must then hold the other joints at the largest
    # grid scale below 1 whose run succeeds, not at the tuned gains (where every scan run
    # would fail, whatever the scanned joint does).
    x0 = cb.offset_state("top", arm, 0.5)
    pid = PID(tuned.gains, dt=1e-3, u_max=arm.rated_voltage)
    with pytest.raises(PhysicsError, match="pressure"):
        hd.simulate(arm, pid, hd.paper.reference("top"), x0=x0, engine="rk4")
    model = cb.PidRowModel(arm, "top", cb.Setup(offset=0.5), tuned)
    base = cb._scan_base(model, 4, COARSE)
    assert base < 1.0 and base in COARSE
    assert model.mae(np.full(4, np.log(base))) is not None
    for s in COARSE[(base < COARSE) & (COARSE < 1.0)]:
        assert model.mae(np.full(4, np.log(s))) is None
    # from the trajectory's start the tuned gains' run is physical: the base stays 1
    assert cb._scan_base(cb.PidRowModel(arm, "top", cb.Setup(), tuned), 4, COARSE) == 1.0


def test_calibration_recovers_known_scales(arm, tuned):
    # Oracle: the scales that produced the synthetic row (KNOWN_SCALE), from rest on the
    # trajectory (hd.paper.initial_state). MAE is smooth and monotone in each scale near
    # these values, so the fit must return them to well under 1 %.
    x0 = hd.paper.initial_state("top", arm)
    target = _synthetic_mae(arm, tuned, KNOWN_SCALE, x0)
    cal = cb.calibrate(arm, "top", target=target, tuned=tuned, profile=False, scan_grid=COARSE)
    assert cal.fitted
    np.testing.assert_allclose(cal.scale, KNOWN_SCALE, rtol=1e-3)
    np.testing.assert_allclose(cal.mae, target, rtol=1e-3)
    assert cal.unique
    # every start that reached an exact fit found the same scales
    for s in cal.starts:
        if s.cost < 1e-6:
            np.testing.assert_allclose(np.exp(s.log_scale), KNOWN_SCALE, rtol=1e-3)
    # moved to the known scales exactly, the calibration's PID gives the synthetic row
    at = cb.at_solution(cal, np.log(KNOWN_SCALE), arm, tuned=tuned)
    np.testing.assert_allclose(at.mae, target, rtol=1e-12)
    np.testing.assert_allclose(at.gains.kp, tuned.gains.kp * KNOWN_SCALE, rtol=1e-12)


def test_calibration_recovers_scales_with_offset_and_pd(arm, tuned):
    # Same oracle with another set-up: a PD (integral ratio 0) from 0.1 rad off the start.
    # These scales keep the oracle run physical with a margin: each one alone times 1/3 or 3
    # still gives a run inside the strokes and pressures (checked on the default arm).
    setup = cb.Setup(offset=0.1, integral_ratio=0.0)
    x0 = cb.offset_state("top", arm, 0.1)
    scale = np.array([0.05, 0.5, 1.0, 0.5])
    g = tuned.gains
    pid = PID(PIDGains(g.kp * scale, 0.0 * g.ki, g.kd * scale), dt=1e-3, u_max=10.0)
    target = hd.simulate(arm, pid, hd.paper.reference("top"), x0=x0, engine="rk4").metrics().mae
    cal = cb.calibrate(
        arm, "top", setup, target=target, tuned=tuned, profile=False, scan_grid=COARSE
    )
    assert cal.fitted
    np.testing.assert_allclose(cal.scale, scale, rtol=1e-3)
    np.testing.assert_array_equal(cal.gains.ki, 0.0)


def test_calibration_is_deterministic(arm, tuned):
    x0 = hd.paper.initial_state("top", arm)
    # a target 10 % above the synthetic row: not an exact-recovery case, so the solver takes
    # several steps; the solution is 7-20 % below KNOWN_SCALE, still far from any end stop
    target = _synthetic_mae(arm, tuned, KNOWN_SCALE, x0) * 1.1
    kw = {"target": target, "tuned": tuned, "profile": False, "scan_grid": COARSE}
    a = cb.calibrate(arm, "top", max_starts=1, **kw)
    b = cb.calibrate(arm, "top", max_starts=1, **kw)
    np.testing.assert_array_equal(a.log_scale, b.log_scale)
    np.testing.assert_array_equal(a.mae, b.mae)
    assert [s.nfev for s in a.starts] == [s.nfev for s in b.starts]


def test_calibrate_rejects_bad_input(arm, tuned):
    with pytest.raises(InputError, match="target"):
        cb.calibrate(arm, target=[0.1, 0.1, -0.1, 0.1], tuned=tuned)
    with pytest.raises(InputError, match="scan_grid"):
        cb.calibrate(arm, tuned=tuned, scan_grid=[1.0, 0.1])


def test_predict_refuses_an_unfitted_calibration(arm, tuned):
    cal = cb.Calibration(
        case="top",
        setup=cb.Setup(),
        target=cb.PAPER_PID_MAE,
        log_scale=np.zeros(4),
        gains=tuned.gains,
        x0=hd.paper.initial_state("top", arm),
        mae=None,
        residual=np.full(4, cb.FAILED_RESIDUAL),
        starts=(),
        solutions=(),
        scan={},
    )
    p = cb.predict(cal, arm, tuned=tuned)
    assert p.runs == {} and p.tuned is None
    assert set(p.failed) == set(cb.PREDICTED)


def test_cli_calibrate_fits_the_paper_pid_row(tmp_path, capsys):
    # End to end: `hedgedyn calibrate` must reproduce the published PID MAE row (Table 1:
    # 0.082699, 0.031882, 0.038149, 0.027114 rad) to 0.1 %, and say what was fitted.
    out = tmp_path / "cal.json"
    code = main(["calibrate", "--quick", "--json", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "FITTED" in text and "PREDICTED" in text
    assert max(len(line) for line in text.splitlines()) <= 100  # a terminal's width
    data = json.loads(out.read_text())
    prim = data["primary"]
    assert prim["fitted"] is True
    np.testing.assert_allclose(
        prim["runs"]["PID"]["mae"], hd.paper.TABLE1["PID"]["mae"], rtol=1e-3
    )
    assert data["family"] == [] and data["equivalent_pid"] == {}
    assert set(prim["runs"]) == {"PID", "FPID", "ANFIS-PID expert"}
    assert "not run" in prim["failed"]["ANFIS-PID optimised"]
