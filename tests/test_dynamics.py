"""Tests of hedgedyn.dynamics: Pinocchio reference, CasADi twin, point-mass Lagrangian oracle.

Oracles: finite differences (M-dot, dV/dq), the algebraic identities of Lagrangian mechanics
(M SPD, M-dot - 2C skew, T = 1/2 v'Mv), Pinocchio (for the CasADi twin), an independent
point-mass Lagrangian derived by CasADi AD from the D-H chain of Eq. (2) (for Pinocchio),
an XML read of the URDF (for the model description), and conservation of energy.
"""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from conftest import raises
from scipy.integrate import solve_ivp

import hedgedyn
from hedgedyn.dynamics import (
    STANDARD_GRAVITY,
    PointMassArm,
    RigidBodyModel,
    SymbolicDynamics,
    UnsupportedModelError,
)

N_CONFIGS = 8  # seeded random configurations per check
# Round-off of the algorithms is ~1e-15 relative; the brief's tolerance for the twin and the
# oracle is 1e-10, applied relative to the size of the reference (entries of M reach ~1e3
# kg m^2 and of G ~3e3 N m on the hedge arm, so a purely absolute 1e-10 would test round-off).
TWIN_RTOL = 1e-10


def _erd_urdf(relative: str) -> Path:
    """A URDF of example-robot-data (data-only package, located through its metadata)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    path = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relative}")))
    if not path.is_file():
        pytest.skip(f"example-robot-data has no {relative}")
    return path


ROBOTS = {
    "hedge": lambda: None,
    "ur5": lambda: _erd_urdf("ur_description/urdf/ur5_robot.urdf"),
    "panda": lambda: _erd_urdf("panda_description/urdf/panda.urdf"),
}


@pytest.fixture(scope="module")
def hedge() -> RigidBodyModel:
    return RigidBodyModel.from_urdf()


_CACHE: dict[str, RigidBodyModel] = {}


def _robot(name: str) -> RigidBodyModel:
    if name not in _CACHE:
        _CACHE[name] = RigidBodyModel.from_urdf(ROBOTS[name]())
    return _CACHE[name]


@pytest.fixture(params=list(ROBOTS))
def robot(request: pytest.FixtureRequest) -> RigidBodyModel:
    return _robot(request.param)


def _states(rb: RigidBodyModel, seed: int, n: int = N_CONFIGS):
    """Seeded random (q, v, a, tau): q uniform within the URDF limits."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.uniform(rb.lower_limits, rb.upper_limits)
        v = rng.normal(0.0, 1.0, rb.nq)
        a = rng.normal(0.0, 1.0, rb.nq)
        tau = rng.normal(0.0, 1.0, rb.nq) * np.maximum(rb.effort_limits, 1.0) * 0.05
        yield q, v, a, tau


def _close(actual, expected, rtol: float, what: str) -> None:
    actual = np.asarray(actual, dtype=np.float64).reshape(np.shape(expected))
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=0.0, atol=rtol * scale, err_msg=what)


# ------------------------------------------------------------------------------- description


def test_hedge_model_matches_urdf_xml(hedge: RigidBodyModel) -> None:
    """Joint names, limits and masses equal an independent XML read of the URDF."""
    root = ET.parse(hedgedyn.urdf_path()).getroot()
    joints = [j for j in root.iter("joint") if j.get("type") == "revolute"]
    assert hedge.nq == 4
    assert hedge.joint_names == tuple(j.get("name") for j in joints)
    lower = [float(j.find("limit").get("lower")) for j in joints]
    upper = [float(j.find("limit").get("upper")) for j in joints]
    np.testing.assert_array_equal(hedge.lower_limits, lower)
    np.testing.assert_array_equal(hedge.upper_limits, upper)
    masses = [float(m.get("value")) for m in root.iter("mass")]
    assert hedge.total_mass == pytest.approx(sum(masses), rel=1e-15)
    np.testing.assert_array_equal(hedge.gravity_vector, [0.0, 0.0, -STANDARD_GRAVITY])
    assert "hedge_trimmer" in repr(hedge)


def test_point_mass_arm_defaults_are_the_urdf_values() -> None:
    """The oracle's constants are the paper's lengths (section 2.1) and the URDF's masses."""
    arm = PointMassArm()
    assert arm.lengths == (0.300, 1.190, 1.037, 0.330)  # 300, 1190, 1037, 330 mm
    root = ET.parse(hedgedyn.urdf_path()).getroot()
    links = {link.get("name"): link for link in root.iter("link")}
    for i, m in enumerate(arm.masses, start=1):
        inertial = links[f"link{i}"].find("inertial")
        assert float(inertial.find("mass").get("value")) == m
        inertia = inertial.find("inertia")
        assert [float(inertia.get(k)) for k in ("ixx", "iyy", "izz")] == [arm.point_inertia] * 3
        assert [float(inertia.get(k)) for k in ("ixy", "ixz", "iyz")] == [0.0] * 3


# ------------------------------------------------------------------------------- properties


def test_mass_matrix_symmetric_positive_definite(robot: RigidBodyModel) -> None:
    for q, *_ in _states(robot, seed=1):
        M = robot.mass_matrix(q)
        np.testing.assert_array_equal(M, M.T)
        eig = np.linalg.eigvalsh(M)
        assert eig.min() > 0.0, f"M({q}) has eigenvalues {eig}"


def test_mdot_minus_two_c_is_skew_symmetric(robot: RigidBodyModel) -> None:
    """dM/dt along (q, v) by central differences; N = dM/dt - 2C must satisfy N + N^T = 0."""
    h = 1e-6  # truncation ~h^2 |M'''| ~ 1e-10, round-off ~1e-16 |M| / h ~ 1e-10 |M|
    for q, v, *_ in _states(robot, seed=2):
        Mdot = (robot.mass_matrix(q + h * v) - robot.mass_matrix(q - h * v)) / (2 * h)
        N = Mdot - 2.0 * robot.coriolis_matrix(q, v)
        scale = max(1.0, np.abs(Mdot).max())
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-7 * scale)
        # and dM/dt = C + C^T (the same property written without the skew matrix)
        C = robot.coriolis_matrix(q, v)
        np.testing.assert_allclose(Mdot, C + C.T, atol=1e-7 * scale)


def test_gravity_is_gradient_of_potential_energy(robot: RigidBodyModel) -> None:
    h = 1e-5  # truncation ~h^2 |V'''| ~ 1e-7, round-off ~1e-16 |V| / h ~ 1e-8
    for q, *_ in _states(robot, seed=3):
        fd = np.array(
            [
                (robot.potential_energy(q + h * e) - robot.potential_energy(q - h * e)) / (2 * h)
                for e in np.eye(robot.nq)
            ]
        )
        _close(robot.gravity(q), fd, 1e-7, "G vs dV/dq")


def test_kinetic_energy_is_quadratic_form_of_mass_matrix(robot: RigidBodyModel) -> None:
    for q, v, *_ in _states(robot, seed=4):
        _close(robot.kinetic_energy(q, v), 0.5 * v @ robot.mass_matrix(q) @ v, 1e-12, "T")


def test_bias_and_inverse_dynamics_decompose(robot: RigidBodyModel) -> None:
    """RNEA = M a + C v + G, nonLinearEffects = C v + G (CRBA/Coriolis/gravity as oracle)."""
    for q, v, a, _ in _states(robot, seed=5):
        M, C, G = robot.mass_matrix(q), robot.coriolis_matrix(q, v), robot.gravity(q)
        _close(robot.bias(q, v), C @ v + G, 1e-12, "bias")
        _close(robot.inverse_dynamics(q, v, a), M @ a + C @ v + G, 1e-12, "rnea")


def test_forward_and_inverse_dynamics_are_inverse(robot: RigidBodyModel) -> None:
    for q, v, a, tau in _states(robot, seed=6):
        # cond(M) < 1e3 on these configurations: 1e-10 leaves a margin of 1e2 over round-off
        _close(robot.forward_dynamics(q, v, robot.inverse_dynamics(q, v, a)), a, 1e-10, "aba")
        _close(robot.inverse_dynamics(q, v, robot.forward_dynamics(q, v, tau)), tau, 1e-10, "rn")


def test_gravity_option_scales_gravity_torque(hedge: RigidBodyModel) -> None:
    moon = RigidBodyModel.from_urdf(gravity=1.62)
    for q, *_ in _states(hedge, seed=7, n=3):
        _close(moon.gravity(q), hedge.gravity(q) * 1.62 / STANDARD_GRAVITY, 1e-14, "G(g)")


def test_passive_motion_conserves_energy(hedge: RigidBodyModel) -> None:
    """tau = 0, no friction: T + V constant over 5 s (DOP853, rtol = atol = 1e-12)."""
    zero = np.zeros(4)
    q0 = np.array([0.3, 0.8, -1.2, -0.5])  # arm raised, within the URDF limits
    v0 = np.array([0.5, -0.3, 0.4, 0.2])

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[4:], hedge.forward_dynamics(x[:4], x[4:], zero)])

    sol = solve_ivp(
        rhs, (0.0, 5.0), np.concatenate([q0, v0]), method="DOP853", rtol=1e-12, atol=1e-12,
        t_eval=np.linspace(0.0, 5.0, 201),
    )  # fmt: skip
    assert sol.success, sol.message
    T = np.array([hedge.kinetic_energy(x[:4], x[4:]) for x in sol.y.T])
    V = np.array([hedge.potential_energy(x[:4]) for x in sol.y.T])
    E = T + V
    # the motion exchanges energy: otherwise conservation would be trivial
    assert T.max() - T.min() > 0.5 * T.max()
    # drift relative to the largest kinetic energy reached (the energy exchanged), and to E0
    assert np.max(np.abs(E - E[0])) < 1e-6 * T.max()
    assert np.max(np.abs(E - E[0])) < 1e-6 * abs(E[0])


# ------------------------------------------------------------------------------- the twin


def test_symbolic_twin_equals_pinocchio(robot: RigidBodyModel) -> None:
    sym = robot.symbolic
    assert sym.nq == robot.nq
    assert sym.method == "rnea-crba"
    for q, v, a, tau in _states(robot, seed=8):
        C = robot.coriolis_matrix(q, v)
        _close(sym.mass_matrix(q), robot.mass_matrix(q), TWIN_RTOL, "M")
        _close(sym.coriolis(q, v), C @ v, TWIN_RTOL, "Cv")
        # Pinocchio's computeCoriolisMatrix is the Christoffel-symbol C
        _close(sym.coriolis_matrix(q, v), C, TWIN_RTOL, "C")
        _close(sym.gravity(q), robot.gravity(q), TWIN_RTOL, "G")
        _close(sym.bias(q, v), robot.bias(q, v), TWIN_RTOL, "bias")
        _close(sym.inverse_dynamics(q, v, a), robot.inverse_dynamics(q, v, a), TWIN_RTOL, "ID")
        _close(sym.forward_dynamics(q, v, tau), robot.forward_dynamics(q, v, tau), 1e-10, "FD")
        _close(sym.kinetic_energy(q, v), robot.kinetic_energy(q, v), TWIN_RTOL, "T")
        _close(sym.potential_energy(q), robot.potential_energy(q), TWIN_RTOL, "V")


def test_symbolic_twin_includes_armature(hedge: RigidBodyModel) -> None:
    """A rotor inertia (armature) enters M, RNEA and ABA in both implementations alike."""
    model = hedge.pinocchio_model
    model.armature = np.array([0.1, 0.2, 0.3, 0.4])
    rb = RigidBodyModel(model)
    for q, v, a, tau in _states(rb, seed=9, n=3):
        np.testing.assert_allclose(
            np.diag(rb.mass_matrix(q) - hedge.mass_matrix(q)), model.armature, rtol=1e-9
        )
        _close(rb.symbolic.mass_matrix(q), rb.mass_matrix(q), TWIN_RTOL, "M")
        _close(rb.symbolic.inverse_dynamics(q, v, a), rb.inverse_dynamics(q, v, a), 1e-10, "ID")
        _close(rb.symbolic.forward_dynamics(q, v, tau), rb.forward_dynamics(q, v, tau), 1e-10, "")


def test_symbolic_twin_embeds_in_sx_and_mx_graphs(hedge: RigidBodyModel) -> None:
    """Called with SX it inlines (an SX expression); with MX it becomes a call node."""
    sym = hedge.symbolic
    q, v, tau = ca.SX.sym("q", 4), ca.SX.sym("v", 4), ca.SX.sym("tau", 4)
    qdd = sym.forward_dynamics(q, v, tau)
    assert isinstance(qdd, ca.SX)
    ode = ca.Function("ode", [q, v, tau], [ca.vertcat(v, qdd)])
    qm, vm, tm = ca.MX.sym("q", 4), ca.MX.sym("v", 4), ca.MX.sym("tau", 4)
    res = ca.Function(
        "res", [qm, vm, tm], [sym.inverse_dynamics(qm, vm, sym.forward_dynamics(qm, vm, tm)) - tm]
    )
    for q0, v0, _, tau0 in _states(hedge, seed=10, n=3):
        _close(ode(q0, v0, tau0)[4:], hedge.forward_dynamics(q0, v0, tau0), 1e-10, "SX")
        _close(res(q0, v0, tau0), np.zeros(4), 1e-10, "MX")


def test_symbolic_functions_have_named_io(hedge: RigidBodyModel) -> None:
    sym = hedge.symbolic
    expected = {
        "mass_matrix": (["q"], ["M"]),
        "coriolis_matrix": (["q", "v"], ["C"]),
        "coriolis": (["q", "v"], ["Cv"]),
        "gravity": (["q"], ["G"]),
        "bias": (["q", "v"], ["b"]),
        "inverse_dynamics": (["q", "v", "a"], ["tau"]),
        "forward_dynamics": (["q", "v", "tau"], ["a"]),
        "kinetic_energy": (["q", "v"], ["T"]),
        "potential_energy": (["q"], ["V"]),
    }
    functions = sym.functions()
    assert set(functions) == set(expected)
    for name, (ins, outs) in expected.items():
        f = functions[name]
        assert f.name_in() == ins and f.name_out() == outs, name
    assert hedge.symbolic is sym  # built once


def test_symbolic_c_satisfies_skew_property_exactly(robot: RigidBodyModel) -> None:
    """With dM/dt by AD (jtimes) the property holds to round-off on the twin."""
    sym = robot.symbolic
    q, v = ca.SX.sym("q", robot.nq), ca.SX.sym("v", robot.nq)
    Mdot = ca.Function("Mdot", [q, v], [ca.jtimes(sym.mass_matrix(q), q, v)])
    for q0, v0, *_ in _states(robot, seed=11, n=3):
        N = np.array(Mdot(q0, v0)) - 2.0 * np.array(sym.coriolis_matrix(q0, v0))
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-12 * max(1.0, np.abs(N).max()))


# ------------------------------------------------------------------------------- oracle


@pytest.fixture(scope="module")
def lagrangian() -> SymbolicDynamics:
    return PointMassArm().symbolic()


def test_point_mass_lagrangian_equals_pinocchio(
    hedge: RigidBodyModel, lagrangian: SymbolicDynamics
) -> None:
    """The independent point-mass Lagrangian (D-H chain, AD) equals Pinocchio on the URDF.

    The oracle includes the URDF's 1e-4 kg m^2 isotropic inertias, so the match is to round-off
    (without them M would differ by up to 4e-4 kg m^2, far above 1e-10 relative).
    """
    assert lagrangian.method == "point-mass-lagrangian"
    for q, v, a, tau in _states(hedge, seed=12):
        _close(lagrangian.mass_matrix(q), hedge.mass_matrix(q), TWIN_RTOL, "M")
        _close(lagrangian.coriolis_matrix(q, v), hedge.coriolis_matrix(q, v), TWIN_RTOL, "C")
        _close(lagrangian.gravity(q), hedge.gravity(q), TWIN_RTOL, "G")
        _close(lagrangian.bias(q, v), hedge.bias(q, v), TWIN_RTOL, "b")
        _close(lagrangian.inverse_dynamics(q, v, a), hedge.inverse_dynamics(q, v, a), 1e-10, "")
        _close(
            lagrangian.forward_dynamics(q, v, tau), hedge.forward_dynamics(q, v, tau), 1e-10, ""
        )
        _close(lagrangian.kinetic_energy(q, v), hedge.kinetic_energy(q, v), TWIN_RTOL, "T")
        _close(lagrangian.potential_energy(q), hedge.potential_energy(q), TWIN_RTOL, "V")


def test_regularising_inertia_is_what_separates_point_masses(hedge: RigidBodyModel) -> None:
    """Without the 1e-4 inertia the oracle's M differs from the URDF's by I0 * (axis terms)."""
    bare = PointMassArm(point_inertia=0.0).symbolic()
    q = np.array([0.2, 0.9, -1.0, -0.4])
    dM = hedge.mass_matrix(q) - np.array(bare.mass_matrix(q))
    # 1/2 I0 |w_i|^2 with w_1 = qd1 z0, w_i = qd1 z0 + (qd2 + .. + qdi) z1, z0 . z1 = 0
    expected = 1e-4 * np.array([[4, 0, 0, 0], [0, 3, 2, 1], [0, 2, 2, 1], [0, 1, 1, 1]])
    np.testing.assert_allclose(dM, expected, atol=1e-11)


def test_eq8_shapes_errata(hedge: RigidBodyModel) -> None:
    """Eq. (8) prints C(theta, theta_dot) in R^4 and G a 'gravity matrix' in R^4.

    C multiplies theta_dot, so it is a 4x4 matrix; only the product C theta_dot is in R^4. G is
    a vector. See docs/errata/dynamics.rst.
    """
    q, v = np.array([0.1, 0.7, -0.9, -0.3]), np.array([0.3, 0.2, -0.1, 0.4])
    assert hedge.coriolis_matrix(q, v).shape == (4, 4)
    assert (hedge.coriolis_matrix(q, v) @ v).shape == (4,)
    assert hedge.gravity(q).shape == (4,)
    # C is not determined by the vector C v: C' = C + S with S v = 0 has the same product but
    # dM/dt - 2C' = (dM/dt - 2C) - 2S is not skew unless S is, so the matrix is the content.
    C = hedge.coriolis_matrix(q, v)
    w = np.cross(v[:3], [0.0, 0.0, 1.0])
    S = np.outer([1.0, 0.0, 0.0, 0.0], [*w, 0.0])  # S v = e1 (w . v[:3]) = 0
    np.testing.assert_allclose((C + S) @ v, C @ v, atol=1e-12)
    assert np.abs(S + S.T).max() > 0.1


# ------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        (np.zeros(3), ValueError, r"q must have shape \(4,\)"),
        (np.zeros((4, 1)), ValueError, r"shape \(4, 1\)"),
        ([0.0, np.nan, 0.0, 0.0], ValueError, r"q must be finite.*\[1\]"),
        ([0.0, 0.0, np.inf, 0.0], ValueError, r"non-finite entries \[2\]"),
        (["a", "b", "c", "d"], TypeError, "q must be an array of 4 real numbers"),
        (None, ValueError, "q must have shape"),
    ],
)
def test_bad_configuration_raises(hedge: RigidBodyModel, value, error, match) -> None:
    with raises(error, match=match):
        hedge.mass_matrix(value)


def test_bad_velocity_and_torque_name_the_argument(hedge: RigidBodyModel) -> None:
    q = np.zeros(4)
    with raises(ValueError, match="v must be finite"):
        hedge.bias(q, [0.0, 0.0, np.nan, 0.0])
    with raises(ValueError, match=r"a must have shape \(4,\)"):
        hedge.inverse_dynamics(q, q, np.zeros(5))
    with raises(ValueError, match="tau must be finite"):
        hedge.forward_dynamics(q, q, [np.inf, 0.0, 0.0, 0.0])


_URDF_TEMPLATE = """<?xml version="1.0"?>
<robot name="bad">
  <link name="base"/>
  <link name="body">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>
    </inertial>
  </link>
  <joint name="j" type="{kind}">
    <parent link="base"/><child link="body"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
"""


@pytest.mark.parametrize(
    ("kind", "match"),
    [
        ("floating", "joint 'j' is JointModelFreeFlyer, a floating joint"),
        ("continuous", "joint 'j' is JointModelRUBZ, a continuous joint"),
        ("planar", "joint 'j' is JointModelPlanar, a planar joint"),
    ],
)
def test_unsupported_urdf_raises(tmp_path: Path, kind: str, match: str) -> None:
    path = tmp_path / f"{kind}.urdf"
    path.write_text(_URDF_TEMPLATE.format(kind=kind))
    with raises(UnsupportedModelError, match=match):
        RigidBodyModel.from_urdf(path)


def test_supported_prismatic_urdf_loads(tmp_path: Path) -> None:
    """A prismatic joint along z: M = m, G = m g (Newton's second law as oracle)."""
    path = tmp_path / "slider.urdf"
    path.write_text(_URDF_TEMPLATE.format(kind="prismatic"))
    rb = RigidBodyModel.from_urdf(path)
    np.testing.assert_allclose(rb.mass_matrix([0.3]), [[1.0]], rtol=1e-15)
    np.testing.assert_allclose(rb.gravity([0.3]), [STANDARD_GRAVITY], rtol=1e-15)
    np.testing.assert_allclose(rb.symbolic.forward_dynamics(0.3, 0.0, 0.0), -STANDARD_GRAVITY)


def test_floating_base_model_rejected(hedge: RigidBodyModel) -> None:
    model = pin.buildModelFromUrdf(str(hedgedyn.urdf_path()), pin.JointModelFreeFlyer())
    with raises(UnsupportedModelError, match="floating joint"):
        RigidBodyModel(model)
    with raises(UnsupportedModelError, match="floating joint"):
        SymbolicDynamics.from_model(model)


def test_bad_sources_raise(tmp_path: Path) -> None:
    with raises(FileNotFoundError, match="does not exist"):
        RigidBodyModel.from_urdf(tmp_path / "missing.urdf")
    garbage = tmp_path / "garbage.urdf"
    garbage.write_text("this is not xml")
    with raises(ValueError, match="could not parse"):
        RigidBodyModel.from_urdf(garbage)
    with raises(ValueError, match="gravity must be a finite number"):
        RigidBodyModel.from_urdf(gravity=float("nan"))
    with raises(TypeError, match=r"pinocchio\.Model"):
        RigidBodyModel("hedge_trimmer.urdf")  # type: ignore[arg-type]
    with raises(UnsupportedModelError, match="no joint"):
        RigidBodyModel(pin.Model())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lengths": (0.3, 1.19, 1.037)}, "lengths must be 4 positive"),
        ({"masses": (40.0, -1.0, 30.0, 35.0)}, "masses must be 4 positive"),
        ({"point_inertia": -1e-4}, "point_inertia must be >= 0"),
        ({"gravity": float("inf")}, "gravity must be finite"),
    ],
)
def test_point_mass_arm_validates(kwargs: dict, match: str) -> None:
    with raises(ValueError, match=match):
        PointMassArm(**kwargs)


# ---------------------------------------------------------------------------- parametric twin
def test_parametric_twin_equals_pinocchio_for_changed_inertias() -> None:
    """Oracle: Pinocchio's RNEA/CRBA/gravity of a model whose inertias were changed through
    Pinocchio's own Inertia type, against the one parametric twin fed the new values."""
    from hedgedyn.dynamics import (
        ParametricDynamics,
        RigidBodyModel,
        inertial_parameters,
        with_inertial_parameters,
    )

    rb = RigidBodyModel.from_urdf()
    twin = ParametricDynamics.from_model(rb.pinocchio_model)
    rng = np.random.default_rng(7)
    changes = {
        "link1.mass": 42.0,
        "link2.com_x": 1.0,
        "link2.com_y": 0.05,
        "link3.mass": 28.0,
        "link3.ixx": 0.3,
        "link3.ixy": 1e-5,
        "link4.com_z": -0.02,
        "link4.izz": 0.5,
    }
    model = with_inertial_parameters(rb.pinocchio_model, changes)
    other = RigidBodyModel(model)
    names, values = inertial_parameters(model)
    assert names == twin.names and len(names) == 40
    for _ in range(5):
        q, v, a = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4), rng.uniform(-2, 2, 4)
        np.testing.assert_allclose(
            np.asarray(twin.inverse_dynamics(q, v, a, values)).ravel(),
            other.inverse_dynamics(q, v, a),
            rtol=1e-10,
            atol=1e-9,
        )
        np.testing.assert_allclose(
            np.asarray(twin.mass_matrix(q, values)), other.mass_matrix(q), rtol=1e-10, atol=1e-10
        )
        np.testing.assert_allclose(
            np.asarray(twin.gravity(q, values)).ravel(), other.gravity(q), rtol=1e-10, atol=1e-9
        )
        np.testing.assert_allclose(
            np.asarray(twin.bias(q, v, values)).ravel(), other.bias(q, v), rtol=1e-10, atol=1e-9
        )


def test_inertial_parameters_read_the_urdf() -> None:
    from hedgedyn.dynamics import RigidBodyModel, inertial_parameters, kinematic_key

    rb = RigidBodyModel.from_urdf()
    names, values = inertial_parameters(rb.pinocchio_model)
    v = dict(zip(names, values, strict=True))
    # urdf/hedge_trimmer.urdf: point masses 40, 45, 30, 35 kg with 1e-4 kg m^2 regularisers
    assert [v[f"link{i}.mass"] for i in range(1, 5)] == [40.0, 45.0, 30.0, 35.0]
    assert v["link3.ixx"] == 1e-4 and v["link3.ixy"] == 0.0
    # the kinematic key ignores inertias, not geometry
    from hedgedyn.dynamics import with_inertial_parameters

    m2 = with_inertial_parameters(rb.pinocchio_model, {"link2.mass": 10.0})
    assert kinematic_key(m2) == kinematic_key(rb.pinocchio_model)


def test_item8_a_corrupt_urdf_says_why_without_printing_to_stderr(tmp_path: Path, capfd) -> None:
    bad = tmp_path / "corrupt.urdf"
    bad.write_text('<robot name="x"><link name="a"/><joint name="j" type="revolute">\n')
    capfd.readouterr()
    with raises(ValueError, match=r"corrupt\.urdf.*\(urdfdom: .*XML_ERROR_PARSING"):
        RigidBodyModel.from_urdf(bad)
    assert capfd.readouterr().err == ""  # urdfdom's C++ lines are in the message only
