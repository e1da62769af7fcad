"""Tests of hedgedyn.kinematics against independent oracles.

Oracles: Pinocchio and yourdfpy on the packaged URDF (forward kinematics, Jacobian), the
product of elementary D-H transforms, central finite differences, numpy.linalg.solve of the
quintic's 6x6 boundary-value system. The paper's trajectories and the audit of their printed
coefficients are in tests/test_paper_trajectories.py.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from conftest import raises
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as npoly

import hedgedyn
from hedgedyn.kinematics import (
    LINK_LENGTHS,
    QuinticTrajectory,
    UnreachableError,
    forward_kinematics,
    inverse_kinematics,
    jacobian,
    joint_frames,
)

L1, L2, L3, L4 = LINK_LENGTHS
TOL_POSE = 1e-12  # FK of the same geometry, three implementations: rounding only
TOL_IK = 1e-9  # m and rad: IK round trip (atan2 / sqrt conditioning near the reach limits)
RNG = np.random.default_rng(20240615)
Q_RANDOM = RNG.uniform(-math.pi, math.pi, size=(200, 4))
# The paper's initial configuration, the constant terms of Eq. (6) and (7) (rad).
Q0_PAPER = np.array([0.0, 2.1, -2.1, -1.1])


@pytest.fixture(scope="module")
def pin_model() -> tuple[pin.Model, pin.Data, int]:
    model = pin.buildModelFromUrdf(str(hedgedyn.urdf_path()))
    return model, model.createData(), model.getFrameId("tool")


@pytest.fixture(scope="module")
def urdf() -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(hedgedyn.urdf_path()))


def _rz(a: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return T


def _rx(a: float) -> np.ndarray:
    T = np.eye(4)
    T[1:3, 1:3] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return T


def _trans(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def _dh_product(q: np.ndarray) -> np.ndarray:
    """Standard D-H chain of Eq. (2): Rz(q1) Tz(L1) Rx(pi/2) Rz(q2) Tx(L2) Rz(q3) Tx(L3) ..."""
    return (
        _rz(q[0])
        @ _trans(z=L1)
        @ _rx(math.pi / 2)
        @ _rz(q[1])
        @ _trans(x=L2)
        @ _rz(q[2])
        @ _trans(x=L3)
        @ _rz(q[3])
        @ _trans(x=L4)
    )


def _wrap(a: float) -> float:
    return math.remainder(a, 2 * math.pi)


# --- forward kinematics ----------------------------------------------------------------------


def test_link_lengths_are_the_papers() -> None:
    # Section 2.1: 300 mm, 1190 mm, 1037 mm, 330 mm.
    np.testing.assert_array_equal(LINK_LENGTHS * 1000.0, [300.0, 1190.0, 1037.0, 330.0])
    with pytest.raises(ValueError):  # NumPy's read-only array
        LINK_LENGTHS[0] = 1.0


def test_fk_equals_pinocchio_and_yourdfpy(pin_model, urdf) -> None:
    model, data, tool = pin_model
    for q in Q_RANDOM:
        T = forward_kinematics(q)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(T, data.oMf[tool].homogeneous, rtol=0, atol=TOL_POSE)
        urdf.update_cfg(q)
        np.testing.assert_allclose(
            T, urdf.get_transform("tool", "base_link"), rtol=0, atol=TOL_POSE
        )


def test_joint_frames_equal_pinocchios_joint_and_tool_placements(pin_model) -> None:
    # Oracle: Pinocchio's placements of the URDF's four joints (data.oMi[1:5], each after its
    # rotation) and of its tool frame.
    model, data, tool = pin_model
    F = joint_frames(Q_RANDOM)
    assert F.shape == (len(Q_RANDOM), 5, 4, 4)
    for Fi, q in zip(F, Q_RANDOM, strict=True):
        pin.framesForwardKinematics(model, data, q)
        for i in range(4):
            np.testing.assert_allclose(Fi[i], data.oMi[i + 1].homogeneous, rtol=0, atol=TOL_POSE)
        np.testing.assert_allclose(Fi[4], data.oMf[tool].homogeneous, rtol=0, atol=TOL_POSE)
    np.testing.assert_array_equal(joint_frames(Q_RANDOM[3]), F[3])  # one pose, shape (5, 4, 4)
    np.testing.assert_allclose(F[:, 4], forward_kinematics(Q_RANDOM), rtol=0, atol=TOL_POSE)
    with raises(ValueError, match="q"):
        joint_frames(np.zeros(3))


def test_fk_equals_dh_product_and_is_vectorised() -> None:
    T = forward_kinematics(Q_RANDOM)
    assert T.shape == (len(Q_RANDOM), 4, 4)
    for Ti, q in zip(T, Q_RANDOM, strict=True):
        np.testing.assert_allclose(Ti, _dh_product(q), rtol=0, atol=TOL_POSE)
        np.testing.assert_array_equal(Ti, forward_kinematics(q))


def test_fk_last_row_is_homogeneous() -> None:
    # Eq. (2) prints "z" in the bottom-right corner (docs/errata/notation.rst); it must be 1.
    T = forward_kinematics(Q_RANDOM)
    np.testing.assert_array_equal(T[:, 3, :], np.tile([0.0, 0.0, 0.0, 1.0], (len(T), 1)))
    R = T[:, :3, :3]
    np.testing.assert_allclose(
        R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-14
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)


def test_fk_stretched_arm() -> None:
    # q = 0: links 2-4 along the base x axis at height L1 (analytic).
    np.testing.assert_allclose(
        forward_kinematics(np.zeros(4))[:3, 3], [L2 + L3 + L4, 0.0, L1], atol=1e-15
    )


@pytest.mark.parametrize(
    ("q", "error"),
    [
        (np.zeros(3), ValueError),
        (np.zeros((2, 3)), ValueError),
        (np.zeros((2, 2, 4)), ValueError),
        ([0.0, math.nan, 0.0, 0.0], ValueError),
        ([0.0, math.inf, 0.0, 0.0], ValueError),
        (["a", "b", "c", "d"], TypeError),
    ],
)
def test_fk_rejects_bad_input(q, error) -> None:
    with raises(error, match="q"):
        forward_kinematics(q)
    with raises(error, match="q"):
        jacobian(q)


# --- Jacobian --------------------------------------------------------------------------------


def test_jacobian_equals_pinocchio(pin_model) -> None:
    model, data, tool = pin_model
    J = jacobian(Q_RANDOM)
    assert J.shape == (len(Q_RANDOM), 6, 4)
    for Ji, q in zip(J, Q_RANDOM, strict=True):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J_pin = pin.getFrameJacobian(model, data, tool, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(Ji, J_pin, rtol=0, atol=TOL_POSE)


def test_jacobian_equals_finite_differences() -> None:
    h = 1e-6
    for q in Q_RANDOM[:50]:
        J = jacobian(q)
        T = forward_kinematics(q)
        for i in range(4):
            dq = np.zeros(4)
            dq[i] = h
            Tp, Tm = forward_kinematics(q + dq), forward_kinematics(q - dq)
            dp = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T[:3, :3].T  # skew(omega)
            omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
            # central differences: truncation ~ h^2 * |p'''| ~ 1e-12, rounding ~ eps/h ~ 1e-10
            np.testing.assert_allclose(J[:3, i], dp, rtol=0, atol=1e-8)
            np.testing.assert_allclose(J[3:, i], omega, rtol=0, atol=1e-8)


# --- inverse kinematics ----------------------------------------------------------------------

_angles = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(q=st.tuples(_angles, _angles, _angles, _angles))
def test_ik_then_fk_returns_the_target_both_elbows(q) -> None:
    q = np.array(q)
    T = forward_kinematics(q)
    p, pitch = T[:3, 3], q[1] + q[2] + q[3]
    wrist = math.hypot(math.hypot(*p[:2]) - L4 * math.cos(pitch), p[2] - L1 - L4 * math.sin(pitch))
    if math.hypot(*p[:2]) < 1e-9 or not (abs(L2 - L3) + 1e-6 < wrist < L2 + L3 - 1e-6):
        return  # on the joint-1 axis or at a reach limit: covered by dedicated tests
    # The arm faces the target: theta1 = atan2(py, px) and the pitch is measured from the
    # horizontal direction pointing away from the joint-1 axis.
    r = L2 * math.cos(q[1]) + L3 * math.cos(q[1] + q[2]) + L4 * math.cos(pitch)
    for elbow in ("down", "up"):
        qi = inverse_kinematics(p, pitch, elbow)
        Ti = forward_kinematics(qi)
        np.testing.assert_allclose(Ti[:3, 3], p, rtol=0, atol=TOL_IK)
        assert qi[0] == pytest.approx(math.atan2(p[1], p[0]), abs=1e-15)
        if r > 0:  # same arm plane orientation as the sampled q: the same tool frame
            np.testing.assert_allclose(Ti[:3, :3], T[:3, :3], rtol=0, atol=TOL_IK)
        assert (qi[2] >= 0) if elbow == "down" else (qi[2] <= 0)
        assert abs(_wrap(qi[1] + qi[2] + qi[3] - pitch)) < TOL_IK
        assert all(-math.pi <= a <= math.pi for a in qi)
    # The branch with the sampled elbow and the arm facing the target recovers q itself.
    if r > 1e-6:
        qi = inverse_kinematics(p, pitch, "up" if q[2] < 0 else "down")
        np.testing.assert_allclose([_wrap(a) for a in qi - q], 0.0, atol=TOL_IK)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    p=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-2.5, 3.5)),
    pitch=_angles,
)
def test_ik_on_random_targets_reaches_or_raises_with_the_distance(p, pitch) -> None:
    p = np.array(p)
    # Independent geometry: distance of the wrist point from the joint-2 axis.
    wrist = math.hypot(
        math.hypot(p[0], p[1]) - L4 * math.cos(pitch), p[2] - L1 - L4 * math.sin(pitch)
    )
    out = max(wrist - (L2 + L3), abs(L2 - L3) - wrist)
    if out > 1e-9:
        with raises(UnreachableError) as info:
            inverse_kinematics(p, pitch)
        assert info.value.distance == pytest.approx(out, abs=1e-12)
        assert info.value.distance > 0
    elif out < -1e-6:
        for elbow in ("down", "up"):
            qi = inverse_kinematics(p, pitch, elbow)
            np.testing.assert_allclose(forward_kinematics(qi)[:3, 3], p, rtol=0, atol=TOL_IK)


def test_unreachable_far_target_states_target_and_distance() -> None:
    # Horizontal pitch, wrist at 5 - L4 m from the joint-2 axis: out by 5 - L4 - (L2 + L3).
    with raises(UnreachableError, match=r"\(5, 0, 0\.3\) m.*out of reach by 2\.443 m"):
        inverse_kinematics([5.0, 0.0, L1], 0.0)
    try:
        inverse_kinematics([5.0, 0.0, L1], 0.0)
    except UnreachableError as err:
        assert isinstance(err, ValueError)
        assert err.distance == pytest.approx(5.0 - L4 - L2 - L3, abs=1e-12)
        assert err.target == (5.0, 0.0, L1)


def test_unreachable_near_target_inside_the_minimum_reach() -> None:
    # Wrist point exactly on the joint-2 axis: out by |L2 - L3| = 0.153 m.
    with raises(UnreachableError, match="minimum reach") as info:
        inverse_kinematics([L4, 0.0, L1], 0.0)
    assert info.value.distance == pytest.approx(abs(L2 - L3), abs=1e-12)


def test_ik_at_full_stretch_is_accepted() -> None:
    q = inverse_kinematics([L2 + L3 + L4, 0.0, L1], 0.0)
    np.testing.assert_allclose(q, [0.0, 0.0, 0.0, 0.0], atol=1e-7)


def test_ik_on_the_joint1_axis_uses_q1_on_axis() -> None:
    # Tool straight above the base pointing down: every q1 reaches it.
    p = np.array([0.0, 0.0, 1.8])
    for q1 in (0.0, 0.7, -2.0):
        q = inverse_kinematics(p, -math.pi / 2, "up", q1_on_axis=q1)
        assert q[0] == pytest.approx(q1)
        np.testing.assert_allclose(forward_kinematics(q)[:3, 3], p, atol=TOL_IK)


def test_ik_theta4_equals_pitch_minus_theta2_theta3() -> None:
    # The corrected P/Q of Eq. (3) must agree with the pitch definition.
    for q in Q_RANDOM[:50]:
        T = forward_kinematics(q)
        pitch = q[1] + q[2] + q[3]
        try:
            qi = inverse_kinematics(T[:3, 3], pitch, "up")
        except UnreachableError:  # numerically at a reach limit
            continue
        assert abs(_wrap(qi[3] - (pitch - qi[1] - qi[2]))) < TOL_IK


@pytest.mark.parametrize(
    ("args", "kwargs", "error", "match"),
    [
        (([1.0, 0.0], 0.0), {}, ValueError, "shape"),
        (([1.0, 0.0, math.nan], 0.0), {}, ValueError, "finite"),
        (([1.0, 0.0, 1.0], math.nan), {}, ValueError, "pitch"),
        (([1.0, 0.0, 1.0], "flat"), {}, TypeError, "pitch"),
        (([1.0, 0.0, 1.0], True), {}, TypeError, "pitch"),
        (([1.0, 0.0, 1.0], [0.0]), {}, TypeError, "pitch"),
        (([1.0, 0.0, 1.0], 0.0, "sideways"), {}, ValueError, "sideways"),
        (([1.0, 0.0, 1.0], 0.0), {"q1_on_axis": math.inf}, ValueError, "q1_on_axis"),
    ],
)
def test_ik_rejects_bad_input(args, kwargs, error, match) -> None:
    with raises(error, match=match):
        inverse_kinematics(*args, **kwargs)


# --- Eq. (3) as printed, each correction shown by a failing evaluation ------------------------


def _pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    T = forward_kinematics(q)
    return T[:3, 3], T[:3, 0]


def test_eq3_m_and_n_as_printed_are_right() -> None:
    for q in Q_RANDOM[:20]:
        (px, py, pz), (nx, ny, nz) = _pose(q)
        c1, s1 = math.cos(q[0]), math.sin(q[0])
        M = pz - L1 - L4 * nz
        N = px * c1 + py * s1 - L4 * nx * c1 - L4 * ny * s1
        np.testing.assert_allclose(M, L2 * math.sin(q[1]) + L3 * math.sin(q[1] + q[2]), atol=1e-12)
        np.testing.assert_allclose(N, L2 * math.cos(q[1]) + L3 * math.cos(q[1] + q[2]), atol=1e-12)


def test_eq3_printed_theta1_loses_the_quadrant() -> None:
    q = np.array([2.5, 1.0, -0.5, -0.3])  # tool in the second quadrant, p_x < 0
    (px, py, _), _ = _pose(q)
    assert math.atan(py / px) == pytest.approx(q[0] - math.pi)  # printed: off by pi
    assert inverse_kinematics(*_pose(q)[:1], q[1] + q[2] + q[3], "up")[0] == pytest.approx(q[0])


def test_eq3_printed_theta3_and_theta2_fail_at_the_papers_initial_configuration() -> None:
    # q0 = (0, 2.1, -2.1, -1.1) of Eq. (6)/(7): |theta2|, |theta3| > pi/2, beyond one-argument
    # tan^-1, whose range is (-pi/2, pi/2); the printed theta3 also has only the + root.
    q = Q0_PAPER
    (px, py, pz), (nx, ny, nz) = _pose(q)
    c1, s1 = 1.0, 0.0
    M = pz - L1 - L4 * nz
    N = px * c1 + py * s1 - L4 * nx * c1 - L4 * ny * s1
    K = M**2 + N**2 - L2**2 - L3**2
    theta3_printed = math.atan(math.sqrt(4 * L2**2 * L3**2 - K**2) / K)
    # the + root is the elbow-down angle +2.1, shifted by -pi by the one-argument arctangent
    assert theta3_printed == pytest.approx(-q[2] - math.pi)
    c3, s3 = math.cos(q[2]), math.sin(q[2])  # even with the true theta3:
    theta2_printed = math.atan(
        (L3 * c3 * M + L2 * M - L3 * s3 * N) / (L3 * c3 * N + L2 * N + L3 * s3 * M)
    )
    assert theta2_printed == pytest.approx(q[1] - math.pi)  # right ratio, wrong quadrant
    np.testing.assert_allclose(inverse_kinematics([px, py, pz], -1.1, "up"), q, atol=TOL_IK)


def test_eq3_printed_p_and_q_are_not_l4_sin_and_cos_theta4() -> None:
    # Rotating the position by -(theta2+theta3) in the arm plane gives L4 s4 and L4 c4; the
    # printed P has +L1 c23 (should be -L1 c23) and Q has p_z (should be s23 p_z).
    for q in (Q0_PAPER, np.array([0.3, 1.2, -0.8, -1.9])):
        (px, py, pz), _ = _pose(q)
        c1, s1 = math.cos(q[0]), math.sin(q[0])
        c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
        c3, s3 = math.cos(q[2]), math.sin(q[2])
        P_printed = -c1 * s23 * px - s1 * s23 * py + c23 * pz + L2 * s3 + L1 * c23
        Q_printed = c1 * c23 * px + s1 * c23 * py + pz - L3 - L2 * c3 - L1 * s23
        P_fixed = -c1 * s23 * px - s1 * s23 * py + c23 * pz + L2 * s3 - L1 * c23
        Q_fixed = c1 * c23 * px + s1 * c23 * py + s23 * pz - L3 - L2 * c3 - L1 * s23
        assert P_fixed == pytest.approx(L4 * math.sin(q[3]), abs=1e-12)
        assert Q_fixed == pytest.approx(L4 * math.cos(q[3]), abs=1e-12)
        assert abs(P_printed - L4 * math.sin(q[3])) > 0.1
        assert abs(Q_printed - L4 * math.cos(q[3])) > 0.1
        assert abs(_wrap(math.atan2(P_printed, Q_printed) - q[3])) > 0.1


# --- quintic trajectories --------------------------------------------------------------------


def _solve_quintic(q0: float, qf: float, tf: float) -> np.ndarray:
    """Independent oracle: the 6x6 linear system of Eq. (4) under the constraints of Eq. (5)."""
    rows = []
    for t in (0.0, tf):
        rows.append([t**k for k in range(6)])
        rows.append([k * t ** (k - 1) if k >= 1 else 0.0 for k in range(6)])
        rows.append([k * (k - 1) * t ** (k - 2) if k >= 2 else 0.0 for k in range(6)])
    rhs = [q0, 0.0, 0.0, qf, 0.0, 0.0]
    return np.linalg.solve(np.array(rows), np.array(rhs))


def test_quintic_coefficients_equal_the_linear_solve() -> None:
    q0, qf = RNG.uniform(-3, 3, 5), RNG.uniform(-3, 3, 5)
    for tf in (0.5, 3.0, 10.0):
        traj = QuinticTrajectory(q0, qf, tf)
        assert traj.coefficients.shape == (6, 5)
        for j in range(5):
            expected = _solve_quintic(q0[j], qf[j], tf)
            np.testing.assert_allclose(traj.coefficients[:, j], expected, rtol=1e-10, atol=1e-14)


def test_quintic_boundary_conditions_exact() -> None:
    q0, qf = RNG.uniform(-3, 3, 4), RNG.uniform(-3, 3, 4)
    traj = QuinticTrajectory(q0, qf, 7.3)
    q, qd, qdd = traj(0.0)
    np.testing.assert_array_equal(q, q0)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    q, qd, qdd = traj(7.3)
    np.testing.assert_array_equal(q, qf)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)


def test_quintic_evaluation_equals_the_polynomial_and_its_derivatives() -> None:
    q0, qf, tf = RNG.uniform(-3, 3, 3), RNG.uniform(-3, 3, 3), 4.0
    traj = QuinticTrajectory(q0, qf, tf)
    t = np.linspace(0.0, tf, 101)
    q, qd, qdd = traj(t)
    assert q.shape == qd.shape == qdd.shape == (101, 3)
    c = traj.coefficients
    np.testing.assert_allclose(q, npoly.polyval(t, c).T, atol=1e-12)
    np.testing.assert_allclose(qd, npoly.polyval(t, npoly.polyder(c)).T, atol=1e-12)
    np.testing.assert_allclose(qdd, npoly.polyval(t, npoly.polyder(c, 2)).T, atol=1e-12)
    # Finite differences of q and qd (central, h = 1e-5 s): truncation ~ h^2 |q'''| ~ 1e-9.
    h = 1e-5
    ti = t[1:-1]
    np.testing.assert_allclose(qd[1:-1], (traj(ti + h)[0] - traj(ti - h)[0]) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(qdd[1:-1], (traj(ti + h)[1] - traj(ti - h)[1]) / (2 * h), atol=1e-7)


def test_quintic_holds_the_end_values_outside_the_interval() -> None:
    traj = QuinticTrajectory([0.0, 1.0], [1.0, -1.0], 2.0)
    q, qd, qdd = traj(np.array([-5.0, -1e-9, 2.0 + 1e-9, 100.0]))
    np.testing.assert_array_equal(q, [[0.0, 1.0], [0.0, 1.0], [1.0, -1.0], [1.0, -1.0]])
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)


def test_quintic_scalar_and_midpoint() -> None:
    # Symmetry of h(s) = 10 s^3 - 15 s^4 + 6 s^5: h(1/2) = 1/2, peak speed 15/8 Delta/tf.
    traj = QuinticTrajectory(1.0, 3.0, 4.0)
    q, qd, qdd = traj(2.0)
    assert q.shape == (1,)
    assert q[0] == pytest.approx(2.0, abs=1e-15)
    assert qd[0] == pytest.approx(15 / 8 * 2.0 / 4.0, abs=1e-15)
    assert qdd[0] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize(
    ("q0", "qf", "tf", "error", "match"),
    [
        ([0.0, 1.0], [1.0], 1.0, ValueError, "shape"),
        ([[0.0]], [[1.0]], 1.0, ValueError, "shape"),
        ([0.0], [math.nan], 1.0, ValueError, "finite"),
        ([0.0], [1.0], 0.0, ValueError, "tf"),
        ([0.0], [1.0], -2.0, ValueError, "tf"),
        ([0.0], [1.0], math.inf, ValueError, "tf"),
        ([0.0], [1.0], "10", TypeError, "tf"),
    ],
)
def test_quintic_rejects_bad_input(q0, qf, tf, error, match) -> None:
    with raises(error, match=match):
        QuinticTrajectory(q0, qf, tf)


def test_quintic_scalar_and_array_times_agree() -> None:
    traj = QuinticTrajectory(Q0_PAPER, [0.55, 1.0, -1.05, -0.5], 10.0)
    t = np.array([-1.0, 0.0, 0.37, 5, 9.99, 10.0, 12.0])
    q, qd, qdd = traj(t)
    for i, ti in enumerate(t):
        for scalar in (float(ti), np.float64(ti), np.array(ti)):
            qs, qds, qdds = traj(scalar)
            assert qs.shape == (4,)
            np.testing.assert_allclose(qs, q[i], rtol=0, atol=1e-15)
            np.testing.assert_allclose(qds, qd[i], rtol=0, atol=1e-15)
            np.testing.assert_allclose(qdds, qdd[i], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(traj(10)[0], traj.qf)  # an int time


def test_ik_accepts_numpy_scalars() -> None:
    p = np.array([1.050, -0.300, 1.700])  # the paper's "top" target point (section 3.2)
    expected = inverse_kinematics(p, -math.pi / 2, "up")
    for pitch in (np.float64(-math.pi / 2), np.array(-math.pi / 2)):
        np.testing.assert_array_equal(inverse_kinematics(p, pitch, "up"), expected)


def test_quintic_rejects_bad_times() -> None:
    traj = QuinticTrajectory([0.0], [1.0], 1.0)
    with raises(ValueError, match="finite"):
        traj([0.0, math.nan])
    with raises(ValueError, match="finite"):
        traj(math.nan)
    with raises(ValueError, match="shape"):
        traj(np.zeros((2, 2)))


def test_quintic_cache_key_names_the_trajectory() -> None:
    from hedgedyn.kinematics import QuinticTrajectory

    a = QuinticTrajectory([0.0, 1.0], [1.0, 0.0], 2.0)
    b = QuinticTrajectory(np.array([0.0, 1.0]), (1.0, 0.0), 2)
    assert a is not b and a.cache_key == b.cache_key and hash(a.cache_key) == hash(b.cache_key)
    assert QuinticTrajectory([0.0, 1.0], [1.0, 0.0], 3.0).cache_key != a.cache_key
    assert QuinticTrajectory([0.0, 1.0], [1.0, 1e-12], 2.0).cache_key != a.cache_key
