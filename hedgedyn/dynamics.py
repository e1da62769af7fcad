"""Rigid-body dynamics of Eq. (8): Pinocchio reference and CasADi symbolic twin.

The manipulator equation of the seed paper (section 4.1, Eq. 8), without the friction and
disturbance terms that :mod:`hedgedyn.plant` adds,

.. math:: M(\\theta)\\ddot\\theta + C(\\theta, \\dot\\theta)\\dot\\theta + G(\\theta) = \\tau,

is evaluated in two independent ways from the same URDF:

* :class:`RigidBodyModel`: numerical values from Pinocchio (CRBA, RNEA, ABA,
  ``computeCoriolisMatrix``, ``computeGeneralizedGravity``). This is the reference.
* :class:`SymbolicDynamics`: a CasADi ``SX`` twin written here from the constants of the same
  ``pinocchio.Model`` (joint placements, joint axes, link inertias, parents), with a recursive
  Newton-Euler algorithm for :math:`C\\dot\\theta + G` and inverse dynamics and a composite rigid
  body algorithm for :math:`M`. It is what the IDAS plant embeds in its DAE (Eq. 17).

For the hedge arm, :class:`PointMassArm` gives a third, independent derivation: the Lagrangian
:math:`L = T - V` of point masses at the ends of the D-H links of Eq. (2), differentiated by
CasADi's algorithmic differentiation (:math:`M = \\partial^2 T/\\partial\\dot\\theta^2`,
:math:`C` from Christoffel symbols, :math:`G = \\partial V/\\partial\\theta`).

All quantities are SI: rad and m for :math:`\\theta` (prismatic joints in m), N m (or N) for
:math:`\\tau`, kg m^2 for :math:`M`, J for energies.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Final

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from hedgedyn._native import captured_stderr
from hedgedyn._resources import urdf_path
from hedgedyn.errors import DataNotFoundError, InputError, InputTypeError

__all__ = [
    "INERTIAL_FIELDS",
    "STANDARD_GRAVITY",
    "ParametricDynamics",
    "PointMassArm",
    "RigidBodyModel",
    "SymbolicDynamics",
    "UnsupportedModelError",
    "inertial_parameters",
    "kinematic_key",
    "with_inertial_parameters",
]

#: Magnitude of gravity (m/s^2) along the negative base z axis. The seed paper gives no value;
#: 9.81 is Pinocchio's default ``Model.gravity`` (``Motion::Gravity981``) and differs from the
#: standard acceleration of gravity 9.80665 m/s^2 (3rd CGPM, 1901) by 0.03 %.
STANDARD_GRAVITY: Final[float] = 9.81

# Pinocchio joint models with one degree of freedom and a constant motion subspace, which the
# symbolic twin reproduces: rotation about or translation along a fixed axis of the joint frame.
_REVOLUTE: Final = frozenset(
    {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
)
_PRISMATIC: Final = frozenset(
    {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
)
# Why other joint models are rejected, for the error message.
_UNSUPPORTED_HINT: Final = {
    "JointModelFreeFlyer": "a floating joint (floating-base models are not supported)",
    "JointModelPlanar": "a planar joint",
    "JointModelSpherical": "a spherical joint",
    "JointModelSphericalZYX": "a spherical joint",
    "JointModelTranslation": "a 3-D translation joint",
    "JointModelRUBX": "a continuous joint (use type='revolute' with limits instead)",
    "JointModelRUBY": "a continuous joint (use type='revolute' with limits instead)",
    "JointModelRUBZ": "a continuous joint (use type='revolute' with limits instead)",
    "JointModelRevoluteUnboundedUnaligned": (
        "a continuous joint (use type='revolute' with limits instead)"
    ),
    "JointModelMimic": "a mimic joint",
}
# Rotation-matrix entries below this magnitude are rounding residue of cos(pi/2) in URDF rpy
# angles (6.1e-17); they are set to exactly zero in the twin so that CasADi drops the products.
# The change in any result is below 1e-15 relative (assumed negligible: the twin is checked
# against Pinocchio to 1e-10 in tests/test_dynamics.py).
_ROUNDING_RESIDUE: Final = 1e-14


class UnsupportedModelError(InputError):
    """The URDF or Pinocchio model is not a fixed-base tree of revolute/prismatic joints."""


# --------------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------------


def _vector(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    """Return ``value`` as a finite float64 array of shape (n,), or raise naming it."""
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputTypeError(
            f"{name} must be an array of {n} real numbers, got {value!r} ({exc})"
        ) from exc
    if x.shape != (n,):
        raise InputError(f"{name} must have shape ({n},), got shape {x.shape}: {value!r}")
    if not np.all(np.isfinite(x)):
        bad = np.flatnonzero(~np.isfinite(x)).tolist()
        raise InputError(f"{name} must be finite, got {x.tolist()} (non-finite entries {bad})")
    return x


# --------------------------------------------------------------------------------------------
# Pinocchio model constants
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Joint:
    """Constants of one 1-DOF joint and its link, as read from a ``pinocchio.Model``.

    Spatial quantities follow Pinocchio: motions are (linear, angular), the joint frame of joint
    ``i`` is placed in its parent's joint frame by ``placement`` and then moved by the joint.
    """

    name: str
    parent: int  # index into the joint list, -1 for the base
    prismatic: bool
    axis: NDArray[np.float64]  # (3,) unit axis in the joint frame
    rotation: NDArray[np.float64]  # (3, 3) placement rotation in the parent joint frame
    translation: NDArray[np.float64]  # (3,) placement translation in the parent joint frame
    mass: Any  # kg (a float, or an SX symbol in the parametric twin)
    first_moment: Any  # (3,) m c, kg m, in the joint frame (array or SX)
    rotational_inertia: Any  # (3, 3) about the joint-frame origin, kg m^2 (array or SX)
    armature: float  # kg m^2 (or kg), added to the diagonal of M as Pinocchio does


def _clean(a: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.array(a, dtype=np.float64)
    out[np.abs(out) < _ROUNDING_RESIDUE] = 0.0
    return out


def _joints_of(model: pin.Model) -> tuple[_Joint, ...]:
    """Read the joint constants of ``model``; raise if a joint is not revolute/prismatic."""
    joints = []
    for i in range(1, model.njoints):
        jm = model.joints[i]
        kind = jm.shortname()
        name = model.names[i]
        if kind not in _REVOLUTE | _PRISMATIC:
            what = _UNSUPPORTED_HINT.get(kind, "an unsupported joint type")
            raise UnsupportedModelError(
                f"joint {name!r} is {kind}, {what}; RigidBodyModel supports fixed-base "
                "models whose joints are all revolute or prismatic (1 DOF, fixed axis)"
            )
        jd = jm.createData()
        jm.calc(jd, pin.neutral(model))
        S = np.asarray(jd.S, dtype=np.float64).ravel()  # (6,) motion subspace, (lin, ang)
        prismatic = kind in _PRISMATIC
        axis = S[:3] if prismatic else S[3:]
        rest = S[3:] if prismatic else S[:3]
        if not (np.isclose(np.linalg.norm(axis), 1.0, atol=1e-12) and np.all(rest == 0.0)):
            raise UnsupportedModelError(
                f"joint {name!r} ({kind}) has motion subspace {S.tolist()}, expected a unit "
                "axis in its angular (revolute) or linear (prismatic) part"
            )
        Y = model.inertias[i]
        m = float(Y.mass)
        c = np.asarray(Y.lever, dtype=np.float64)
        I_c = np.asarray(Y.inertia, dtype=np.float64)
        # Inertia about the joint-frame origin: I_o = I_c - m [c]x^2 (parallel-axis theorem).
        I_o = I_c + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        X = model.jointPlacements[i]
        joints.append(
            _Joint(
                name=name,
                parent=int(model.parents[i]) - 1,
                prismatic=prismatic,
                axis=_clean(axis),
                rotation=_clean(X.rotation),
                translation=_clean(X.translation),
                mass=m,
                first_moment=m * c,
                rotational_inertia=I_o,
                armature=float(model.armature[jm.idx_v]),
            )
        )
    return tuple(joints)


# --------------------------------------------------------------------------------------------
# spatial algebra on CasADi SX (Featherstone, "Rigid Body Dynamics Algorithms", 2008, ch. 2;
# conventions of Pinocchio: motion = (linear v, angular w), force = (linear f, angular n))
# --------------------------------------------------------------------------------------------


def _dm(a: Any) -> Any:
    """A constant with its exact zeros made structural, so that SX products skip them; a
    CasADi symbol (a parametric inertia) passes through unchanged."""
    if isinstance(a, (ca.SX, ca.MX)):
        return a
    return ca.sparsify(ca.DM(a))


def _axis_rotation(axis: NDArray[np.float64], c: ca.SX, s: ca.SX) -> ca.SX:
    """Rotation by the angle with cosine ``c`` and sine ``s`` about the unit ``axis``."""
    nz = np.flatnonzero(axis)
    if nz.size == 1:  # +-x, +-y, +-z: write the elementary rotation exactly
        k = int(nz[0])
        s = s if axis[k] > 0 else -s
        i, j = (k + 1) % 3, (k + 2) % 3
        R = ca.SX(3, 3)
        R[k, k] = 1.0
        R[i, i] = c
        R[j, j] = c
        R[i, j] = -s
        R[j, i] = s
        return R
    a = _dm(axis)
    return c * ca.DM.eye(3) + s * ca.skew(a) + (1.0 - c) * (a @ a.T)  # Rodrigues


def _placements(joints: tuple[_Joint, ...], q: ca.SX) -> list[tuple[ca.SX, ca.SX]]:
    """Parent-to-joint placements (R_i, p_i) at configuration ``q``."""
    out = []
    for i, j in enumerate(joints):
        R0, p0 = _dm(j.rotation), _dm(j.translation)
        if j.prismatic:
            out.append((ca.SX(R0), p0 + R0 @ (_dm(j.axis) * q[i])))
        else:
            out.append((R0 @ _axis_rotation(j.axis, ca.cos(q[i]), ca.sin(q[i])), ca.SX(p0)))
    return out


def _subspace(j: _Joint) -> tuple[ca.DM, ca.DM]:
    zero = ca.DM(3, 1)
    return (_dm(j.axis), zero) if j.prismatic else (zero, _dm(j.axis))


def _inertia_times(j: _Joint, lin: ca.SX, ang: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Spatial inertia (m, h = m c, I_o) times the motion (lin, ang): the momentum."""
    h = _dm(j.first_moment)
    f = j.mass * lin - ca.cross(h, ang)
    n = _dm(j.rotational_inertia) @ ang + ca.cross(h, lin)
    return f, n


def _rnea(
    joints: tuple[_Joint, ...],
    X: list[tuple[ca.SX, ca.SX]],
    v: ca.SX,
    a: ca.SX,
    gravity: NDArray[np.float64],
) -> ca.SX:
    """Recursive Newton-Euler: tau = M(q) a + C(q, v) v + G(q) (Featherstone 2008, Table 5.1).

    Gravity enters as the base acceleration -g (linear part).
    """
    n = len(joints)
    zero = ca.SX(3, 1)
    vel: list[tuple[ca.SX, ca.SX]] = []
    acc: list[tuple[ca.SX, ca.SX]] = []
    force: list[list[ca.SX]] = []
    for i, j in enumerate(joints):
        R, p = X[i]
        if j.parent < 0:
            v_lin, v_ang, a_lin, a_ang = zero, zero, ca.SX(_dm(-gravity)), zero
        else:
            v_lin, v_ang = vel[j.parent]
            a_lin, a_ang = acc[j.parent]
        RT = R.T
        # motion expressed in the child frame: actInv(R, p)
        v_lin, v_ang = RT @ (v_lin - ca.cross(p, v_ang)), RT @ v_ang
        a_lin, a_ang = RT @ (a_lin - ca.cross(p, a_ang)), RT @ a_ang
        S_lin, S_ang = _subspace(j)
        vj_lin, vj_ang = S_lin * v[i], S_ang * v[i]
        v_lin, v_ang = v_lin + vj_lin, v_ang + vj_ang
        # a_i = X a_parent + S qdd + v_i x (S qd)
        a_lin = a_lin + S_lin * a[i] + ca.cross(v_ang, vj_lin) + ca.cross(v_lin, vj_ang)
        a_ang = a_ang + S_ang * a[i] + ca.cross(v_ang, vj_ang)
        vel.append((v_lin, v_ang))
        acc.append((a_lin, a_ang))
        # f_i = I a_i + v_i x* (I v_i)
        h_lin, h_ang = _inertia_times(j, v_lin, v_ang)
        fa_lin, fa_ang = _inertia_times(j, a_lin, a_ang)
        force.append(
            [
                fa_lin + ca.cross(v_ang, h_lin),
                fa_ang + ca.cross(v_ang, h_ang) + ca.cross(v_lin, h_lin),
            ]
        )
    tau = [ca.SX(0)] * n
    for i in reversed(range(n)):
        j = joints[i]
        f_lin, f_ang = force[i]
        S_lin, S_ang = _subspace(j)
        tau[i] = ca.dot(S_lin, f_lin) + ca.dot(S_ang, f_ang) + j.armature * a[i]
        if j.parent >= 0:
            R, p = X[i]
            g_lin = R @ f_lin
            force[j.parent][0] += g_lin
            force[j.parent][1] += R @ f_ang + ca.cross(p, g_lin)
    return ca.vertcat(*tau)


def _crba(joints: tuple[_Joint, ...], X: list[tuple[ca.SX, ca.SX]]) -> ca.SX:
    """Composite rigid body algorithm: the joint-space inertia M(q) (Featherstone, Table 6.2).

    Composite inertias are kept as (m, h = m c, I_o), which is linear under the change of
    frame: h' = R h + m p and I_o' = R I_o R^T - m [p]^2 - [p][R h] - [R h][p].
    """
    n = len(joints)
    m = [j.mass for j in joints]
    h = [ca.SX(_dm(j.first_moment)) for j in joints]
    I_o = [ca.SX(_dm(j.rotational_inertia)) for j in joints]
    M = [[ca.SX(0)] * n for _ in range(n)]
    for k in reversed(range(n)):
        jk = joints[k]
        # column k: F = I^c_k S_k, carried down to the base through the ancestors
        S_lin, S_ang = _subspace(jk)
        f = m[k] * S_lin - ca.cross(h[k], S_ang)
        t = I_o[k] @ S_ang + ca.cross(h[k], S_lin)
        M[k][k] = ca.dot(S_lin, f) + ca.dot(S_ang, t) + jk.armature
        i = k
        while joints[i].parent >= 0:
            R, p = X[i]
            f = R @ f
            t = R @ t + ca.cross(p, f)
            i = joints[i].parent
            Si_lin, Si_ang = _subspace(joints[i])
            M[i][k] = M[k][i] = ca.dot(Si_lin, f) + ca.dot(Si_ang, t)
        # add the composite inertia of k to its parent's
        if jk.parent >= 0:
            R, p = X[k]
            Rh = R @ h[k]
            P, H = ca.skew(p), ca.skew(Rh)
            par = jk.parent
            I_o[par] = I_o[par] + R @ I_o[k] @ R.T - m[k] * (P @ P) - P @ H - H @ P
            h[par] = h[par] + Rh + m[k] * p
            m[par] = m[par] + m[k]
    return ca.vertcat(*[ca.horzcat(*row) for row in M])


def _potential_energy(
    joints: tuple[_Joint, ...], X: list[tuple[ca.SX, ca.SX]], gravity: NDArray[np.float64]
) -> ca.SX:
    """V = -sum_i m_i g . c_i (world positions of the centres of mass), as Pinocchio."""
    world: list[tuple[ca.SX, ca.SX]] = []
    V = ca.SX(0)
    for i, j in enumerate(joints):
        R, p = X[i]
        if j.parent >= 0:
            oR, op = world[j.parent]
            R, p = oR @ R, op + oR @ p
        world.append((R, p))
        V = V - ca.dot(_dm(gravity), R @ _dm(j.first_moment) + j.mass * p)
    return V


def _christoffel(M: ca.SX, q: ca.SX, v: ca.SX) -> ca.SX:
    """Coriolis matrix from the Christoffel symbols of the first kind of M.

    C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) v_i, for which dM/dt - 2C is
    skew-symmetric (Spong, Hutchinson & Vidyasagar, "Robot Modeling and Control", 2006, 7.2).
    """
    n = q.shape[0]
    dM = [ca.jacobian(M[:, k], q) for k in range(n)]  # dM[k][i, l] = dM_ik / dq_l
    C = ca.SX(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = 0.5 * sum((dM[j][k, i] + dM[i][k, j] - dM[j][i, k]) * v[i] for i in range(n))
    return C


# --------------------------------------------------------------------------------------------
# symbolic dynamics
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SymbolicDynamics:
    """CasADi ``SX`` Functions of the rigid-body dynamics of Eq. (8).

    Every attribute below is a :class:`casadi.Function` with named inputs ``q`` (nq,),
    ``v`` (nq,) = :math:`\\dot\\theta`, ``a`` (nq,) = :math:`\\ddot\\theta`, ``tau`` (nq,) and
    the named output given in brackets. Called with numbers they return ``casadi.DM``; called
    with ``SX`` symbols they return the inlined ``SX`` expression, which is how a larger graph
    (the plant DAE of Eq. 17) embeds them; called with ``MX`` they become call nodes.

    Build with :meth:`from_model` (recursive Newton-Euler and composite rigid body algorithms
    on the constants of a Pinocchio model; any fixed-base revolute/prismatic tree) or with
    :meth:`PointMassArm.symbolic` (Lagrangian of the hedge arm's point masses, by AD).

    Attributes
    ----------
    nq : int
        Number of joints.
    method : str
        ``"rnea-crba"`` or ``"point-mass-lagrangian"``.
    mass_matrix : casadi.Function
        ``M(q) -> [M]`` (nq, nq), symmetric positive definite.
    coriolis_matrix : casadi.Function
        ``C(q, v) -> [C]`` (nq, nq) from the Christoffel symbols of M.
    coriolis : casadi.Function
        ``Cv(q, v) -> [Cv]`` (nq,): :math:`C(\\theta, \\dot\\theta)\\dot\\theta`.
    gravity : casadi.Function
        ``G(q) -> [G]`` (nq,): :math:`\\partial V/\\partial\\theta`.
    bias : casadi.Function
        ``bias(q, v) -> [b]`` (nq,): :math:`C\\dot\\theta + G`.
    inverse_dynamics : casadi.Function
        ``inverse_dynamics(q, v, a) -> [tau]`` (nq,): :math:`M a + C v + G`.
    forward_dynamics : casadi.Function
        ``forward_dynamics(q, v, tau) -> [a]`` (nq,): :math:`M^{-1}(\\tau - C v - G)` by a
        symbolic :math:`LDL^{\\T}` factorisation of M (:func:`casadi.ldl`).
    kinetic_energy : casadi.Function
        ``T(q, v) -> [T]`` scalar, J.
    potential_energy : casadi.Function
        ``V(q) -> [V]`` scalar, J, zero at base height.

    Examples
    --------
    >>> import casadi as ca
    >>> from hedgedyn.dynamics import RigidBodyModel
    >>> sym = RigidBodyModel.from_urdf().symbolic
    >>> q, v, tau = ca.SX.sym("q", 4), ca.SX.sym("v", 4), ca.SX.sym("tau", 4)
    >>> qdd = sym.forward_dynamics(q, v, tau)  # SX expression, ready to embed in a DAE
    >>> qdd.shape
    (4, 1)
    """

    nq: int
    method: str
    mass_matrix: ca.Function
    coriolis_matrix: ca.Function
    coriolis: ca.Function
    gravity: ca.Function
    bias: ca.Function
    inverse_dynamics: ca.Function
    forward_dynamics: ca.Function
    kinetic_energy: ca.Function
    potential_energy: ca.Function

    @classmethod
    def from_model(cls, model: pin.Model) -> SymbolicDynamics:
        """Write the dynamics of a Pinocchio model as CasADi ``SX`` Functions.

        Parameters
        ----------
        model : pinocchio.Model
            Fixed-base model whose joints are all revolute or prismatic. Only its constants
            are read (joint placements, axes, inertias, parents, armature, gravity).

        Returns
        -------
        SymbolicDynamics
            With ``method == "rnea-crba"``.

        Raises
        ------
        UnsupportedModelError
            If a joint is not revolute or prismatic, or gravity has an angular part.
        """
        joints = _joints_of(model)
        if np.any(np.asarray(model.gravity.angular) != 0.0):
            raise UnsupportedModelError(
                f"model.gravity has angular part {np.asarray(model.gravity.angular).tolist()}, "
                "expected zero"
            )
        g = np.asarray(model.gravity.linear, dtype=np.float64)
        n = len(joints)
        q, v, a, tau = (ca.SX.sym(s, n) for s in ("q", "v", "a", "tau"))
        zero = ca.SX(n, 1)
        X = _placements(joints, q)
        M = _crba(joints, X)
        Cv = _rnea(joints, X, v, zero, np.zeros(3))
        G = _rnea(joints, X, zero, zero, g)
        b = _rnea(joints, X, v, zero, g)
        tau_id = _rnea(joints, X, v, a, g)
        V = _potential_energy(joints, X, g)
        return cls._assemble(q, v, a, tau, M, Cv, G, b, tau_id, V, "rnea-crba")

    @classmethod
    def _assemble(
        cls,
        q: ca.SX,
        v: ca.SX,
        a: ca.SX,
        tau: ca.SX,
        M: ca.SX,
        Cv: ca.SX,
        G: ca.SX,
        b: ca.SX,
        tau_id: ca.SX,
        V: ca.SX,
        method: str,
    ) -> SymbolicDynamics:
        n = q.shape[0]
        C = _christoffel(M, q, v)
        D, LT, p = ca.ldl(M, False)
        acc = ca.ldl_solve(tau - b, D, LT, p)
        T = 0.5 * ca.dot(v, M @ v)

        def fn(name: str, ins: dict[str, ca.SX], outs: dict[str, ca.SX]) -> ca.Function:
            return ca.Function(
                name,
                list(ins.values()),
                ca.cse(list(outs.values())),
                list(ins),
                list(outs),
            )

        return cls(
            nq=n,
            method=method,
            mass_matrix=fn("M", {"q": q}, {"M": M}),
            coriolis_matrix=fn("C", {"q": q, "v": v}, {"C": C}),
            coriolis=fn("Cv", {"q": q, "v": v}, {"Cv": Cv}),
            gravity=fn("G", {"q": q}, {"G": G}),
            bias=fn("bias", {"q": q, "v": v}, {"b": b}),
            inverse_dynamics=fn("inverse_dynamics", {"q": q, "v": v, "a": a}, {"tau": tau_id}),
            forward_dynamics=fn("forward_dynamics", {"q": q, "v": v, "tau": tau}, {"a": acc}),
            kinetic_energy=fn("T", {"q": q, "v": v}, {"T": T}),
            potential_energy=fn("V", {"q": q}, {"V": V}),
        )

    def functions(self) -> dict[str, ca.Function]:
        """All Functions by attribute name (e.g. for code generation or node counts)."""
        return {
            name: getattr(self, name)
            for name in (
                "mass_matrix",
                "coriolis_matrix",
                "coriolis",
                "gravity",
                "bias",
                "inverse_dynamics",
                "forward_dynamics",
                "kinetic_energy",
                "potential_energy",
            )
        }


# --------------------------------------------------------------------------------------------
# inertial parameters as inputs: the parametric twin
# --------------------------------------------------------------------------------------------

#: Inertial parameters of one link, in the order of :func:`inertial_parameters`: the mass (kg),
#: the centre of mass in the joint frame (m) and the rotational inertia about the centre of mass
#: in the joint frame (kg m^2), as in a URDF ``<inertial>`` element.
INERTIAL_FIELDS: Final[tuple[str, ...]] = (
    "mass",
    "com_x",
    "com_y",
    "com_z",
    "ixx",
    "ixy",
    "ixz",
    "iyy",
    "iyz",
    "izz",
)


def _link_names(model: pin.Model) -> list[str]:
    """The name of the body carried by each joint (its first BODY frame), else the joint's."""
    names = []
    for i in range(1, model.njoints):
        body = [
            f.name
            for f in model.frames
            if f.parentJoint == i and f.type == pin.FrameType.BODY and f.name != model.names[i]
        ]
        names.append(body[0] if body else model.names[i])
    return names


def inertial_parameters(model: pin.Model) -> tuple[tuple[str, ...], NDArray[np.float64]]:
    """Names and values of the inertial parameters of every link of ``model``.

    Ten per moving link, :data:`INERTIAL_FIELDS`, named ``"<link>.<field>"`` (``"link2.mass"``,
    ``"link2.com_x"``, ``"link2.ixy"``): SI units (kg, m, kg m^2).

    Returns
    -------
    names : tuple of str
    values : ndarray, shape (10 * nq,)
    """
    names: list[str] = []
    values: list[float] = []
    for i, link in enumerate(_link_names(model), start=1):
        Y = model.inertias[i]
        c = np.asarray(Y.lever, dtype=float)
        inertia = np.asarray(Y.inertia, dtype=float)
        values += [float(Y.mass), *c.tolist()]
        values += [inertia[0, 0], inertia[0, 1], inertia[0, 2], inertia[1, 1], inertia[1, 2]]
        values += [inertia[2, 2]]
        names += [f"{link}.{f}" for f in INERTIAL_FIELDS]
    return tuple(names), np.asarray(values, dtype=float)


def with_inertial_parameters(model: pin.Model, changes: Mapping[str, float]) -> pin.Model:
    """A copy of ``model`` with the inertial parameters ``changes`` (names of
    :func:`inertial_parameters`) replaced, validated.

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown name, a non-finite value, a mass that is not positive or a rotational
        inertia that is not positive definite (naming the link and the value).
    """
    names, values = inertial_parameters(model)
    index = {name: k for k, name in enumerate(names)}
    vals = values.copy()
    for name, value in changes.items():
        if name not in index:
            raise InputError(
                f"unknown inertial parameter {name!r}; expected '<link>.<field>' with a link of "
                f"{sorted({n.split('.')[0] for n in names})} and a field of {INERTIAL_FIELDS}"
            )
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
            raise InputTypeError(
                f"inertial parameter {name!r} must be a real number, got {value!r}"
            )
        if not np.isfinite(value):
            raise InputError(f"inertial parameter {name!r} must be finite, got {value!r}")
        vals[index[name]] = float(value)
    out = pin.Model(model)
    n = len(INERTIAL_FIELDS)
    links = _link_names(model)
    for i in range(1, model.njoints):
        m, cx, cy, cz, ixx, ixy, ixz, iyy, iyz, izz = vals[(i - 1) * n : i * n]
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        if not m > 0:
            raise InputError(f"{links[i - 1]}.mass must be positive (kg), got {m!r}")
        if not np.all(np.linalg.eigvalsh(inertia) > 0):
            raise InputError(
                f"the rotational inertia of {links[i - 1]} must be positive definite, got "
                f"{inertia.tolist()} kg m^2"
            )
        out.inertias[i] = pin.Inertia(float(m), np.array([cx, cy, cz]), inertia)
    return out


@dataclass(frozen=True, slots=True)
class ParametricDynamics:
    r"""The rigid-body dynamics with the inertial parameters as a symbolic input.

    The same recursive Newton-Euler and composite-rigid-body algorithms as
    :class:`SymbolicDynamics` on the model's kinematic constants (joint placements, axes,
    parents, armature, gravity); the links' inertias are the entries of ``pi``
    (:func:`inertial_parameters`). One twin serves every model of the same kinematic tree.

    Attributes
    ----------
    names : tuple of str
        Names of the entries of ``pi``.
    mass_matrix : casadi.Function
        ``M(q, pi) -> [M]``.
    bias : casadi.Function
        ``bias(q, v, pi) -> [b]``: :math:`C\dot\theta + G`.
    gravity : casadi.Function
        ``G(q, pi) -> [G]``.
    inverse_dynamics : casadi.Function
        ``inverse_dynamics(q, v, a, pi) -> [tau]``.
    """

    names: tuple[str, ...]
    mass_matrix: ca.Function
    bias: ca.Function
    gravity: ca.Function
    inverse_dynamics: ca.Function

    @classmethod
    def from_model(cls, model: pin.Model) -> ParametricDynamics:
        """Write the dynamics of a Pinocchio model with its inertias as an input ``pi``."""
        joints = _joints_of(model)
        names, _ = inertial_parameters(model)
        n = len(joints)
        nf = len(INERTIAL_FIELDS)
        pi = ca.SX.sym("pi", nf * n)
        sym_joints = []
        for i, j in enumerate(joints):
            m, cx, cy, cz, ixx, ixy, ixz, iyy, iyz, izz = ca.vertsplit(pi[i * nf : (i + 1) * nf])
            c = ca.vertcat(cx, cy, cz)
            I_c = ca.blockcat([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
            # about the joint-frame origin: I_o = I_c + m (c.c 1 - c c^T) (parallel axes)
            I_o = I_c + m * (ca.dot(c, c) * ca.SX.eye(3) - c @ c.T)
            sym_joints.append(
                _Joint(
                    name=j.name,
                    parent=j.parent,
                    prismatic=j.prismatic,
                    axis=j.axis,
                    rotation=j.rotation,
                    translation=j.translation,
                    mass=m,
                    first_moment=m * c,
                    rotational_inertia=I_o,
                    armature=j.armature,
                )
            )
        jt = tuple(sym_joints)
        g = np.asarray(model.gravity.linear, dtype=np.float64)
        q, v, a = (ca.SX.sym(k, n) for k in ("q", "v", "a"))
        zero = ca.SX(n, 1)
        X = _placements(jt, q)

        def fn(name: str, ins: dict[str, ca.SX], out: tuple[str, ca.SX]) -> ca.Function:
            return ca.Function(name, [*ins.values(), pi], [ca.cse(out[1])], [*ins, "pi"], [out[0]])

        return cls(
            names=names,
            mass_matrix=fn("M", {"q": q}, ("M", _crba(jt, X))),
            bias=fn("bias", {"q": q, "v": v}, ("b", _rnea(jt, X, v, zero, g))),
            gravity=fn("G", {"q": q}, ("G", _rnea(jt, X, zero, zero, g))),
            inverse_dynamics=fn(
                "inverse_dynamics", {"q": q, "v": v, "a": a}, ("tau", _rnea(jt, X, v, a, g))
            ),
        )


def kinematic_key(model: pin.Model) -> tuple[Any, ...]:
    """What the :class:`ParametricDynamics` of ``model`` depends on: joint types, parents,
    axes, placements, armature and gravity (not the inertias). Equal keys, equal twins."""
    parts: list[Any] = [np.asarray(model.gravity.linear, dtype=float).tobytes()]
    for j in _joints_of(model):
        parts += [
            j.parent,
            j.prismatic,
            j.axis.tobytes(),
            j.rotation.tobytes(),
            j.translation.tobytes(),
            float(j.armature),
        ]
    return tuple(parts)


# --------------------------------------------------------------------------------------------
# the hedge arm's point masses: independent Lagrangian derivation
# --------------------------------------------------------------------------------------------


def _rot_z(qi: ca.SX) -> ca.SX:
    c, s = ca.cos(qi), ca.sin(qi)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


@dataclass(frozen=True, slots=True)
class PointMassArm:
    """The hedge arm as point masses at the ends of the D-H links of Eq. (2).

    The tool transform of Eq. (2) is
    ``Rz(q1) Tz(L1) Rx(pi/2) Rz(q2) Tx(L2) Rz(q3) Tx(L3) Rz(q4) Tx(L4)``; mass ``m_i`` sits at
    the far end of link ``i`` (section 4.1: "the masses of the links are concentrated at the
    end") and carries an isotropic rotational inertia ``point_inertia`` (the URDF's
    regularisation). Used as an oracle for :class:`RigidBodyModel` on the hedge arm.

    Parameters
    ----------
    lengths : tuple of 4 float
        Link lengths L1..L4, m. Section 2.1: 300, 1190, 1037, 330 mm.
    masses : tuple of 4 float
        Point masses m1..m4, kg. Assumed values of ``urdf/hedge_trimmer.urdf`` (the paper
        gives none; the URDF header states the reasoning).
    point_inertia : float
        Isotropic rotational inertia of each point mass about itself, kg m^2 (URDF: 1e-4).
    gravity : float
        Magnitude of gravity along the negative base z axis, m/s^2.
    """

    lengths: tuple[float, float, float, float] = (0.300, 1.190, 1.037, 0.330)
    masses: tuple[float, float, float, float] = (40.0, 45.0, 30.0, 35.0)
    point_inertia: float = 1e-4
    gravity: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        for name in ("lengths", "masses"):
            x = getattr(self, name)
            if len(x) != 4 or not all(np.isfinite(xi) and xi > 0 for xi in x):
                raise InputError(f"{name} must be 4 positive finite numbers, got {x!r}")
        if not (np.isfinite(self.point_inertia) and self.point_inertia >= 0):
            raise InputError(f"point_inertia must be >= 0 and finite, got {self.point_inertia!r}")
        if not np.isfinite(self.gravity):
            raise InputError(f"gravity must be finite, got {self.gravity!r}")

    def kinematics(self, q: ca.SX) -> tuple[list[ca.SX], list[ca.SX]]:
        """Positions of the four masses and the joint axes, from the D-H chain of Eq. (2).

        Parameters
        ----------
        q : casadi.SX (4,)
            Joint angles, rad.

        Returns
        -------
        positions : list of 4 casadi.SX (3,)
            Base-frame position of mass i (end of link i), m.
        axes : list of 4 casadi.SX (3,)
            Base-frame unit axis of joint i (the z axis of the D-H frame Rz(q_i) acts in).
        """
        L1, L2, L3, L4 = self.lengths
        Rx90 = ca.DM([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # Rx(pi/2), exact
        R = _rot_z(q[0])
        axes = [ca.SX(ca.DM([0, 0, 1]))]
        p = R @ ca.DM([0, 0, L1])
        positions = [p]
        R = R @ Rx90
        for i, L in ((1, L2), (2, L3), (3, L4)):
            axes.append(R[:, 2])
            R = R @ _rot_z(q[i])
            p = p + R @ ca.DM([L, 0, 0])
            positions.append(p)
        return positions, axes

    def symbolic(self) -> SymbolicDynamics:
        """The dynamics from the Lagrangian :math:`L = T - V` by CasADi AD.

        :math:`T = \\sum_i \\tfrac12 m_i \\lVert\\dot p_i\\rVert^2
        + \\tfrac12 I_0 \\lVert\\omega_i\\rVert^2` with
        :math:`\\omega_i = \\sum_{j \\le i} z_j \\dot\\theta_j` (an isotropic inertia contributes
        :math:`\\tfrac12 I_0 \\lVert\\omega\\rVert^2` whatever the orientation),
        :math:`V = \\sum_i m_i g z_i`; :math:`M = \\partial^2 T/\\partial\\dot\\theta^2`,
        :math:`C` from the Christoffel symbols of :math:`M`,
        :math:`G = \\partial V/\\partial\\theta`.

        Returns
        -------
        SymbolicDynamics
            With ``method == "point-mass-lagrangian"``.
        """
        q, v, a, tau = (ca.SX.sym(s, 4) for s in ("q", "v", "a", "tau"))
        positions, axes = self.kinematics(q)
        T = ca.SX(0)
        V = ca.SX(0)
        w = ca.SX(3, 1)
        for m, p, z, vi in zip(self.masses, positions, axes, ca.vertsplit(v), strict=True):
            pdot = ca.jtimes(p, q, v)
            w = w + z * vi
            T = T + 0.5 * m * ca.dot(pdot, pdot) + 0.5 * self.point_inertia * ca.dot(w, w)
            V = V + m * self.gravity * p[2]
        M = ca.hessian(T, v)[0]
        G = ca.gradient(V, q)
        C = _christoffel(M, q, v)
        Cv = C @ v
        b = Cv + G
        return SymbolicDynamics._assemble(
            q, v, a, tau, M, Cv, G, b, M @ a + b, V, "point-mass-lagrangian"
        )


# --------------------------------------------------------------------------------------------
# Pinocchio reference
# --------------------------------------------------------------------------------------------


class RigidBodyModel:
    """Rigid-body dynamics of a fixed-base arm, evaluated by Pinocchio.

    Holds a ``pinocchio.Model`` (constants) and one ``pinocchio.Data`` (workspace), as Pinocchio
    does; each method validates its input, runs one Pinocchio algorithm and returns fresh
    arrays. Not thread-safe (one workspace). The CasADi twin is :attr:`symbolic`.

    Parameters
    ----------
    model : pinocchio.Model
        Fixed-base model whose joints are all revolute or prismatic (copied).
    source : str, optional
        Where the model came from, for messages.

    Raises
    ------
    UnsupportedModelError
        If a joint is not revolute or prismatic (floating base, continuous, planar, ...), or
        the model has no joint.
    """

    def __init__(self, model: pin.Model, *, source: str = "pinocchio.Model") -> None:
        if not isinstance(model, pin.Model):
            raise InputTypeError(f"model must be a pinocchio.Model, got {type(model).__name__}")
        if model.nv == 0:
            raise UnsupportedModelError(f"{source} has no joint (nv = 0)")
        self._joints = _joints_of(model)  # raises on unsupported joints
        self._model = pin.Model(model)
        self._data = self._model.createData()
        self._source = source

    @classmethod
    def from_urdf(
        cls, path: str | Path | None = None, *, gravity: float = STANDARD_GRAVITY
    ) -> RigidBodyModel:
        """Build the model of a fixed-base URDF (the hedge arm by default).

        Parameters
        ----------
        path : str or pathlib.Path, optional
            A URDF file; by default the packaged ``hedge_trimmer.urdf``
            (:func:`hedgedyn.urdf_path`). Meshes are not loaded (dynamics only).
        gravity : float
            Magnitude of gravity along the negative base z axis, m/s^2
            (:data:`STANDARD_GRAVITY` = 9.81 by default).

        Returns
        -------
        RigidBodyModel

        Raises
        ------
        hedgedyn.errors.DataNotFoundError
            If ``path`` does not exist (a ``FileNotFoundError``).
        hedgedyn.errors.InputError
            If Pinocchio cannot parse the file (with urdfdom's message, which no longer goes
            to stderr), or ``gravity`` is not finite.
        UnsupportedModelError
            If the URDF has a joint that is not revolute or prismatic.
        """
        p = urdf_path() if path is None else Path(path)
        if not p.is_file():
            raise DataNotFoundError(f"URDF file {str(p)!r} does not exist")
        if not np.isfinite(gravity):
            raise InputError(f"gravity must be a finite number (m/s^2), got {gravity!r}")
        try:
            # urdfdom prints its parse errors to the C-level stderr: they go into the message
            with captured_stderr() as err:
                model = pin.buildModelFromUrdf(str(p))
        except (RuntimeError, ValueError) as exc:
            said = " ".join(" ".join(err.text.split()).split())
            detail = f" (urdfdom: {said})" if said else ""
            raise InputError(
                f"Pinocchio could not parse the URDF {str(p)!r}: {' '.join(str(exc).split())}"
                f"{detail}"
            ) from exc
        if err.text:
            sys.stderr.write(err.text)  # a successful parse's warnings are the user's to see
        model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity)]), np.zeros(3))
        return cls(model, source=f"URDF {str(p)!r}")

    # ---------------------------------------------------------------- description

    def __repr__(self) -> str:
        return f"RigidBodyModel({self._model.name!r}, nq={self.nq}, from {self._source})"

    @property
    def nq(self) -> int:
        """Number of joints (= nv: every joint has one coordinate)."""
        return int(self._model.nq)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in the order of q."""
        return tuple(j.name for j in self._joints)

    @property
    def lower_limits(self) -> NDArray[np.float64]:
        """(nq,) lower position limits from the URDF, rad (m for prismatic joints)."""
        return np.array(self._model.lowerPositionLimit, dtype=np.float64)

    @property
    def upper_limits(self) -> NDArray[np.float64]:
        """(nq,) upper position limits from the URDF, rad (m for prismatic joints)."""
        return np.array(self._model.upperPositionLimit, dtype=np.float64)

    @property
    def velocity_limits(self) -> NDArray[np.float64]:
        """(nq,) velocity limits from the URDF, rad/s (m/s)."""
        return np.array(self._model.velocityLimit, dtype=np.float64)

    @property
    def effort_limits(self) -> NDArray[np.float64]:
        """(nq,) effort limits from the URDF, N m (N)."""
        return np.array(self._model.effortLimit, dtype=np.float64)

    @property
    def gravity_vector(self) -> NDArray[np.float64]:
        """(3,) gravitational acceleration in the base frame, m/s^2."""
        return np.array(self._model.gravity.linear, dtype=np.float64)

    @property
    def total_mass(self) -> float:
        """Sum of the link masses, kg."""
        return float(sum(j.mass for j in self._joints))

    @property
    def pinocchio_model(self) -> pin.Model:
        """A copy of the Pinocchio model (constants), for use with other Pinocchio calls."""
        return pin.Model(self._model)

    @cached_property
    def symbolic(self) -> SymbolicDynamics:
        """The CasADi ``SX`` twin of this model (built on first access, then cached)."""
        return SymbolicDynamics.from_model(self._model)

    # ---------------------------------------------------------------- dynamics

    def _q(self, q: ArrayLike) -> NDArray[np.float64]:
        return _vector("q", q, self.nq)

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """Joint-space inertia M(q) of Eq. (8) (CRBA, symmetrised).

        Parameters
        ----------
        q : array_like (nq,)
            Joint positions, rad (m).

        Returns
        -------
        numpy.ndarray (nq, nq)
            Symmetric positive definite, kg m^2.
        """
        M = pin.crba(self._model, self._data, self._q(q))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """Coriolis and centrifugal matrix C(q, v) of Eq. (8) (``computeCoriolisMatrix``).

        ``dM/dt - 2C`` is skew-symmetric.

        Parameters
        ----------
        q, v : array_like (nq,)
            Joint positions (rad) and velocities (rad/s).

        Returns
        -------
        numpy.ndarray (nq, nq)
            kg m^2/s.
        """
        q, v = self._q(q), _vector("v", v, self.nq)
        return pin.computeCoriolisMatrix(self._model, self._data, q, v).copy()

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """Generalised gravity G(q) = dV/dq of Eq. (8) (``computeGeneralizedGravity``).

        Parameters
        ----------
        q : array_like (nq,)
            Joint positions, rad (m).

        Returns
        -------
        numpy.ndarray (nq,)
            N m (N).
        """
        return pin.computeGeneralizedGravity(self._model, self._data, self._q(q)).copy()

    def bias(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """Bias force C(q, v) v + G(q) (``nonLinearEffects``).

        Parameters
        ----------
        q, v : array_like (nq,)
            Joint positions (rad) and velocities (rad/s).

        Returns
        -------
        numpy.ndarray (nq,)
            N m (N).
        """
        q, v = self._q(q), _vector("v", v, self.nq)
        return pin.nonLinearEffects(self._model, self._data, q, v).copy()

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> NDArray[np.float64]:
        """Joint torques tau = M a + C v + G (RNEA).

        Parameters
        ----------
        q, v, a : array_like (nq,)
            Joint positions (rad), velocities (rad/s) and accelerations (rad/s^2).

        Returns
        -------
        numpy.ndarray (nq,)
            N m (N).
        """
        q, v, a = self._q(q), _vector("v", v, self.nq), _vector("a", a, self.nq)
        return pin.rnea(self._model, self._data, q, v, a).copy()

    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        """Joint accelerations a = M^-1 (tau - C v - G) (articulated body algorithm).

        Parameters
        ----------
        q, v : array_like (nq,)
            Joint positions (rad) and velocities (rad/s).
        tau : array_like (nq,)
            Joint torques, N m (N).

        Returns
        -------
        numpy.ndarray (nq,)
            rad/s^2 (m/s^2).
        """
        q, v, tau = self._q(q), _vector("v", v, self.nq), _vector("tau", tau, self.nq)
        return pin.aba(self._model, self._data, q, v, tau).copy()

    def kinetic_energy(self, q: ArrayLike, v: ArrayLike) -> float:
        """Kinetic energy T = 1/2 v^T M(q) v, J (``computeKineticEnergy``)."""
        q, v = self._q(q), _vector("v", v, self.nq)
        return float(pin.computeKineticEnergy(self._model, self._data, q, v))

    def potential_energy(self, q: ArrayLike) -> float:
        """Gravitational potential energy V(q), J, zero at base height
        (``computePotentialEnergy``)."""
        return float(pin.computePotentialEnergy(self._model, self._data, self._q(q)))
