"""Tests of the compiled closed loop, the ``"rk4"`` engine (hedgedyn/simulation/rk4.py).

Oracles: the sampled closed loop computed by hand (:func:`conftest.closed_loop_by_hand`: the
PID law written out in NumPy, the plant's explicit rates integrated by SciPy's DOP853 at
rtol 1e-10, nothing of the engines or the controllers), a tight-tolerance IDAS run of the
``"sampled"`` engine, and the load pressure's definition :math:`P_L = \\tau/(J A)`. Where the
engine is compared with the ``"sampled"`` engine at its default tolerances, the tolerance is
IDAS's own error.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import closed_loop_by_hand, fuzzy_increments, raises

import hedgedyn as hd
from hedgedyn.control import PID, LawController, PIDGains
from hedgedyn.errors import SimulationError, UnsupportedControllerError
from hedgedyn.plant import IdasOptions
from hedgedyn.simulation.rk4 import compiled_loop, controller_law, simulate_rk4

REF = hd.paper.reference("top")


@pytest.fixture(scope="module")
def x0(arm):
    return hd.paper.initial_state("top", arm)


def _rk4(arm, ctrl, x0, t_final, **kw):
    return hd.simulate(arm, ctrl, REF, t_final=t_final, x0=x0, engine="rk4", **kw)


# ---------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("jit", [False, True])
@pytest.mark.parametrize("name", ["PID", "FPID"])
def test_rk4_equals_the_closed_loop_by_hand(arm, tuned, x0, name, jit) -> None:
    # the exact schedule: the oracle's increments are the Mamdani inference written out in NumPy
    ctrl = hd.paper.controller(name, arm, tuned=tuned, schedule_form="exact")
    schedule = fuzzy_increments(tuned) if name == "FPID" else None
    truth = closed_loop_by_hand(arm, tuned.gains.as_array(), REF, x0, 0.3, schedule=schedule)
    res = _rk4(arm, ctrl, x0, 0.3, jit=jit)
    assert res.stats["engine"] == "rk4" and res.stats["jit"] is jit
    assert res.stats["integrator"] == "rk4" and res.stats["substeps"] == 2
    assert res.stats["rhs_evals"] == 4 * 2 * 300
    np.testing.assert_array_equal(res.t, truth.t)
    # RK4 with 2 steps per 1 ms sample against DOP853 at rtol 1e-10: measured 1.0e-9 rad over
    # 0.3 s (and 1.2e-8 rad against tight IDAS over 2 s); 1e-7 rad bounds RK4's error.
    assert np.max(np.abs(res.q - truth.q)) < 1e-7
    # Voltages: Kd (e_k - e_{k-1}) / 1 ms turns 1e-9 rad into ~1e-6 V; measured 1.7e-7 V.
    np.testing.assert_allclose(res.u, truth.u, rtol=0, atol=1e-5)
    # Gains: the fuzzy schedule reads ec = de/dt (measured 4.8e-6 off for FPID; PID exact).
    np.testing.assert_allclose(res.gains, truth.gains, rtol=0, atol=1e-4)
    np.testing.assert_allclose(res.q_ref, truth.q_ref, rtol=0, atol=0)


def test_rk4_is_accurate_against_tight_idas(arm, tuned, x0) -> None:
    # A tight IDAS run is the reference; RK4 with 2 substeps per 1 ms sample was measured
    # 1.2e-8 rad off over 2 s (IDAS at its default rtol 1e-6: 3.4e-6 rad). 1.5 s is 1,501
    # samples: the compiled loop chains blocks of 1,000 samples, so the second block is checked.
    ctrl = hd.paper.controller("PID", arm, tuned=tuned)
    tight = IdasOptions(
        reltol=1e-10,
        atol_angle=1e-12,
        atol_velocity=1e-11,
        atol_torque=1e-8,
        atol_acceleration=1e-9,
    )

    class Tight:
        n_joints, n_states = arm.n_joints, arm.n_states

        def sampler(self, dt):
            return arm.sampler(dt, options=tight)

        unpack, equilibrium, outputs = arm.unpack, arm.equilibrium, arm.outputs

    truth = hd.simulate(Tight(), ctrl, REF, t_final=1.5, x0=x0, engine="sampled")
    fast = _rk4(arm, ctrl, x0, 1.5, substeps=2)
    assert np.max(np.abs(fast.q - truth.q)) < 1e-7
    np.testing.assert_allclose(fast.metrics().mae, truth.metrics().mae, rtol=1e-4)


def test_a_longer_run_starts_as_a_shorter_one(arm, tuned, x0) -> None:
    # Causality: the first 901 samples of a 1.5 s run (two chained blocks of the compiled
    # loop) are those of a 0.9 s run (one block), to the bit.
    ctrl = hd.paper.controller("PID", arm, tuned=tuned)
    long, short = _rk4(arm, ctrl, x0, 1.5), _rk4(arm, ctrl, x0, 0.9)
    np.testing.assert_array_equal(long.x[:901], short.x)
    np.testing.assert_array_equal(long.u[:901], short.u)


# ------------------------------------------------------------------- against the IDAS engine
@pytest.mark.parametrize("name", ["PID", "FPID"])
def test_compiled_idas_equals_the_sampled_engine(arm, tuned, x0, name) -> None:
    # integrator="idas": the same IDAS integrator at the same options, called from the
    # compiled loop instead of Python; the loops differ (CasADi law vs PID.step), so the
    # numbers agree to rounding amplified by IDAS's error control, not bit for bit.
    ctrl = hd.paper.controller(name, arm, tuned=tuned, schedule_form="exact")
    a = hd.simulate(arm, ctrl, REF, t_final=0.2, x0=x0, engine="sampled")
    b = _rk4(arm, ctrl, x0, 0.2, integrator="idas")
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.u, a.u, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(b.gains, a.gains, rtol=1e-9, atol=1e-9)
    assert b.stats["engine"] == "rk4" and b.stats["integrator"] == "idas"
    assert b.stats["substeps"] is None and b.stats["jit"] is False


def test_fpid_rk4_jit_tracks_the_sampled_engine(arm, tuned, x0) -> None:
    # Oracle: the Python loop with IDAS (rtol 1e-6, whose own error was 3.4e-6 rad over 2 s).
    ctrl = hd.paper.controller("FPID", arm, tuned=tuned, schedule_form="exact")
    a = hd.simulate(arm, ctrl, REF, t_final=0.5, x0=x0, engine="sampled")
    b = _rk4(arm, ctrl, x0, 0.5, jit=True)
    assert np.max(np.abs(b.q - a.q)) < 1e-5
    # The schedule's input ec is the error's backward difference / 1 ms: 1e-6 rad of
    # integrator difference moves it by 1e-3 rad/s, so the increments agree to a few percent
    # of the dKd universe (0.6, section 4.4.1), not to rounding.
    np.testing.assert_allclose(b.gains, a.gains, rtol=1e-3, atol=0.02)


def test_disturbance_is_applied(arm, tuned, x0) -> None:
    ctrl = hd.paper.controller("PID", arm, tuned=tuned)
    d = np.array([0.0, 0.0, 200.0, 0.0])
    a = hd.simulate(arm, ctrl, REF, t_final=0.1, x0=x0, disturbance=lambda t: d, engine="sampled")
    b = _rk4(arm, ctrl, x0, 0.1, disturbance=lambda t: d)
    # IDAS's error at rtol 1e-6 (1.1e-6 rad measured without the disturbance over 0.3 s)
    assert np.max(np.abs(b.q - a.q)) < 1e-6
    assert np.max(np.abs(a.q[:, 2] - x0[2] - (REF(a.t)[0][:, 2] - x0[2]))) > 1e-5
    truth = closed_loop_by_hand(arm, tuned.gains.as_array(), REF, x0, 0.1, disturbance=d)
    assert np.max(np.abs(b.q - truth.q)) < 1e-7


def test_signals_are_the_plants(arm, tuned, x0) -> None:
    ctrl = hd.paper.controller("PID", arm, tuned=tuned)
    res = _rk4(arm, ctrl, x0, 0.05)
    assert set(res.signals) == {"tau", "p_load", "flow_load"}
    np.testing.assert_array_equal(res.tau, res.x[:, 8:12])
    np.testing.assert_array_equal(res.qd, res.x[:, 4:8])
    # Oracle: P_L = tau / (J A), the pressure that makes the actuator's torque.
    for j, act in enumerate(arm.actuators.actuators):
        J = np.array([float(act.jacobian(q)) for q in res.q[:, j]])
        expected = res.tau[:, j] / (J * act.effective_area)
        np.testing.assert_allclose(res.signals["p_load"][:, j], expected, rtol=1e-12, atol=0)


# ---------------------------------------------------------------------------- any law
def test_a_law_controller_runs_on_the_arm(arm, tuned, x0) -> None:
    # The PID's DiscreteLaw wrapped as a user's LawController: the engine sees no PID.
    pid = hd.paper.controller("PID", arm, tuned=tuned)
    user = LawController(pid.discrete_law(), dt=1e-3, name="mine")
    res = _rk4(arm, user, x0, 0.1, jit=False)
    truth = closed_loop_by_hand(arm, tuned.gains.as_array(), REF, x0, 0.1)
    assert res.controller == "mine" and set(res.logs) == {"gains"}
    assert np.max(np.abs(res.q - truth.q)) < 1e-7
    np.testing.assert_allclose(res.u, truth.u, rtol=0, atol=1e-5)


def test_compiled_loop_is_cached_on_the_arm(arm, tuned) -> None:
    law = hd.paper.controller("PID", arm, tuned=tuned).discrete_law()
    a = compiled_loop(arm, law, 11, dt=1e-3, jit=False)
    assert compiled_loop(arm, law, 11, dt=1e-3, jit=False) is a
    assert compiled_loop(arm, law, 12, dt=1e-3, jit=False) is not a
    assert a.name_in() == ["xa0", "t", "r", "d", "m", "p"] and a.name_out() == ["xa", "log"]


@pytest.mark.parametrize("jit", [False, True])
@pytest.mark.parametrize("substeps", [1, 3, 5, 8, 11])
def test_substep_count_is_an_input_and_takes_that_many_rk4_steps(
    arm, tuned, x0, substeps, jit
) -> None:
    # Oracle: the logged inputs replayed through `substeps` classical RK4 steps per sample
    # written out in NumPy on the plant's explicit rates (nothing of the compiled loop).
    ctrl = hd.paper.controller("PID", arm, tuned=tuned)
    res = _rk4(arm, ctrl, x0, 0.02, substeps=substeps, jit=jit)
    assert res.stats["substeps"] == substeps
    assert res.stats["rhs_evals"] == 4 * substeps * 20
    f = arm.rates_function
    zero = np.zeros(arm.n_joints)

    def rate(x, u):
        return np.asarray(f(x, u, zero), dtype=float).ravel()

    h, x = 1e-3 / substeps, np.array(x0, dtype=float)
    for k in range(res.t.size - 1):
        for _ in range(substeps):
            k1 = rate(x, res.u[k])
            k2 = rate(x + 0.5 * h * k1, res.u[k])
            k3 = rate(x + 0.5 * h * k2, res.u[k])
            k4 = rate(x + h * k3, res.u[k])
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        # the same arithmetic up to the rates' common-subexpression order: measured ~1e-15
        scale = np.maximum(np.abs(res.x[k + 1]), 1.0)
        assert np.max(np.abs(x - res.x[k + 1]) / scale) < 1e-11, (k, substeps)


def test_one_compiled_loop_serves_every_substep_count_up_to_its_capacity(arm, tuned) -> None:
    from hedgedyn.simulation.rk4 import substep_capacity

    assert [substep_capacity(n) for n in (1, 2, 7, 8, 9, 16, 17)] == [8, 8, 8, 8, 16, 16, 32]
    law = hd.paper.controller("PID", arm, tuned=tuned).discrete_law()
    a = compiled_loop(arm, law, 5, dt=1e-3, substeps=2, jit=False)
    assert compiled_loop(arm, law, 5, dt=1e-3, substeps=7, jit=False) is a
    assert compiled_loop(arm, law, 5, dt=1e-3, substeps=9, jit=False) is not a
    # the loop's parameters: the law's, the plant's, then the substep count
    assert a.size1_in(5) == law.p.size + arm.structure.n_parameters + 1


def test_a_stiffer_perturbed_plant_reuses_the_nominal_loop(arm, tuned, x0) -> None:
    # the wrist's friction smoothed over 0.5 mm/s (the low end of its declared range) is a
    # stiffer plant: 7 RK4 substeps per sample (stable_substeps) where the nominal arm takes 2;
    # the count is an input of the compiled loop, so no new loop is built for it
    from hedgedyn.simulation.rk4 import stable_substeps

    lo, _ = arm.params.ranges["joint4.friction.smoothing_velocity"]
    stiff = arm.with_parameters({"joint4.friction.smoothing_velocity": lo})
    assert stable_substeps(stiff, x0, 1e-3) > stable_substeps(arm, x0, 1e-3) == 2
    ctrl = hd.paper.controller("PID", arm, tuned=tuned)
    _rk4(arm, ctrl, x0, 0.01)
    loops = dict(arm.structure.loops)
    res = _rk4(stiff, hd.paper.controller("PID", stiff, tuned=tuned), x0, 0.01)
    assert res.success and res.stats["substeps"] > 2
    assert dict(arm.structure.loops).keys() == loops.keys()


def test_controller_without_a_discrete_law_is_refused(arm, tuned) -> None:
    class Python:
        name, n_joints, dt = "python-only", 4, 1e-3

        def reset(self):
            pass

        def step(self, t, r, y):
            return np.zeros(4)

        def logged(self):
            return {}

    with raises(TypeError, match="discrete_law"):
        controller_law(Python())
    with raises(TypeError, match="python-only"):
        _rk4(arm, Python(), None, 0.01)

    class Wrong(Python):
        def discrete_law(self):
            return "a law"

    with raises(TypeError, match="must return a hedgedyn.control.DiscreteLaw") as info:
        _rk4(arm, Wrong(), None, 0.01)
    assert isinstance(info.value, UnsupportedControllerError)


# ---------------------------------------------------------------------------- failures
def test_leaving_the_stroke_raises_with_time(arm, tuned) -> None:
    ctrl = hd.paper.controller("PID", arm, tuned=tuned)
    with raises(SimulationError, match="outside its cylinder"):
        _rk4(arm, ctrl, np.zeros(12), 0.01)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t_final": 0.0105}, "whole number"),
        ({"dt": 2e-3}, "controller"),
        ({"integrator": "euler"}, "integrator"),
        ({"substeps": 0}, "substeps"),
        ({"integrator": "idas", "jit": True}, "IDAS cannot"),
        ({"jit": "yes"}, "jit must"),
    ],
)
def test_bad_options(arm, tuned, kwargs, match) -> None:
    ctrl = hd.paper.controller("PID", arm, tuned=tuned)
    opts = {"t_final": 0.01, "dt": 1e-3, **kwargs}
    with raises(ValueError, match=match):
        simulate_rk4(arm, ctrl, REF, **opts)
    with raises(ValueError, match=match):
        hd.simulate(arm, ctrl, REF, engine="rk4", **opts)


def test_joint_count_must_match(arm) -> None:
    ctrl = PID(PIDGains([1.0] * 3, [0.0] * 3, [0.0] * 3), dt=1e-3, u_max=1.0)
    with raises(ValueError, match="joints"):
        _rk4(arm, ctrl, None, 0.01)
