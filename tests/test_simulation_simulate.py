"""Tests of the one entry point of closed-loop runs, :func:`hedgedyn.simulate`
(hedgedyn/simulation/simulate.py): the engine as an option, the options each engine takes.

Oracles: a user's control law written here (a decoupled PD with gravity compensation, not a
PID), run on both engines, whose results must agree within the IDAS engine's error; the
engines' own tests check each against the loop by hand.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import raises

import hedgedyn as hd
from hedgedyn.control import DiscreteLaw, LawController, static_laws
from hedgedyn.errors import IncompleteRunError, SimulationError
from hedgedyn.simulation import DEFAULT_ENGINE, ENGINES, simulate

REF = hd.paper.reference("top")


@pytest.fixture(scope="module")
def pid(arm, tuned):
    return hd.paper.controller("PID", arm, tuned=tuned)


@pytest.fixture(scope="module")
def x0(arm):
    return hd.paper.initial_state("top", arm)


def _pd_with_gravity(arm) -> LawController:
    """u = Kp (q_ref - q) - Kd qd + G(q_ref) / k_u with k_u = 1e3 N m / V: a stateless law
    that logs its feedforward. Not a PID; built from the arm's CasADi gravity."""
    n = arm.n_joints
    s, t = ca.SX.sym("s", 0), ca.SX.sym("t")
    r, y, p = ca.SX.sym("r", 3 * n), ca.SX.sym("y", 3 * n), ca.SX.sym("p", 2)
    ff = arm.rigid_body.symbolic.gravity(r[:n]) / 1e3
    u = p[0] * (r[:n] - y[:n]) - p[1] * y[n : 2 * n] + ff
    law = DiscreteLaw(
        ca.Function("pd_g", [s, t, r, y, p], [u, s, ff]), [], [20.0, 0.5], {"feedforward": (n,)}
    )
    return LawController(law, dt=1e-3, name="PD+G")


SAMPLED_ENGINES = ("sampled", "rk4")  # the engines with a sampled (1 ms) controller
ALL_ENGINES = ("continuous", *SAMPLED_ENGINES)


def test_engines_and_default() -> None:
    # issue 11: the engine names scripts rely on; the default is the one-IDAS-call engine
    assert ENGINES == ("continuous", "sampled", "rk4") and DEFAULT_ENGINE == "continuous"
    assert hd.simulate is simulate


def test_default_engine_is_continuous(arm, pid, x0) -> None:
    res = simulate(arm, pid, REF, t_final=0.05, x0=x0)
    assert res.stats["engine"] == "continuous" and res.stats["solver"] == "IdasInterface"
    # the continuous law vs the 1 kHz one (the engines' own tests check each against an
    # oracle): the same motion to a small fraction of the tracking error
    b = simulate(arm, pid, REF, t_final=0.05, x0=x0, engine="sampled")
    assert np.max(np.abs(res.q - b.q)) < 0.05 * np.max(np.abs(b.error)) + 1e-9


def test_sampled_engine_and_rk4_agree(arm, pid, x0) -> None:
    a = simulate(arm, pid, REF, t_final=0.05, x0=x0, engine="sampled")
    b = simulate(arm, pid, REF, t_final=0.05, x0=x0, engine="rk4")
    assert a.stats["engine"] == "sampled" and "nsteps" in a.stats
    assert b.stats["engine"] == "rk4" and "nsteps" not in b.stats
    # IDAS at rtol 1e-6 against RK4 (error < 1e-8 rad): 1.1e-6 rad measured over 0.3 s.
    assert np.max(np.abs(a.q - b.q)) < 5e-6
    for res in (a, b):
        assert res.t.shape == (51,) and res.u.shape == (51, 4) and res.controller == "PID"
        assert set(res.logs) == {"gains"} and set(res.signals) == {"tau", "p_load", "flow_load"}


def test_a_users_law_runs_on_both_sampled_engines(arm, x0) -> None:
    ctrl = _pd_with_gravity(arm)
    a = simulate(arm, ctrl, REF, t_final=0.05, x0=x0, engine="sampled")
    b = simulate(arm, ctrl, REF, t_final=0.05, x0=x0, engine="rk4", jit=False)
    assert np.max(np.abs(a.q - b.q)) < 5e-6
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-3)  # Kp 20 V/rad x 5e-6 rad, Kd qd
    expected_ff = arm.rigid_body.gravity(REF.q0) / 1e3  # q_ref(0) = q0 (rest to rest)
    for res in (a, b):
        assert set(res.logs) == {"feedforward"} and res.controller == "PD+G"
        np.testing.assert_allclose(res.logs["feedforward"][0], expected_ff, rtol=1e-12, atol=1e-15)
        with raises(ValueError, match="does not log gains"):
            res.gains


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"engine": "idas"}, "engine must be one of"),  # names before issue 10
        ({"engine": "compiled"}, "engine must be one of"),
        (
            {"engine": "rk4", "progress": True},
            r"unknown option\(s\) \['progress'\] for engine 'rk4'",
        ),
        (
            {"engine": "sampled", "jit": True},
            r"unknown option\(s\) \['jit'\] for engine 'sampled'",
        ),
        ({"substeps": 4}, r"unknown option\(s\) \['substeps'\] for engine 'continuous'"),
        ({"measurement": lambda t, q: q}, "engine 'continuous' has no sensor models"),
        ({"integrator": "rk4"}, "unknown option"),
        ({"engine": "rk4", "colour": "red"}, r"\['colour'\]"),
        ({"engine": "rk4", "measurement": lambda t, q: q}, "needs a sensor model with a CasADi"),
    ],
)
def test_unknown_engine_and_options_are_rejected(arm, pid, kwargs, match) -> None:
    with raises(ValueError, match=match):
        simulate(arm, pid, REF, t_final=0.01, **kwargs)


@pytest.mark.parametrize("engine", ALL_ENGINES)
def test_failure_raises_or_returns_the_message(arm, pid, engine) -> None:
    # Simulink's zero initial state is outside the cylinders' strokes.
    with raises(SimulationError, match="outside its cylinder"):
        simulate(arm, pid, REF, t_final=0.01, x0=np.zeros(12), engine=engine)
    res = simulate(
        arm, pid, REF, t_final=0.01, x0=np.zeros(12), engine=engine, raise_on_failure=False
    )
    assert not res.success and "outside its cylinder" in res.message
    assert res.stats["engine"] == engine and res.controller == "PID"
    assert np.all(np.isfinite(res.q))
    # no metrics that read as perfect tracking (the run failed at its first sample)
    with raises(IncompleteRunError, match="did not finish.*outside its cylinder"):
        res.metrics()


def test_progress_bar_option(arm, pid, x0, capsys) -> None:
    res = simulate(arm, pid, REF, t_final=0.01, x0=x0, progress=True, engine="sampled")
    assert res.success and "PID" in capsys.readouterr().err


# ---------------------------------------------------------------------------- issue 16, item 10
@pytest.mark.parametrize("engine", ["sampled", "rk4", "continuous"])
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"disturbance": lambda t: np.zeros(3)}, r"disturbance\(t\) must return 4 torques"),
        ({"disturbance": lambda t: np.full(4, np.nan)}, r"disturbance\(t\) .*non-finite"),
        (
            {"reference": hd.kinematics.QuinticTrajectory(np.zeros(3), np.ones(3), 10.0)},
            r"reference\(t\) must return q of shape \(11, 4\) .* got shape \(11, 3\)",
        ),
        ({"t_final": 1e-9}, "t_final = 1e-09 s is shorter than one sample"),
    ],
    ids=["disturbance-shape", "disturbance-nan", "reference-3-joints", "t_final-tiny"],
)
def test_item10_bad_inputs_name_the_argument_before_casadi(
    arm, pid, x0, engine, kwargs, match
) -> None:
    # Before: "Error in Function::call for 'arm' [IdasInterface] ... residual function
    # failed", IDA_FIRST_RES_FAIL, "cannot reshape array of size 33 into shape (11,4)".
    options = {"reference": REF, "t_final": 0.01, **kwargs}
    ref = options.pop("reference")
    with raises(ValueError, match=match) as info:
        simulate(arm, pid, ref, x0=x0, dt=1e-3, engine=engine, **options)
    assert "Function::call" not in str(info.value) and "IDA_" not in str(info.value)


# ------------------------------------------------ the first sample that leaves physics
def _bang_law(arm, volts: float) -> LawController:
    """Full voltage towards the reference (smoothed over 1 mrad): pressures leave physics
    within 0.2 s, on every engine."""
    n = arm.n_joints
    t, r, y, p = ca.SX.sym("t"), ca.SX.sym("r", 3 * n), ca.SX.sym("y", 3 * n), ca.SX.sym("p")
    u = p * ca.tanh((r[:n] - y[:n]) / 1e-3)
    law = ca.Function("bang", [t, r, y, p], [u, ca.SX(0, 1)], ["t", "r", "y", "p"], ["u", "log"])
    discrete, continuous = static_laws(law, p=np.array([volts]), log_shapes={})
    return LawController(discrete, dt=1e-3, name="bang", continuous=continuous)


class _Bang:
    """The custom-controller tutorial's plain-Python controller, at 10 V."""

    name, n_joints, dt = "bang", 4, 1e-3

    def reset(self) -> None:
        pass

    def step(self, t, r, y):
        return 10.0 * np.sign(r[:4] - y[:4])

    def logged(self):
        return {}


def _first_failure(arm, ctrl, x0, engine, t_final, raise_on_failure):
    try:
        res = simulate(
            arm, ctrl, REF, t_final=t_final, x0=x0, engine=engine,
            raise_on_failure=raise_on_failure,
        )  # fmt: skip
    except SimulationError as exc:
        assert raise_on_failure
        return exc.time, str(exc)
    assert not raise_on_failure and not res.success
    assert res.t[-1] == pytest.approx(float(res.message.split("t = ")[1].split(" s")[0]))
    return float(res.t[-1]), res.message


@pytest.mark.timeout(300)
@pytest.mark.parametrize("engine", ["sampled", "rk4", "continuous"])
def test_item2_every_engine_reports_the_first_sample_that_leaves_physics(arm, x0, engine) -> None:
    ctrl = _bang_law(arm, 10.0)
    seen = {
        (t_final, mode): _first_failure(arm, ctrl, x0, engine, t_final, mode)
        for t_final in (0.3, 1.0, 2.5)
        for mode in (True, False)
    }
    times = {round(t, 9) for t, _ in seen.values()}
    messages = {m for _, m in seen.values()}
    assert len(times) == 1 and len(messages) == 1, seen  # whatever t_final and the mode
    t_fail = times.pop()
    assert 0 < t_fail < 0.3
    # it is the first: every sample before it is inside physics
    res = simulate(arm, ctrl, REF, t_final=round(t_fail - 1e-3, 3), x0=x0, engine=engine)
    assert res.success


@pytest.mark.timeout(120)
def test_item2_the_tutorials_python_controller_at_10_volts(arm, x0) -> None:
    # raise_on_failure=True reported a later cylinder end stop (t = 0.501 s) than the
    # load-pressure limit that raise_on_failure=False reported (t = 0.029 s)
    seen = {
        (t_final, mode): _first_failure(arm, _Bang(), x0, "sampled", t_final, mode)
        for t_final in (0.1, 1.0)
        for mode in (True, False)
    }
    assert len(set(seen.values())) == 1, seen
    t_fail, message = next(iter(seen.values()))
    assert t_fail == pytest.approx(0.029) and "load pressure" in message
