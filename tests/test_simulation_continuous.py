"""The ``"continuous"`` engine (hedgedyn.simulation.continuous) against independent oracles.

Oracle: the same closed loop written out by hand in NumPy -- the plant's explicit rates
(``arm.rates``, checked against Pinocchio and a point-mass Lagrangian in test_dynamics/test_plant)
driven by a continuous PID whose law is typed here from the textbook form (integral of Ki e,
derivative from the measured velocity, saturation, clamping anti-windup) -- integrated by SciPy's
Radau at rtol 1e-10. Both sides at tight tolerances; the bound is in units of the angle
tolerance (STYLE.md lesson 5).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hedgedyn as hd
from hedgedyn.control import PID, ContinuousLaw, DiscreteLaw, LawController, PIDGains
from hedgedyn.errors import InputError, UnsupportedControllerError
from hedgedyn.plant import IdasOptions

TIGHT = IdasOptions(
    reltol=1e-10, atol_angle=1e-11, atol_velocity=1e-10, atol_torque=1e-7, atol_acceleration=1e-8
)


@pytest.fixture(scope="module")
def setup():
    arm = hd.HydraulicArm.default()
    ref = hd.paper.reference("top")
    x0 = hd.paper.initial_state("top", arm)
    # gains of the order of the tuned ones (hedgedyn.control.tuning), fixed here so the test
    # does not depend on the tuner
    gains = PIDGains(
        kp=[100.0, 60.0, 25.0, 20.0], ki=[2000.0, 800.0, 150.0, 350.0], kd=[0.2, 0.2, 1.0, 0.01]
    )
    pid = PID(gains, dt=1e-3, u_max=arm.rated_voltage, name="PID")
    return arm, ref, x0, gains, pid


def _scipy_closed_loop(arm, ref, x0, gains, t_eval):
    n = arm.n_joints
    kp, ki, kd = gains.kp, gains.ki, gains.kd
    u_max = arm.rated_voltage

    def law(t, x):
        q, qd = x[:n], x[n : 2 * n]
        integral = x[3 * n :]
        q_ref, qd_ref, _ = ref(float(t))
        e, e_rate = q_ref - q, qd_ref - qd
        v = kp * e + integral + kd * e_rate
        u = np.clip(v, -u_max, u_max)
        pushing = (v != u) & (np.sign(ki * e) == np.sign(v))
        i_dot = np.where(pushing, 0.0, ki * e)
        return u, i_dot

    def rhs(t, x):
        u, i_dot = law(t, x)
        return np.concatenate([arm.rates(x[: 3 * n], u), i_dot])

    sol = solve_ivp(
        rhs,
        (0.0, t_eval[-1]),
        np.concatenate([x0, np.zeros(n)]),
        method="Radau",
        t_eval=t_eval,
        rtol=1e-10,
        atol=np.concatenate(
            [np.full(n, 1e-11), np.full(n, 1e-10), np.full(n, 1e-7), np.full(n, 1e-9)]
        ),
    )
    assert sol.success, sol.message
    return sol


@pytest.mark.parametrize("jit", [False, True])
def test_continuous_pid_equals_scipy_integration(setup, jit) -> None:
    arm, ref, x0, gains, pid = setup
    if jit and hd._jit.c_compiler() is None:  # the oracle runs without a compiler too
        pytest.skip("no C compiler")
    res = hd.simulate(
        arm, pid, ref, t_final=1.0, dt=1e-3, x0=x0, engine="continuous", options=TIGHT, jit=jit
    )
    sol = _scipy_closed_loop(arm, ref, x0, gains, res.t)
    err = np.abs(res.q - sol.y[:4].T)
    # both integrations at rtol 1e-10: agreement within 1000 angle tolerances (1e-8 rad) over
    # 1 s, three orders of magnitude below the tracking error itself (~1e-4 rad)
    assert np.max(err) < 1e-8, np.max(err)
    assert np.max(np.abs(res.error)) > 1e-5  # the comparison is not between two zeros
    # the logged gains are the fixed gains, the voltages within the rating
    np.testing.assert_allclose(res.gains[:, 0, :], np.broadcast_to(gains.kp, (res.t.size, 4)))
    assert np.all(np.abs(res.u) <= arm.rated_voltage + 1e-12)
    assert res.stats["engine"] == "continuous" and res.stats["solver"] == "IdasInterface"
    # one IDAS call: fewer steps than samples would cost a restarting loop (the sampled engine
    # takes ~13 per 1 ms sample at the default tolerances, more at these)
    assert 0 < res.stats["nsteps"] < 5 * res.t.size


def test_continuous_and_sampled_pid_agree_on_table1_metrics(setup) -> None:
    # The continuous law is what the 1 kHz sampled PID approximates: their Table 1 metrics
    # differ by the effect of the 1 ms hold and the backward-difference derivative, measured
    # below 0.2 % on this arm (docs/theory/performance.rst); 1 % is the bound.
    arm, ref, x0, _, pid = setup
    a = hd.simulate(arm, pid, ref, t_final=2.0, x0=x0, engine="continuous").metrics()
    b = hd.simulate(arm, pid, ref, t_final=2.0, x0=x0, engine="rk4").metrics()
    np.testing.assert_allclose(a.mae, b.mae, rtol=1e-2)
    np.testing.assert_allclose(a.rmse, b.rmse, rtol=1e-2)


def test_disturbance_enters_as_held_samples(setup) -> None:
    # A constant disturbance torque on joint 2 (as a plain callable: held on the grid) equals
    # the same disturbance written into the oracle's plant rates.
    arm, ref, x0, gains, pid = setup
    tau_d = np.array([0.0, 200.0, 0.0, 0.0])
    res = hd.simulate(
        arm,
        pid,
        ref,
        t_final=0.2,
        x0=x0,
        engine="continuous",
        options=TIGHT,
        disturbance=lambda t: tau_d,
    )
    n = 4

    def rhs(t, x):
        q, qd, integral = x[:n], x[n : 2 * n], x[3 * n :]
        q_ref, qd_ref, _ = ref(float(t))
        e = q_ref - q
        v = gains.kp * e + integral + gains.kd * (qd_ref - qd)
        u = np.clip(v, -arm.rated_voltage, arm.rated_voltage)
        return np.concatenate([arm.rates(x[: 3 * n], u, tau_d), gains.ki * e])

    sol = solve_ivp(
        rhs,
        (0, 0.2),
        np.concatenate([x0, np.zeros(n)]),
        method="Radau",
        t_eval=res.t,
        rtol=1e-10,
        atol=1e-11,
    )
    assert np.max(np.abs(res.q - sol.y[:4].T)) < 1e-8
    undisturbed = hd.simulate(arm, pid, ref, t_final=0.2, x0=x0, engine="continuous")
    assert np.max(np.abs(res.q[:, 1] - undisturbed.q[:, 1])) > 1e-6  # it acted


def test_a_law_controller_with_both_forms_runs_on_every_engine(setup) -> None:
    arm, ref, x0, _, _ = setup
    n = 4
    t, r, y, p = ca.SX.sym("t"), ca.SX.sym("r", 3 * n), ca.SX.sym("y", 3 * n), ca.SX.sym("p", n)
    u = ca.fmin(ca.fmax(p * (r[:n] - y[:n]), -arm.rated_voltage), arm.rated_voltage)
    f = ca.Function("p_law", [t, r, y, p], [u, ca.SX(0, 1)])
    disc, cont = hd.control.static_laws(f, p=[50.0, 40.0, 20.0, 10.0])
    ctrl = LawController(disc, dt=1e-3, name="P", continuous=cont)
    runs = {
        e: hd.simulate(arm, ctrl, ref, t_final=0.5, x0=x0, engine=e)
        for e in ("continuous", "sampled", "rk4")
    }
    # a P law at 1 kHz vs continuous: the same trajectory to a small fraction of its error
    scale = np.max(np.abs(runs["sampled"].error))
    for e in ("continuous", "rk4"):
        assert np.max(np.abs(runs[e].q - runs["sampled"].q)) < 0.02 * scale, e


def test_missing_continuous_form_is_named(setup) -> None:
    arm, ref, x0, _, _ = setup
    s, t = ca.SX.sym("s", 0), ca.SX.sym("t")
    r, y, p = ca.SX.sym("r", 12), ca.SX.sym("y", 12), ca.SX.sym("p", 0)
    f = ca.Function("zero", [s, t, r, y, p], [ca.DM.zeros(4), s, ca.SX(0, 1)])
    ctrl = LawController(DiscreteLaw(f, [], []), dt=1e-3)
    with pytest.raises(UnsupportedControllerError, match="continuous"):
        hd.simulate(arm, ctrl, ref, t_final=0.01, x0=x0, engine="continuous")
    with pytest.raises(InputError, match="unknown option"):
        hd.simulate(arm, ctrl, ref, t_final=0.01, x0=x0, engine="continuous", substeps=2)


def test_continuous_law_validation() -> None:
    x, t = ca.SX.sym("x", 1), ca.SX.sym("t")
    r, y, p = ca.SX.sym("r", 3), ca.SX.sym("y", 3), ca.SX.sym("p", 0)
    f = ca.Function("f", [x, t, r, y, p], [r[0] - y[0], -x, ca.SX(0, 1)])
    law = ContinuousLaw(f, [0.5], [])
    assert law.atol.tolist() == [1e-8]
    with pytest.raises(InputError, match="atol"):
        ContinuousLaw(f, [0.5], [], atol=[-1.0])
    with pytest.raises(InputError, match=r"s_next|elements"):
        ContinuousLaw(f, [0.5, 1.0], [])


def test_tolerance_vector_follows_the_state_layout() -> None:
    # The two-chamber arm has 16 differential states (q, qd, p1, p2) and 4 accelerations:
    # its IDAS tolerance vector must have 20 entries, pressures at atol_pressure (Pa).
    for model, n_x in (("load-pressure", 12), ("two-chamber", 16)):
        arm = hd.HydraulicArm.default(cylinder_model=model)
        tol = np.asarray(arm.integrator_options(IdasOptions())["abstolv"])
        assert tol.size == n_x + 4 == arm.n_states + arm.n_joints
        assert np.all(tol[-4:] == IdasOptions().atol_acceleration)
    assert np.all(tol[8:16] == IdasOptions().atol_pressure)


def test_a_short_tolerance_vector_is_refused() -> None:
    from hedgedyn.plant import check_tolerance_length

    with pytest.raises(InputError, match="has 16 entries, but the DAE has 20 states"):
        check_tolerance_length(np.ones(16), 20, "the arm's DAE")
    with pytest.raises(InputError, match="must be positive"):
        check_tolerance_length([1.0, 0.0], 2, "x")


@pytest.mark.timeout(120)
def test_two_chamber_model_runs_on_the_continuous_engine() -> None:
    # Before the tolerance vector followed the layout, IDAS read 4 uninitialised tolerances
    # here and hung in its initial-condition search, failed at t = 0 or "succeeded" unchecked.
    # Oracle: the rk4 engine (explicit RK4 of the same plant's rates, no IDAS) on 1 s.
    arm = hd.HydraulicArm.default(cylinder_model="two-chamber")
    ref = hd.paper.reference("top")
    x0 = hd.paper.initial_state("top", arm)
    gains = PIDGains(
        kp=[100.0, 60.0, 25.0, 20.0], ki=[2000.0, 800.0, 150.0, 350.0], kd=[0.2, 0.2, 1.0, 0.01]
    )
    pid = PID(gains, dt=1e-3, u_max=arm.rated_voltage, name="PID")
    res = hd.simulate(arm, pid, ref, t_final=1.0, x0=x0)
    assert res.success and res.x.shape == (1001, 16)
    assert res.stats["nsteps"] > 0
    rk4 = hd.simulate(arm, pid, ref, t_final=1.0, x0=x0, engine="rk4")
    # continuous vs sampled law: the 1 ms hold of the sampled engines moves the metrics by
    # well under 1 % on this trajectory (performance docs); the angles agree to 1e-4 rad
    assert np.max(np.abs(res.q - rk4.q)) < 1e-4
    np.testing.assert_allclose(res.metrics().mae, rk4.metrics().mae, rtol=0.02)


def test_a_new_reference_object_of_the_same_trajectory_reuses_the_loop(setup, monkeypatch) -> None:
    """The closed loop embeds the reference; an equal trajectory (equal cache_key) built
    again, as ``hd.paper.reference`` does on every call, must not rebuild the integrator."""
    import casadi

    arm, _, x0, _, pid = setup
    first = hd.simulate(arm, pid, hd.paper.reference("top"), t_final=0.05, x0=x0)

    def refuse(*args, **kwargs):
        raise AssertionError("integrator built again")

    monkeypatch.setattr(casadi, "integrator", refuse)
    again = hd.simulate(arm, pid, hd.paper.reference("top"), t_final=0.05, x0=x0)
    np.testing.assert_array_equal(first.x, again.x)
    with pytest.raises(AssertionError, match="built again"):  # another trajectory: a new loop
        hd.simulate(
            arm,
            pid,
            hd.paper.reference("side"),
            t_final=0.05,
            x0=hd.paper.initial_state("side", arm),
        )
