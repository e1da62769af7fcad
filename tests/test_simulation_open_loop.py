"""Tests of open-loop runs (hedgedyn/simulation/open_loop.py): given inputs, no controller.

Oracles: the plant's explicit rates with the input held, integrated by SciPy's DOP853 at
rtol 1e-10 (the whole-trajectory comparisons with Radau and Pinocchio in the loop are in
tests/test_pinocchio_loop.py), and the result layout the closed-loop runs share.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import raises
from scipy.integrate import solve_ivp

import hedgedyn as hd
from hedgedyn.errors import SimulationError
from hedgedyn.plant import IdasOptions
from hedgedyn.simulation import SimulationResult, simulate_open_loop

Q_START = np.array([0.0, 2.1, -2.1, -1.1])
DT = 1e-3


@pytest.fixture(scope="module")
def start(arm):
    return arm.equilibrium(Q_START)


def _held(arm, t, u, x0, tau_d=None):
    xs = [np.array(x0, dtype=float)]
    for k in range(t.size - 1):
        sol = solve_ivp(
            lambda _t, y, uk=u[k]: arm.rates(y, uk, tau_d),
            (t[k], t[k + 1]),
            xs[-1],
            method="DOP853",
            rtol=1e-10,
            atol=1e-12,
        )
        xs.append(sol.y[:, -1])
    return np.array(xs)


def test_open_loop_equals_scipy_with_the_input_held(arm, start) -> None:
    x0, u0 = start
    t = np.arange(51) * DT
    u = u0 + 0.5 * np.sin(2 * np.pi * np.outer(t, [2.0, 3.0, 4.0, 5.0]))
    d = np.array([0.0, 30.0, -20.0, 5.0])
    res = simulate_open_loop(arm, t, u, x0=x0, disturbance=d)
    assert hd.simulate_open_loop is simulate_open_loop
    truth = _held(arm, t, u, x0, d)
    # IDAS at its default tolerances (rtol 1e-6) restarts at every sample: measured 1e-7 rad,
    # and 1.2e-4 (velocities) and 5e-5 (torques) of each state's largest magnitude.
    np.testing.assert_allclose(res.q, truth[:, :4], rtol=0, atol=1e-6)
    excess = np.abs(res.x - truth) / (5e-4 * np.abs(truth).max(axis=0) + 1e-6)
    assert excess.max() <= 1.0, excess.max()
    assert np.max(np.abs(res.q[-1] - Q_START)) > 1e-5  # it moved


def test_result_layout(arm, start) -> None:
    x0, u0 = start
    t = np.arange(11) * DT
    u = np.tile(u0, (10, 1))  # N - 1 rows: the last one is repeated
    res = simulate_open_loop(arm, t, u, x0=x0)
    assert isinstance(res, SimulationResult) and res.success and res.message == ""
    assert res.q_ref is None and res.qd_ref is None and dict(res.logs) == {}
    assert res.controller == "" and res.stats["engine"] == "open-loop"
    assert res.stats["samples"] == 10
    assert res.u.shape == (11, 4) and np.array_equal(res.u[-1], res.u[-2])
    assert set(res.signals) == {"tau", "p_load", "flow_load"} and res.tau.shape == (11, 4)
    np.testing.assert_array_equal(res.x[0], x0)
    with raises(ValueError, match="no reference"):
        res.metrics()


def test_disturbance_shapes_are_equivalent(arm, start) -> None:
    x0, u0 = start
    t = np.arange(6) * DT
    u = np.tile(u0, (6, 1))
    d = np.array([0.0, 100.0, 0.0, 0.0])
    a = simulate_open_loop(arm, t, u, x0=x0, disturbance=d)
    b = simulate_open_loop(arm, t, u, x0=x0, disturbance=np.tile(d, (6, 1)))
    np.testing.assert_array_equal(a.x, b.x)
    c = simulate_open_loop(arm, t, u, x0=x0)
    assert not np.array_equal(a.x, c.x)


def test_failure_raises_or_returns_what_was_simulated(arm, start) -> None:
    x0, u0 = start
    t = np.arange(6) * DT
    u = np.tile(u0 + 5.0, (6, 1))
    opts = IdasOptions(max_num_steps=1, jit=False)
    # the time IDAS reached inside the first sample, and its words
    with raises(SimulationError, match=r"t = [0-9.e+-]+ s: IDAS: mxstep steps") as info:
        simulate_open_loop(arm, t, u, x0=x0, options=opts)
    assert 0 < info.value.time < DT
    res = simulate_open_loop(arm, t, u, x0=x0, options=opts, raise_on_failure=False)
    assert not res.success and f"t = {info.value.time:g} s" in res.message
    assert res.t.shape == (1,) and res.x.shape == (1, 12)


@pytest.mark.parametrize(
    ("t", "u", "kwargs", "match"),
    [
        ([0.0, 1.0], np.zeros((1, 3)), {}, "u must"),
        ([0.0, 0.1, 0.3], np.zeros((3, 4)), {}, "uniform"),
        ([0.0], np.zeros((1, 4)), {}, "at least 2 times"),
        ([[0.0, 1.0]], np.zeros((1, 4)), {}, "1-D"),
        ([0.0, np.nan], np.zeros((1, 4)), {}, "t must be finite"),
        ([1.0, 0.0], np.zeros((1, 4)), {}, "increasing"),
        ([0.0, 1e-3], np.full((2, 4), np.inf), {}, "u must be finite"),
        ([0.0, 1e-3], np.zeros((3, 4)), {}, r"u must have shape \(1 or 2, 4\)"),
        ([0.0, 1e-3], np.zeros((2, 4)), {"disturbance": np.full(4, np.nan)}, "disturbance must"),
        ([0.0, 1e-3], np.zeros((2, 4)), {"disturbance": np.zeros(3)}, "disturbance must"),
        ([0.0, 1e-3], np.zeros((2, 4)), {"x0": np.zeros(11)}, "x0 must"),
        ([0.0, 1e-3], np.zeros((2, 4)), {"x0": np.full(12, np.nan)}, "x0 must"),
    ],
)
def test_bad_input_raises(arm, start, t, u, kwargs, match) -> None:
    opts = {"x0": start[0], **kwargs}
    with raises(ValueError, match=match):
        simulate_open_loop(arm, t, u, **opts)


# ---------------------------------------------------------------------------- issue 16, item 10
T10 = np.arange(11) * DT


@pytest.mark.parametrize(
    ("t", "u", "kwargs", "match"),
    [
        (np.array([]), np.zeros((0, 4)), {}, r"t must be a 1-D array of at least 2 times"),
        (
            T10,
            np.zeros((11, 4)),
            {"disturbance": np.zeros(3)},
            r"disturbance must have shape \(4,\) or \(11, 4\), got \(3,\)",
        ),
        (T10, np.zeros((11, 4)), {"x0": "nan"}, r"x0 must be a finite state .* got \[nan,"),
    ],
    ids=["empty-t", "disturbance-shape", "nan-x0"],
)
def test_item10_open_loop_bad_inputs_name_the_argument(arm, start, t, u, kwargs, match) -> None:
    # Before: "need at least one array to concatenate", an unnamed broadcast error, and
    # "must be a finite state of shape (12,) ... got shape (12,)" for a NaN state.
    x0 = np.array(start[0], dtype=float)
    if kwargs.get("x0") == "nan":
        x0[0] = np.nan
        kwargs = {}
    with raises(ValueError, match=match) as info:
        simulate_open_loop(arm, t, u, x0=x0, **kwargs)
    assert "concatenate" not in str(info.value) and "broadcast" not in str(info.value)
