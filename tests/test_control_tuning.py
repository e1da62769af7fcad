"""Tests of the baseline PID tuning (hedgedyn/control/tuning.py).

Oracles: scipy.signal's dlsim for the closed-loop response, a dense brute-force frequency
sweep for the maximum sensitivity, central finite differences of the plant's rates for the
linearisation, and the optimality of the tuned gains under perturbation.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import raises
from scipy import signal

from hedgedyn.control.tuning import (
    closed_loop_iae,
    linearise,
    max_sensitivity,
    tune_pid_gains,
    without_friction,
)
from hedgedyn.errors import TuningError
from hedgedyn.paper import reference

DT = 1e-3


@pytest.fixture(scope="module")
def tuned(arm):
    # tune_pid_gains itself, (gains, details); it shadows conftest's session fixture `tuned`
    # (hedgedyn.paper.base_gains, which also runs the PID to size the fuzzy universes).
    return tune_pid_gains(arm, reference("top"))


def _first_order(a=0.99, b=0.02):
    return np.array([b]), np.array([1.0, -a])


def test_iae_matches_dlsim() -> None:
    plant = _first_order()
    ref = np.linspace(0, 1, 500)
    gains = (2.0, 5.0, 0.01)
    # Oracle: scipy.signal.dlsim of C(z)P(z)/(1 + C(z)P(z)) built independently.
    kp, ki, kd = gains
    c = signal.TransferFunction(
        np.polyadd(
            np.polyadd(kp * np.array([1, -1, 0]), ki * DT * np.array([1, 0, 0])),
            kd / DT * np.array([1, -2, 1]),
        ),
        [1, -1, 0],
        dt=DT,
    )
    ln = np.polymul(c.num, plant[0])
    ld = np.polymul(c.den, plant[1])
    _, y = signal.dlsim((ln, np.polyadd(ld, ln), DT), ref)
    expected = np.sum(np.abs(ref - y[:, 0])) * DT
    assert closed_loop_iae(plant, gains, ref, DT) == pytest.approx(expected, rel=1e-10)


def test_max_sensitivity_matches_dense_sweep() -> None:
    plant = _first_order()
    gains = (20.0, 50.0, 0.0)
    w = np.linspace(1e-4, np.pi / DT, 400_000)
    z = np.exp(1j * w * DT)
    kp, ki, kd = gains
    cz = kp + ki * DT * z / (z - 1) + kd * (z - 1) / (DT * z)
    pz = plant[0][0] / (z - 0.99)
    brute = np.max(np.abs(1 / (1 + cz * pz)))
    assert max_sensitivity(plant, gains, DT) == pytest.approx(brute, rel=2e-3)


def test_unstable_loop_has_infinite_sensitivity() -> None:
    assert max_sensitivity(_first_order(), (1e4, 0.0, 0.0), DT) == np.inf


def test_linearisation_matches_finite_differences(arm) -> None:
    q = reference("top").q0
    A, B = linearise(arm, q)
    x0, u0 = arm.equilibrium(q)
    h = 1e-6
    for i in (1, 5, 10):  # an angle, a velocity and a torque
        dx = np.zeros(12)
        dx[i] = h * max(1.0, abs(x0[i]))
        col = (arm.rates(x0 + dx, u0) - arm.rates(x0 - dx, u0)) / (2 * dx[i])
        np.testing.assert_allclose(A[:, i], col, rtol=1e-4, atol=1e-4 * np.max(np.abs(A[:, i])))
    du = np.zeros(4)
    du[2] = 1e-4
    col = (arm.rates(x0, u0 + du) - arm.rates(x0, u0 - du)) / 2e-4
    np.testing.assert_allclose(B[:, 2], col, rtol=1e-6, atol=1e-9)


def test_tuned_gains_meet_the_bound_and_are_locally_optimal(arm, tuned) -> None:
    gains, details = tuned
    assert np.all(gains.kp > 0) and np.all(gains.ki > 0) and np.all(gains.kd > 0)
    ref = reference("top")
    t = np.arange(10001) * DT
    q_ref = ref(t)[0]
    for j, d in enumerate(details):
        assert d.ms <= 1.7 * 1.01
        r = q_ref[:, j] - q_ref[0, j]
        base = closed_loop_iae(d.plant, (d.kp, d.ki, d.kd), r, DT)
        assert base == pytest.approx(d.iae)
        for k in range(3):
            for f in (0.9, 1.1):
                g = [d.kp, d.ki, d.kd]
                g[k] *= f
                ms = max_sensitivity(d.plant, tuple(g), DT)
                worse = closed_loop_iae(d.plant, tuple(g), r, DT) >= base * (1 - 1e-3)
                assert ms > 1.7 or worse, (j, k, f)


def test_tuning_is_deterministic(arm, tuned) -> None:
    again, _ = tune_pid_gains(arm, reference("top"))
    np.testing.assert_array_equal(again.as_array(), tuned[0].as_array())


def test_without_friction_zeroes_only_friction(arm) -> None:
    bare = without_friction(arm.params)
    for a, b in zip(arm.params.actuators, bare.actuators, strict=True):
        assert b.friction.static == 0.0 and b.friction.coulomb == 0.0
        assert b.volume == a.volume


def test_bad_bound_raises(arm) -> None:
    with raises(ValueError, match="ms_max"):
        tune_pid_gains(arm, reference("top"), ms_max=0.9)


@pytest.mark.parametrize(("name", "value"), [("dt", 0.0), ("dt", np.nan), ("t_final", -1.0)])
def test_bad_times_raise(arm, name, value) -> None:
    with raises(ValueError, match=name):
        tune_pid_gains(arm, reference("top"), **{name: value})


def test_infeasible_bound_raises(arm) -> None:
    # No P gain in [1e-2, 1e4] V/rad keeps M_s within 1 + 1e-6 on the arm's joints (the
    # smallest gives M_s - 1 ~ 2.6e-5 on joint 4; the loop of joint 1 is not even stable
    # with it), so the start of the optimisation does not exist.
    with raises(TuningError, match="no proportional gain"):
        tune_pid_gains(arm, reference("top"), ms_max=1.0 + 1e-6)
