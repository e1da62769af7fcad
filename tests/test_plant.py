"""Tests of the coupled hydraulic arm (hedgedyn/plant.py).

Oracles: the static balance (gravity from Pinocchio), the analytic leakage-driven sag rate,
IDAS's own statistics, the closed form of Eq. (11) for the two-chamber torques, load pressures
computed here from the states for the physics check, finite differences of ``arm.rates`` with
``numpy.linalg.eig`` and the undamped generalised eigenproblem (Pinocchio's M and dG/dq) for
the modes; the SciPy Radau and Pinocchio-in-the-loop comparisons of whole trajectories are in
tests/test_pinocchio_loop.py.
"""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pinocchio as pin
import pytest
from conftest import raises

import hedgedyn as hd
from hedgedyn.errors import PhysicsError, SimulationError
from hedgedyn.hydraulic import ActuatorSet
from hedgedyn.params import CylinderParams, load_params
from hedgedyn.plant import HydraulicArm, IdasOptions, PhysicsLimitError

# Start of the paper's trajectories, Eq. (6)/(7) constant terms (rad).
Q_START = np.array([0.0, 2.1, -2.1, -1.1])
DT = 1e-3  # paper section 5


@pytest.fixture(scope="module")
def arm() -> HydraulicArm:
    return HydraulicArm.default()


@pytest.fixture(scope="module")
def tc_arm() -> HydraulicArm:
    return HydraulicArm.default(cylinder_model="two-chamber")


def _open_loop(plant, t, u, x0, **kw):
    return hd.simulate_open_loop(plant, t, u, x0=x0, **kw)


def test_equilibrium_balances_gravity(arm: HydraulicArm) -> None:
    x, u = arm.equilibrium(Q_START)
    n = arm.n_joints
    np.testing.assert_array_equal(x[:n], Q_START)
    np.testing.assert_array_equal(x[n : 2 * n], 0.0)
    # Oracle: Pinocchio's generalised gravity is what the pressure torques must carry.
    np.testing.assert_allclose(x[2 * n :], arm.rigid_body.gravity(Q_START), rtol=1e-12)
    # The DAE is at rest there: every rate (and the algebraic residual) vanishes.
    np.testing.assert_allclose(arm.rates(x, u), 0.0, atol=1e-9)
    _, alg = arm.dae_function(x, np.zeros(n), np.concatenate([u, np.zeros(n)]))
    np.testing.assert_allclose(np.asarray(alg).ravel(), 0.0, atol=1e-9)
    assert np.all(np.abs(u) < arm.rated_voltage)


def test_equilibrium_holds_for_two_seconds(arm: HydraulicArm) -> None:
    x0, u = arm.equilibrium(Q_START)
    t = np.arange(0, 2.0 + DT / 2, 0.01)
    res = _open_loop(arm, t, np.tile(u, (t.size, 1)), x0)
    assert np.max(np.abs(res.q - Q_START)) < 1e-8  # issue 3: drift < 1e-8 rad


def test_without_holding_flow_the_arm_sags(arm: HydraulicArm) -> None:
    # With u = 0 the leakage and the valve's flow-pressure coefficient bleed the load
    # pressure, so the joints that carry gravity move in gravity's direction.
    x0, u_hold = arm.equilibrium(Q_START)
    t = np.arange(0, 0.5 + DT / 2, DT)
    res = _open_loop(arm, t, np.zeros((t.size, 4)), x0)
    g = arm.rigid_body.gravity(Q_START)
    moved = res.q[-1] - Q_START
    for j in (1, 2, 3):
        assert np.sign(moved[j]) == -np.sign(g[j]), (j, moved, g)
        assert abs(moved[j]) > 2e-5  # it really moved (0.5 s of sag, > 40x the drift bound)
    # Oracle for the steady sag speed (Eq. 9-10 with dP_L/dt = 0, u = 0):
    #   A J qd = -(k_c + C_ip) P_L,  P_L A J = G - J F_f,  and at hold k_q k_v u = (k_c+C_ip) P_0,
    # so qd = -k_q k_v u_hold / (A J) * (1 - J F_f / G). Friction F_f lies between the Coulomb
    # and the static level, which brackets the speed; measured as the mean over 0.3-0.5 s,
    # after the hydraulic transient (zeta_h omega_h ~ 5 1/s).
    window = t >= 0.3
    for j in (2, 3):
        act = arm.actuators[j]
        v, fr = act.valve, act.params.friction
        J = act.jacobian(Q_START[j])
        no_friction = -v.flow_gain * v.gain * u_hold[j] / (act.effective_area * J)
        fast = no_friction * (1 - abs(J) * fr.coulomb / abs(g[j]))
        slow = no_friction * (1 - abs(J) * fr.static / abs(g[j]))
        measured = np.mean(res.qd[window, j])
        lo, hi = sorted([abs(slow), abs(fast)])
        assert 0.95 * lo <= abs(measured) <= 1.05 * hi, (j, measured, slow, fast)
        assert np.sign(measured) == np.sign(no_friction)


def test_integrator_is_idas(arm: HydraulicArm) -> None:
    x0, u = arm.equilibrium(Q_START)
    sampler = arm.sampler(DT)
    sampler(0.0, x0, u + 0.5, np.zeros(4))
    stats = sampler.stats()
    assert stats["solver"] == "IdasInterface"
    assert stats["samples"] == 1 and stats["nsteps"] > 0
    assert arm.integrator(DT).class_name() == "IdasInterface"


def test_integrators_are_cached(arm: HydraulicArm) -> None:
    assert arm.integrator(DT) is arm.integrator(DT)
    assert arm.integrator(DT) is not arm.integrator(2 * DT)


def test_jit_and_interpreted_agree(arm: HydraulicArm) -> None:
    x0, u = arm.equilibrium(Q_START)
    t = np.arange(0, 0.05 + DT / 2, DT)
    uu = np.tile(u, (t.size, 1)) + 0.5
    a = _open_loop(arm, t, uu, x0, options=IdasOptions(jit=False))
    b = _open_loop(arm, t, uu, x0, options=IdasOptions(jit="auto"))
    np.testing.assert_allclose(a.q, b.q, rtol=1e-9, atol=1e-12)


def test_step_response_direction(arm: HydraulicArm) -> None:
    # Positive voltage gives positive torque (hydraulic sign convention), so the joint speeds up
    # in the positive direction.
    x0, u = arm.equilibrium(Q_START)
    t = np.arange(0, 0.2 + DT / 2, DT)
    for j in range(4):
        uu = np.tile(u, (t.size, 1))
        uu[:, j] += 1.0
        res = _open_loop(arm, t, uu, x0)
        assert res.qd[-1, j] > 0, j


def test_load_pressure_is_torque_over_jacobian_area(arm: HydraulicArm) -> None:
    x0, _ = arm.equilibrium(Q_START)
    parts = arm.unpack(x0)
    for j, act in enumerate(arm.actuators.actuators):
        expected = x0[8 + j] / (act.jacobian(Q_START[j]) * act.effective_area)
        assert parts["p_load"][0, j] == pytest.approx(expected, rel=1e-12)
    supply = arm.params.supply.supply_pressure
    assert np.all(np.abs(parts["p_load"]) < 0.5 * supply)


def test_idas_failure_raises_with_time_and_message(arm: HydraulicArm) -> None:
    x0, u = arm.equilibrium(Q_START)
    sampler = arm.sampler(DT, options=IdasOptions(max_num_steps=1, jit=False))
    with raises(SimulationError) as exc:
        sampler(0.25, x0, u + 5.0, np.zeros(4))
    # the time IDAS reached inside the sample (its diagnostics name it), not the sample's start
    assert 0.25 < exc.value.time < 0.25 + DT
    assert "0.25" in str(exc.value) and "IDAS: mxstep steps" in str(exc.value)
    assert exc.value.solver_message


def test_cannot_hold_beyond_supply_pressure(arm: HydraulicArm) -> None:
    # Joint 3 holds ~713 N m of gravity at 2.7 MPa at the paper's start (unpack's p_load);
    # 5000 N m more needs ~21.6 MPa, above the 16 MPa supply, whatever the valve.
    with raises(ValueError, match="beyond the supply pressure"):
        arm.equilibrium(Q_START, tau_d=np.array([0.0, 0.0, 5000.0, 0.0]))


def test_cannot_hold_beyond_valve_rating(arm: HydraulicArm) -> None:
    with raises(ValueError, match="cannot hold"):
        arm.equilibrium(Q_START, tau_d=np.array([0.0, 1e6, 0.0, 0.0]))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda a: a.equilibrium([0.0, 1.0]), "q must"),
        (lambda a: a.equilibrium([0.0, np.nan, 0.0, 0.0]), "q must"),
        (lambda a: a.acceleration(np.zeros(5), np.zeros(4)), "x must"),
        (lambda a: a.rates(np.zeros(12), np.zeros(4), np.full(4, np.nan)), "tau_d must"),
        (lambda a: a.acceleration(np.zeros(12), np.zeros(4), np.zeros(2)), "tau_d must"),
        (lambda a: a.sampler(-1e-3), "dt"),
        (lambda a: a.unpack(np.zeros((3, 13))), "x must have shape"),
        (lambda a: a.unpack(np.zeros((3, 12)), np.zeros((2, 4))), "u must"),
        (lambda a: a.physics_violation(np.zeros(2), np.zeros((3, 12))), "t must"),
        (lambda a: a.physics_violation(np.zeros(1), np.zeros((1, 12)), margin=-1.0), "margin"),
    ],
)
def test_bad_input_raises(arm: HydraulicArm, call, match) -> None:
    with raises(ValueError, match=match):
        call(arm)


def test_bad_idas_options() -> None:
    with raises(ValueError, match="reltol"):
        IdasOptions(reltol=0.0)
    with raises(ValueError, match="max_order"):
        IdasOptions(max_order=7)
    with raises(ValueError, match="jit"):
        IdasOptions(jit="sometimes")
    with raises(ValueError, match="atol_pressure"):
        IdasOptions(atol_pressure=0.0)


def test_actuator_count_must_match(arm: HydraulicArm) -> None:
    three = ActuatorSet(arm.actuators.actuators[:3])
    with raises(ValueError, match="4 joints"):
        HydraulicArm(arm.rigid_body, three)


def test_without_piston_dynamics_reflected_terms_vanish() -> None:
    bare = HydraulicArm.default(piston_dynamics=False)
    np.testing.assert_array_equal(bare.actuators.reflected_inertia(Q_START), 0.0)
    assert dataclasses.is_dataclass(bare.params)


def test_leaving_the_cylinder_stroke_raises(arm: HydraulicArm) -> None:
    lo, hi = arm.stroke_limits
    assert np.isinf(lo[0]) and np.isinf(lo[3])  # motors: unbounded
    assert lo[1] < Q_START[1] < hi[1] and lo[2] < Q_START[2] < hi[2]
    sampler = arm.sampler(DT)
    with raises(PhysicsLimitError, match=r"joint 2 at 0 rad is outside its cylinder") as e:
        sampler(0.0, np.zeros(12), np.zeros(4), np.zeros(4))
    assert isinstance(e.value, SimulationError) and e.value.joint == 2
    assert e.value.quantity == "angle" and e.value.limit == lo[1]


# --------------------------------------------------------------------------- two-chamber arm
def _closed_form_j(p: CylinderParams, theta: np.ndarray) -> np.ndarray:
    """J = -L1 L2 sin(theta + delta) / y of Eq. (11) (hand-derived oracle)."""
    l1, l2, d = p.mount_distance_1, p.mount_distance_2, p.mount_offset
    y = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(theta + d))
    return -l1 * l2 * np.sin(theta + d) / y


def _torque_area(arm: HydraulicArm, q: np.ndarray) -> np.ndarray:
    """|J| A (m^3/rad) of each joint at q (closed forms; 1 x D_m for the motors)."""
    out = []
    for j, p in enumerate(arm.params.actuators):
        if isinstance(p, CylinderParams):
            out.append(_closed_form_j(p, q[..., j]) * p.piston_area)
        else:
            out.append(np.ones_like(q[..., j]) * p.displacement)
    return np.stack(out, axis=-1)


def test_two_chamber_layout_and_equilibrium(tc_arm: HydraulicArm) -> None:
    n = tc_arm.n_joints
    assert tc_arm.n_states == 16 and tc_arm.n_outputs == 12
    assert tc_arm.state_names[8] == "p1_1" and tc_arm.state_names[-1] == "p2_4"
    x, u = tc_arm.equilibrium(Q_START)
    # Oracle: Pinocchio's gravity equals J (A_1 P_1 - A_2 P_2) of the chamber pressures.
    p1, p2 = x[2 * n : 3 * n], x[3 * n :]
    alpha = np.array([getattr(p, "area_ratio", 1.0) for p in tc_arm.params.actuators])
    tau = _torque_area(tc_arm, Q_START) * (p1 - alpha * p2)
    np.testing.assert_allclose(tau, tc_arm.rigid_body.gravity(Q_START), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(tc_arm.outputs(x)[2 * n :], tau, rtol=1e-12, atol=1e-9)
    # at rest: every rate vanishes (pressures in Pa/s, scale 1e7)
    np.testing.assert_allclose(tc_arm.rates(x, u), 0.0, atol=1e-5)
    assert np.all((p1 > 0) & (p1 < 16e6) & (p2 > 0) & (p2 < 16e6))
    assert np.all(np.abs(u) < 0.1)  # holding needs only the leakage flow
    # steady continuity (Merritt): the valve flows equal the leakages
    parts = tc_arm.unpack(x, u)
    cip = np.array([p.leakage for p in tc_arm.params.actuators])
    cep = np.array([p.external_leakage for p in tc_arm.params.actuators])
    np.testing.assert_allclose(parts["flow1"][0], cip * (p1 - p2) + cep * p1, atol=1e-12)
    np.testing.assert_allclose(parts["flow2"][0], -cip * (p1 - p2) + cep * p2, atol=1e-12)
    t = np.arange(0, 0.5 + DT / 2, 0.01)
    res = _open_loop(tc_arm, t, np.tile(u, (t.size, 1)), x)
    assert res.success and np.max(np.abs(res.q - Q_START)) < 1e-8
    assert set(res.signals) >= {"tau", "p_load", "p1", "p2"}


def test_two_chamber_outputs_are_torques_of_the_chamber_pressures(tc_arm: HydraulicArm) -> None:
    rng = np.random.default_rng(12)
    n = tc_arm.n_joints
    lo, hi = tc_arm.stroke_limits
    q = np.column_stack(
        [
            rng.uniform(lo[j], hi[j], 7) if np.isfinite(lo[j]) else rng.uniform(-2, 2, 7)
            for j in range(n)
        ]
    )
    xs = np.hstack([q, rng.normal(0, 0.3, (7, n)), rng.uniform(0, 16e6, (7, 2 * n))])
    alpha = np.array([getattr(p, "area_ratio", 1.0) for p in tc_arm.params.actuators])
    tau = _torque_area(tc_arm, q) * (xs[:, 2 * n : 3 * n] - alpha * xs[:, 3 * n :])
    y = tc_arm.outputs(xs)
    np.testing.assert_allclose(y[:, : 2 * n], xs[:, : 2 * n])
    np.testing.assert_allclose(y[:, 2 * n :], tau, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(tc_arm.output_function(xs[3])).ravel(), y[3], rtol=1e-14)
    parts = tc_arm.unpack(xs)
    np.testing.assert_allclose(parts["tau"], tau, rtol=1e-12)
    np.testing.assert_allclose(parts["p1"], xs[:, 2 * n : 3 * n])


def test_load_pressure_unpack_with_flows_is_eq9(arm: HydraulicArm) -> None:
    """Flows of the linear valve: Q_L = k_q k_v s u - k_c P_L (Eq. 9), row by row."""
    x0, u0 = arm.equilibrium(Q_START)
    xs = np.vstack([x0, x0 + 0.01])
    us = np.vstack([u0, u0 + 1.0])
    parts = arm.unpack(xs, us)
    for j, act in enumerate(arm.actuators.actuators):
        v = act.valve
        expected = (
            v.flow_gain * v.gain * act.orientation * us[:, j]
            - v.flow_pressure_coefficient * parts["p_load"][:, j]
        )
        np.testing.assert_allclose(parts["flow_load"][:, j], expected, rtol=1e-12, atol=1e-18)
        expected_p = xs[:, 8 + j] / (act.jacobian(xs[:, j]) * act.effective_area)
        np.testing.assert_allclose(parts["p_load"][:, j], expected_p, rtol=1e-12)


@pytest.mark.parametrize("model", ["load-pressure", "two-chamber"])
def test_two_chamber_step_response_direction(model: str, tc_arm, arm) -> None:
    plant = tc_arm if model == "two-chamber" else arm
    x0, u = plant.equilibrium(Q_START)
    t = np.arange(0, 0.1 + DT / 2, DT)
    uu = np.tile(u, (t.size, 1))
    uu[:, 2] += 2.0
    res = _open_loop(plant, t, uu, x0)
    assert res.qd[-1, 2] > 0.0


# --------------------------------------------------------------------------- physics checks
def test_ten_volt_step_is_flagged_beyond_the_supply_pressure(arm: HydraulicArm) -> None:
    """Issue 12: a 10 V step from rest on the linear-valve arm drives |P_L| past P_s = 16 MPa;
    the check names the joint, the time and the value. Oracle: P_L = tau / (J A) computed
    here from the states with the closed form of Eq. (11), and the first sample beyond P_s."""
    x0, _ = arm.equilibrium(Q_START)
    t = np.arange(0, 0.1 + DT / 2, DT)  # before any cylinder reaches its stroke end
    res = _open_loop(arm, t, np.full((t.size, 4), 10.0), x0, raise_on_failure=False)
    assert not res.success and "physical limit" in res.message  # the engine stops there
    p_load = res.x[:, 8:] / _torque_area(arm, res.q)
    ps = arm.params.supply.supply_pressure
    beyond = np.abs(p_load) > ps
    k = int(np.flatnonzero(beyond.any(axis=1))[0])
    j = int(np.flatnonzero(beyond[k])[0])
    v = arm.physics_violation(res.t, res.x)
    assert v is not None
    assert (v.index, v.joint, v.quantity) == (k, j + 1, "p_load")
    assert v.time == pytest.approx(t[k], abs=1e-12)
    assert v.value == pytest.approx(p_load[k, j], rel=1e-9) and v.limit == ps
    # beyond P_s at the first offending sample, where the engine stops the run
    assert np.abs(p_load).max() > ps
    with raises(PhysicsLimitError) as err:
        arm.check_physics(res.t, res.x)
    e = err.value
    assert isinstance(e, PhysicsError) and isinstance(e, SimulationError)
    assert (e.joint, e.quantity, e.time, e.limit) == (j + 1, "p_load", v.time, ps)
    text = str(e)
    assert f"joint {j + 1}" in text and f"t = {t[k]:.6g} s" in text
    assert f"{p_load[k, j] / 1e6:.4g} MPa" in text and "16 MPa" in text
    back = pickle.loads(pickle.dumps(e))
    assert (back.joint, back.value, back.time) == (e.joint, e.value, e.time)
    # the holding run is physical
    _, u0 = arm.equilibrium(Q_START)
    hold = _open_loop(arm, t[:11], np.tile(u0, (11, 1)), x0)
    assert arm.physics_violation(hold.t, hold.x) is None


def test_two_chamber_pressures_and_stroke_are_checked(tc_arm: HydraulicArm) -> None:
    n = tc_arm.n_joints
    x0, _ = tc_arm.equilibrium(Q_START)
    xs = np.tile(x0, (5, 1))
    t = np.arange(5) * DT
    assert tc_arm.physics_violation(t, xs) is None
    xs[3, 3 * n + 2] = -2e5  # P_2 of joint 3 below 0 Pa (cavitation) at sample 3
    xs[4, 2 * n + 1] = 17e6  # P_1 of joint 2 beyond the supply at sample 4
    v = tc_arm.physics_violation(t, xs)
    assert (v.index, v.joint, v.quantity, v.value, v.limit) == (3, 3, "p2", -2e5, 0.0)
    assert "below" in v.message and "joint 3" in v.message
    assert tc_arm.physics_violation(t, xs, margin=3e5).index == 4
    xs[2, 1] = 3.0  # joint 2 beyond its stroke (2.2 rad) at sample 2
    v = tc_arm.physics_violation(t, xs)
    assert (v.index, v.joint, v.quantity, v.limit) == (2, 2, "angle", 2.2)
    lo, hi = tc_arm.pressure_bounds
    assert lo.shape == (2 * n,) and np.all(hi == 16e6)


# --------------------------------------------------------------------------- modes
def _fd_state_matrix(plant: HydraulicArm, x0: np.ndarray, u0: np.ndarray) -> np.ndarray:
    """Central finite differences of plant.rates (the explicit ODE) about (x0, u0)."""
    nx = x0.size
    A = np.empty((nx, nx))
    scale = np.maximum(np.abs(x0), 1.0)
    for i in range(nx):
        h = 1e-6 * scale[i]
        e = np.zeros(nx)
        e[i] = h
        A[:, i] = (plant.rates(x0 + e, u0) - plant.rates(x0 - e, u0)) / (2 * h)
    return A


def _frictionless(plant: HydraulicArm) -> HydraulicArm:
    p = plant.params
    acts = tuple(
        dataclasses.replace(a, friction=dataclasses.replace(a.friction, static=0.0, coulomb=0.0))
        for a in p.actuators
    )
    first = plant.actuators.actuators[0]
    return HydraulicArm(
        plant.rigid_body,
        ActuatorSet.from_params(
            dataclasses.replace(p, actuators=acts),
            valve_model=first.valve.model,
            cylinder_model=plant.cylinder_model,
        ),
        params=p,
    )


def _sorted_eig(A: np.ndarray) -> np.ndarray:
    lam = np.linalg.eig(A)[0]
    return lam[np.lexsort((lam.imag, np.round(lam.real, 3)))]


@pytest.mark.parametrize("friction", [True, False])
@pytest.mark.parametrize("model", ["load-pressure", "two-chamber"])
def test_modes_equal_finite_difference_linearisation(model, friction, arm, tc_arm) -> None:
    """Oracle: np.linalg.eig of central differences of arm.rates about the equilibrium;
    for friction=False, of the same arm with zero static and Coulomb friction."""
    plant = tc_arm if model == "two-chamber" else arm
    modes = plant.modes(Q_START, friction=friction)
    oracle_plant = plant if friction else _frictionless(plant)
    x0, u0 = oracle_plant.equilibrium(Q_START)
    lam_fd = np.linalg.eig(_fd_state_matrix(oracle_plant, x0, u0))[0]
    lam = modes.eigenvalues
    assert lam.size == plant.n_states
    scale = np.abs(lam_fd).max()
    # every eigenvalue of the oracle has a partner within 1e-6 of the spectral radius
    for mu in lam_fd:
        assert np.min(np.abs(lam - mu)) < 1e-6 * scale, mu
    osc = modes.oscillatory
    fd_osc = lam_fd[np.abs(lam_fd.imag) > 1e-9 * scale]
    fd_osc = fd_osc[fd_osc.imag > 0]
    np.testing.assert_allclose(
        np.sort(modes.frequency[osc]), np.sort(np.abs(fd_osc) / (2 * np.pi)), rtol=1e-6
    )
    np.testing.assert_allclose(
        np.sort(modes.damping[osc]),
        np.sort(-fd_osc.real / np.abs(fd_osc)),
        atol=1e-6,
    )
    assert np.all(np.diff(modes.frequency) >= 0)
    if not friction:
        assert osc.sum() == plant.n_joints  # one oil-spring mode per joint


def test_undamped_coupled_modes_solve_the_generalised_eigenproblem() -> None:
    """Without leakage, k_c, damping and friction, the coupled modes are the generalised
    eigenvalues of (K, M): M = Pinocchio's CRBA + diag(m J^2), K = diag(4 beta A^2 J^2/V_t -
    (dJ/dtheta / J) tau_0) + dG/dq (Pinocchio's gravity derivatives), the oil springs written
    in joint coordinates with the torque state's J'/J term (docs/theory/plant.rst)."""
    p = load_params()
    acts = []
    for a in p.actuators:
        acts.append(
            dataclasses.replace(
                a,
                leakage=0.0,
                viscous_damping=0.0,
                valve=dataclasses.replace(a.valve, flow_pressure_coefficient=0.0),
                friction=dataclasses.replace(a.friction, static=0.0, coulomb=0.0),
            )
        )
    bare = dataclasses.replace(p, actuators=tuple(acts))
    plant = HydraulicArm.default(params=bare)
    modes = plant.modes(Q_START)
    model = plant.rigid_body.pinocchio_model
    data = model.createData()
    M = pin.crba(model, data, Q_START)
    M = np.triu(M) + np.triu(M, 1).T
    dG = pin.computeGeneralizedGravityDerivatives(model, data, Q_START)
    tau0 = plant.rigid_body.gravity(Q_START)
    k = np.empty(4)
    m = np.empty(4)
    beta = p.supply.bulk_modulus
    for j, a in enumerate(p.actuators):
        if isinstance(a, CylinderParams):
            J = _closed_form_j(a, Q_START[j])
            h = 1e-6
            dJ = (_closed_form_j(a, Q_START[j] + h) - _closed_form_j(a, Q_START[j] - h)) / (2 * h)
            k[j] = 4 * beta * a.piston_area**2 * J**2 / a.volume - dJ / J * tau0[j]
            m[j] = a.piston_mass * J**2
        else:
            k[j] = 4 * beta * a.displacement**2 / a.volume
            m[j] = a.inertia
    w2 = np.linalg.eigvals(np.linalg.solve(M + np.diag(m), np.diag(k) + dG))
    expected = np.sort(np.sqrt(w2.real)) / (2 * np.pi)
    osc = modes.oscillatory
    np.testing.assert_allclose(np.sort(modes.frequency[osc]), expected, rtol=1e-6)
    np.testing.assert_allclose(modes.damping[osc], 0.0, atol=1e-8)
    # and the per-joint estimate (Actuator.natural_frequency with M_ii) is not these
    per_joint = np.array(
        [a.natural_frequency(Q_START[j], M[j, j]) for j, a in enumerate(plant.actuators)]
    ) / (2 * np.pi)
    assert np.min(expected) < 0.95 * np.min(per_joint)


@pytest.mark.parametrize("model", ["load-pressure", "two-chamber"])
def test_linearise_equals_finite_differences(model: str, arm, tc_arm) -> None:
    plant = tc_arm if model == "two-chamber" else arm
    A, B, x0, u0 = plant.linearise(Q_START)
    np.testing.assert_allclose(A, plant.state_matrix(x0, u0), rtol=0, atol=0)
    A_fd = _fd_state_matrix(plant, x0, u0)
    B_fd = np.column_stack(
        [
            (plant.rates(x0, u0 + 1e-4 * e) - plant.rates(x0, u0 - 1e-4 * e)) / 2e-4
            for e in np.eye(plant.n_joints)
        ]
    )
    for got, fd in ((A, A_fd), (B, B_fd)):
        np.testing.assert_allclose(got, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
    assert B.shape == (plant.n_states, plant.n_joints) and np.abs(B).max() > 0


def test_lowest_coupled_mode_along_the_trajectories_matches_the_review() -> None:
    """Issue 12 (independent review, its own NumPy model with the then-default parameters,
    C_ip = 1.5e-12): the coupled linearisation's lowest mode is 4.72 Hz on the top case and
    6.25 Hz on the side case, against 5.87 and 7.85 Hz by the per-joint formula."""
    # the former value is outside today's declared range [0, 1e-13]: accepted on request
    with pytest.warns(hd.errors.HedgedynWarning, match="outside its declared range"):
        old = load_params().with_values(
            {f"joint{j}.leakage": 1.5e-12 for j in (2, 3, 4)}, outside_range="warn"
        )
    plant = HydraulicArm.default(params=old)
    t = np.linspace(0.0, 10.0, 101)
    for case, coupled, per_joint in (("top", 4.72, 5.87), ("side", 6.25, 7.85)):
        q = hd.paper.reference(case)(t)[0]
        low, est = [], []
        for qk in q:
            m = plant.modes(qk, friction=False)
            low.append(m.frequency[m.oscillatory].min())
            M = plant.rigid_body.mass_matrix(qk)
            est.append(
                min(a.natural_frequency(qk[j], M[j, j]) for j, a in enumerate(plant.actuators))
            )
        assert min(low) == pytest.approx(coupled, abs=0.01), case
        assert min(est) / (2 * np.pi) == pytest.approx(per_joint, abs=0.01), case


# ---------------------------------------------------------------------------- issue 16, item 10
def test_item10_equilibrium_refuses_an_angle_outside_the_stroke(arm: HydraulicArm) -> None:
    # Joint 2's cylinder covers [1.05, 2.2] rad (the same check simulate makes, which
    # rejects this state at t = 0: PhysicsLimitError "outside its cylinder's stroke").
    with raises(ValueError, match=r"joint 2 .*3 rad.*stroke"):
        arm.equilibrium([0.0, 3.0, -2.1, -1.1])


# ---------------------------------------------------------------------------- parametric plant
def _oracle_rates(plant: HydraulicArm, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The explicit rates assembled here from independent pieces: Pinocchio's M and bias of
    the arm's own model and the actuators' numeric functions (built from floats, not from the
    parametric structure)."""
    n = plant.n_joints
    q, w, h = x[:n], x[n : 2 * n], x[2 * n :]
    acts = plant.actuators
    h_dot, refl, loss = (np.asarray(v, dtype=float).ravel() for v in acts.function(q, w, h, u))
    tau = acts.pressure_torque(q, h)
    rb = plant.rigid_body
    M = rb.mass_matrix(q) + np.diag(refl)
    acc = np.linalg.solve(M, tau - rb.bias(q, w) - loss)
    return np.concatenate([w, acc, h_dot])


_CHANGES = {
    "supply.bulk_modulus": 9.0e8,
    "supply.supply_pressure": 1.8e7,
    "joint1.leakage": 2.0e-12,
    "joint2.valve.rated_flow": 1.8e-4,
    "joint2.friction.coulomb": 300.0,
    "joint3.piston_mass": 5.0,
    "joint3.mount_distance_1": 0.55,  # inside its declared range [0.51, 0.69]
    "joint4.viscous_damping": 12.0,
    "link2.mass": 50.0,
    "link3.com_x": 0.8,
    "link4.izz": 0.02,
}


@pytest.mark.parametrize("model", ["load-pressure", "two-chamber"])
def test_a_perturbed_plant_shares_the_structure_and_has_its_own_dynamics(
    model, arm, tc_arm
) -> None:
    plant = tc_arm if model == "two-chamber" else arm
    other = plant.with_parameters(_CHANGES)
    assert other.structure is plant.structure
    assert other.parameter_names == plant.parameter_names
    values = other.parameter_values()
    for name, value in _CHANGES.items():
        assert values[name] == value
    assert other.rigid_body.pinocchio_model.inertias[2].mass == 50.0
    assert other.params.value("joint3.piston_mass") == 5.0
    rng = np.random.default_rng(3)
    q0 = np.array([0.1, 1.6, -1.2, 0.4])
    x0, _ = other.equilibrium(q0)
    for _ in range(5):
        x = x0 * (1 + 0.1 * rng.standard_normal(x0.size)) + 0.01 * rng.standard_normal(x0.size)
        x[1:3] = np.clip(x[1:3], 1.2, 2.0)  # inside the cylinders' strokes
        u = rng.uniform(-3, 3, 4)
        np.testing.assert_allclose(
            other.rates(x, u), _oracle_rates(other, x, u), rtol=1e-9, atol=1e-9
        )
        # and it is not the nominal plant's
        assert not np.allclose(plant.rates(x, u), other.rates(x, u), rtol=1e-6)


def test_parameter_names_cover_hydraulic_and_inertial_parameters(arm) -> None:
    names = arm.parameter_names
    assert names[: len(arm.params.names())] == tuple(arm.params.names())
    assert len(names) == len(arm.params.names()) + 10 * arm.n_joints
    assert {"link1.mass", "link4.com_z", "link2.ixy"} <= set(names)
    # the URDF's values (urdf/hedge_trimmer.urdf: m2 = 45 kg at the link's far end)
    v = arm.parameter_values()
    assert v["link2.mass"] == 45.0 and v["supply.supply_pressure"] == 1.6e7
    assert arm.with_parameters({}).fingerprint == arm.fingerprint
    assert arm.with_parameters({"link2.mass": 45.5}).fingerprint != arm.fingerprint


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"link9.mass": 1.0}, "unknown parameter"),
        ({"joint2.nonsense": 1.0}, "unknown parameter"),
        ({"link2.mass": -1.0}, "link2.mass must be positive"),
        ({"link2.ixx": -1.0}, "positive definite"),
        ({"supply.bulk_modulus": 0.0}, "bulk_modulus"),
        ({"link2.mass": float("nan")}, "finite"),
    ],
)
def test_with_parameters_refuses_bad_values(arm, changes, match) -> None:
    with raises(ValueError, match=match):
        arm.with_parameters(changes)
    with raises(TypeError, match="mapping"):
        arm.with_parameters([("link2.mass", 1.0)])


def test_a_perturbed_plant_runs_without_compiling(arm, monkeypatch) -> None:
    """After one run, a run of a perturbed plant on every engine builds nothing: no C
    compiler, no new integrator, no new CasADi Function of the loop."""
    import subprocess

    import casadi as ca

    from hedgedyn.control import PID, PIDGains

    gains = PIDGains(
        kp=[100.0, 60.0, 25.0, 20.0], ki=[2000.0, 800.0, 150.0, 350.0], kd=[0.2, 0.2, 1.0, 0.01]
    )
    pid = PID(gains, dt=1e-3, u_max=arm.rated_voltage, name="PID")
    ref = hd.paper.reference("top")
    runs = {}
    for engine in ("continuous", "rk4", "sampled"):
        runs[engine] = hd.simulate(arm, pid, ref, t_final=0.05, engine=engine)
    other = arm.with_parameters({"supply.bulk_modulus": 1.2e9, "link3.mass": 25.0})

    def refuse(*args, **kwargs):
        raise AssertionError(f"compiled or built again: {args[:1]}")

    monkeypatch.setattr(subprocess, "run", refuse)
    monkeypatch.setattr(ca, "integrator", refuse)
    for engine in ("continuous", "rk4", "sampled"):
        res = hd.simulate(other, pid, ref, t_final=0.05, engine=engine)
        assert res.success
        # the other plant's own dynamics: its states differ from the nominal run's
        assert np.max(np.abs(res.x[-1] - runs[engine].x[-1])) > 1e-3


def test_a_perturbed_plant_run_equals_an_independent_integration(arm) -> None:
    """The continuous engine on a perturbed plant against SciPy's Radau on the oracle rates
    of that plant (Pinocchio + numeric actuators) with a continuous PID typed here."""
    from scipy.integrate import solve_ivp

    other = arm.with_parameters(_CHANGES)
    ref = hd.paper.reference("top")
    x0 = hd.paper.initial_state("top", other)
    kp, ki = np.array([100.0, 60.0, 25.0, 20.0]), np.array([2000.0, 800.0, 150.0, 350.0])
    kd = np.array([0.2, 0.2, 1.0, 0.01])
    pid = hd.control.PID(
        hd.control.PIDGains(kp=kp, ki=ki, kd=kd), dt=1e-3, u_max=other.rated_voltage, name="PID"
    )
    n = 4
    u_max = other.rated_voltage

    def rhs(t, x):
        q, qd = x[:n], x[n : 2 * n]
        q_ref, qd_ref, _ = ref(float(t))
        e = q_ref - q
        v = kp * e + x[3 * n :] + kd * (qd_ref - qd)
        u = np.clip(v, -u_max, u_max)
        pushing = (v != u) & (np.sign(ki * e) == np.sign(v))
        return np.concatenate([_oracle_rates(other, x[: 3 * n], u), np.where(pushing, 0, ki * e)])

    t = np.linspace(0.0, 0.3, 301)
    sol = solve_ivp(
        rhs,
        (0, 0.3),
        np.concatenate([x0, np.zeros(n)]),
        method="Radau",
        t_eval=t,
        rtol=1e-10,
        atol=1e-11,
    )
    tight = IdasOptions(
        reltol=1e-10,
        atol_angle=1e-11,
        atol_velocity=1e-10,
        atol_torque=1e-7,
        atol_acceleration=1e-8,
    )
    res = hd.simulate(other, pid, ref, t_final=0.3, x0=x0, options=tight)
    assert np.max(np.abs(res.q - sol.y[:n].T)) < 1e-8


# ---------------------------------------------------------------------------- issue 21, item 7
def test_item7_with_parameters_follows_the_same_range_rule(arm) -> None:
    from hedgedyn.errors import HedgedynWarning, InputError

    for value in (0.3e9, 1e30):
        with raises(InputError, match="supply.bulk_modulus = .* outside its declared range"):
            arm.with_parameters({"supply.bulk_modulus": value})
    with pytest.warns(HedgedynWarning, match="outside its declared range"):
        soft = arm.with_parameters({"supply.bulk_modulus": 0.3e9}, outside_range="warn")
    assert soft.hydraulic_params.supply.bulk_modulus == 0.3e9
    assert soft.structure is arm.structure  # the same compiled functions


@pytest.mark.parametrize("params", ["x", "params.toml", {"supply": 1}, 3.0])
def test_item8_default_params_must_be_hydraulic_params(params) -> None:
    with raises(TypeError, match=r"params must be a HydraulicParams .*load_params.*got "):
        HydraulicArm.default(params=params)
    with raises(TypeError, match=r"params must be a HydraulicParams"):
        HydraulicArm(
            hd.HydraulicArm.default().rigid_body,
            hd.HydraulicArm.default().actuators,
            params=params,
        )


@pytest.mark.timeout(120)
@pytest.mark.parametrize("engine", ["sampled", "continuous"])
def test_item8_idas_failure_carries_the_time_idas_reached(engine, capfd) -> None:
    # IDAS prints "At t = 3.75e-06, mxstep steps taken ..." on the C stderr and CasADi raises
    # without the time: the message must carry it, and nothing reach the terminal
    arm = HydraulicArm.default()
    ctrl = hd.paper.controller("PID", arm)
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    opts = IdasOptions(max_num_steps=3)
    capfd.readouterr()
    with raises(SimulationError, match=r"failed at t = [0-9.e-]+ s: IDAS: mxstep steps") as info:
        hd.simulate(arm, ctrl, ref, t_final=0.05, x0=x0, engine=engine, options=opts)
    assert 0 < info.value.time < 1e-3  # inside the first sample, not its start (t = 0)
    assert f"{info.value.time:g}" in str(info.value)
    assert "At t" not in capfd.readouterr().err
    res = hd.simulate(
        arm, ctrl, ref, t_final=0.05, x0=x0, engine=engine, options=opts, raise_on_failure=False
    )
    assert not res.success and "mxstep" in res.message


@pytest.mark.parametrize("engine", ["sampled", "continuous", "rk4"])
def test_item8_x0_outside_physics_fails_at_t0_without_idas_on_stderr(engine, capfd) -> None:
    arm = HydraulicArm.default()
    x0 = hd.paper.initial_state("top", arm).copy()
    x0[2 * arm.n_joints] = 1e12  # a torque of 1e12 N m: a load pressure of 6e9 MPa
    capfd.readouterr()
    with raises(PhysicsError, match=r"failed at t = 0 s: joint 1: load pressure"):
        hd.simulate(arm, hd.paper.controller("PID", arm), hd.paper.reference("top"),
                    t_final=0.05, x0=x0, engine=engine)  # fmt: skip
    assert capfd.readouterr().err == ""
