"""Kinematics of the hedge-trimming arm: D-H forward kinematics, closed-form inverse kinematics,
geometric Jacobian and quintic joint trajectories (seed paper, section 3, Eq. 2-7).

Frames follow the standard Denavit-Hartenberg convention of the paper's Eq. (2) (and of the
packaged URDF, whose link frames coincide with the D-H frames):

.. math::

    T_{\\mathrm{tool}}(\\q) = R_z(\\q_1)\\,T_z(L_1)\\,R_x(\\pi/2)\\;R_z(\\q_2)\\,T_x(L_2)\\;
    R_z(\\q_3)\\,T_x(L_3)\\;R_z(\\q_4)\\,T_x(L_4).

The base frame {0} has its origin at the foot of joint 1 with :math:`z_0` vertical (up). Joint 1
slews about :math:`z_0`; joints 2-4 pitch about parallel horizontal axes, and a positive pitch
angle raises the link. The *pitch* of the tool is :math:`\\phi = \\q_2 + \\q_3 + \\q_4`, the angle
of the last link above the horizontal.

All quantities are SI: metres and radians (the paper's millimetres are converted once, here).
The derivations are in the theory pages ``docs/theory/kinematics.rst`` and
``docs/theory/trajectory.rst``; the paper's inconsistencies are in ``docs/errata/kinematics.rst``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn.errors import InputError, InputTypeError

__all__ = [
    "LINK_LENGTHS",
    "QuinticTrajectory",
    "UnreachableError",
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian",
    "joint_frames",
]


def _readonly(a: ArrayLike) -> NDArray[np.float64]:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


#: Link lengths :math:`(L_1, L_2, L_3, L_4)` in m, from the seed paper's section 2.1
#: ("the link lengths are 300 mm, 1190 mm, 1037 mm, 330 mm"; converted here, once).
#: :math:`L_1` is the vertical offset from the base frame to the joint-2 axis;
#: :math:`L_2, L_3, L_4` are the D-H lengths :math:`a_i` of the three pitching links,
#: :math:`L_4` ending at the tool frame.
LINK_LENGTHS: Final[NDArray[np.float64]] = _readonly([0.300, 1.190, 1.037, 0.330])

_L1, _L2, _L3, _L4 = (float(v) for v in LINK_LENGTHS)
_REACH_MAX = _L2 + _L3  # farthest wrist point from the joint-2 axis, m
_REACH_MIN = abs(_L2 - _L3)  # nearest wrist point from the joint-2 axis, m
_ON_AXIS = 1e-12  # m: below this horizontal distance the target is on the joint-1 axis
_STRETCH_TOL = 1e-12  # m: a wrist this far beyond the reach limits is clipped, not rejected


def _as_joint_array(q: ArrayLike, name: str = "q") -> NDArray[np.float64]:
    """Return ``q`` as a float array of shape (4,) or (N, 4), or raise."""
    try:
        arr = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputTypeError(
            f"{name} must be a real array of joint angles (rad), got {q!r}"
        ) from exc
    if arr.ndim not in (1, 2) or arr.shape[-1] != 4:
        raise InputError(f"{name} must have shape (4,) or (N, 4) (rad), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr!r}")
    return arr


def _real_scalar(value: object, name: str, unit: str) -> float:
    """Return a finite real scalar (Python or NumPy number, or 0-d array) as float, or raise."""
    arr = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if arr is None or arr.ndim != 0 or arr.dtype.kind not in "iuf":
        raise InputTypeError(f"{name} must be a real number ({unit}), got {value!r}")
    out = float(arr)
    if not math.isfinite(out):
        raise InputError(f"{name} must be finite ({unit}), got {value!r}")
    return out


def forward_kinematics(q: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous transform of the tool frame in the base frame, Eq. (2) of the seed paper.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Joint angles :math:`(\\q_1, \\q_2, \\q_3, \\q_4)` in rad.

    Returns
    -------
    numpy.ndarray, shape (4, 4) or (N, 4, 4)
        :math:`T^0_4`: rotation columns :math:`(n, o, a)` and tool position :math:`p` (m); the
        last row is ``[0, 0, 0, 1]`` (the printed Eq. 2 has ``z`` there, see the errata).

    Raises
    ------
    ValueError
        If ``q`` has the wrong shape or is not finite.
    TypeError
        If ``q`` is not numeric.

    Examples
    --------
    >>> from hedgedyn.kinematics import forward_kinematics
    >>> forward_kinematics([0.0, 0.0, 0.0, 0.0])[:3, 3]  # arm stretched out horizontally
    array([2.557, 0.   , 0.3  ])
    """
    qa = _as_joint_array(q)
    q1, q2, q3, q4 = np.moveaxis(qa, -1, 0)
    q23 = q2 + q3
    q234 = q23 + q4
    c1, s1 = np.cos(q1), np.sin(q1)
    c234, s234 = np.cos(q234), np.sin(q234)
    r = _L2 * np.cos(q2) + _L3 * np.cos(q23) + _L4 * c234  # horizontal reach of the tool point
    T = np.zeros((*qa.shape[:-1], 4, 4))
    T[..., 0, 0] = c1 * c234
    T[..., 0, 1] = -c1 * s234
    T[..., 0, 2] = s1
    T[..., 0, 3] = c1 * r
    T[..., 1, 0] = s1 * c234
    T[..., 1, 1] = -s1 * s234
    T[..., 1, 2] = -c1
    T[..., 1, 3] = s1 * r
    T[..., 2, 0] = s234
    T[..., 2, 1] = c234
    T[..., 2, 3] = _L1 + _L2 * np.sin(q2) + _L3 * np.sin(q23) + _L4 * s234
    T[..., 3, 3] = 1.0
    return T


def joint_frames(q: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous transforms of every joint's frame and of the tool frame, in the base frame.

    Frame ``i`` (0-based, ``i < 4``) is the frame of joint :math:`i+1` *after* its rotation, its
    :math:`z` axis along the joint axis: :math:`R_z(\\q_1)`, then
    :math:`R_z(\\q_1)\\,T_z(L_1)\\,R_x(\\pi/2)\\,R_z(\\q_2)`, and so on along Eq. (2);
    the last is the tool frame, :func:`forward_kinematics`. These are the frames of the
    packaged URDF's links ``link1`` ... ``link4`` and ``tool`` (Pinocchio's joint placements
    ``data.oMi[1:5]`` and the ``tool`` frame). Their origins are the points a drawing of the arm
    joins: the foot of joint 1, the joint-2, joint-3 and joint-4 axes, and the tool point at the
    far end of the last link (the trimming head, whose tip it is).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Joint angles in rad.

    Returns
    -------
    numpy.ndarray, shape (5, 4, 4) or (N, 5, 4, 4)
        The five transforms; ``[..., :3, 3]`` are the origins (m).

    Raises
    ------
    ValueError
        If ``q`` has the wrong shape or is not finite.
    TypeError
        If ``q`` is not numeric.

    Examples
    --------
    >>> from hedgedyn.kinematics import joint_frames
    >>> joint_frames([0.0, 0.0, 0.0, 0.0])[:, :3, 3]  # the stretched arm's joints and tip
    array([[0.   , 0.   , 0.   ],
           [0.   , 0.   , 0.3  ],
           [1.19 , 0.   , 0.3  ],
           [2.227, 0.   , 0.3  ],
           [2.557, 0.   , 0.3  ]])
    """
    qa = _as_joint_array(q)
    q1, q2, q3, q4 = np.moveaxis(qa, -1, 0)
    c1, s1 = np.cos(q1), np.sin(q1)
    out = np.zeros((*qa.shape[:-1], 5, 4, 4))
    out[..., :, 3, 3] = 1.0
    # joint 1: Rz(q1) about the vertical base axis
    out[..., 0, 0, 0], out[..., 0, 0, 1] = c1, -s1
    out[..., 0, 1, 0], out[..., 0, 1, 1] = s1, c1
    out[..., 0, 2, 2] = 1.0
    # joints 2-4 and the tool lie in the vertical arm plane: rotation Rz(q1) Rx(pi/2) Rz(phi)
    # with phi the sum of the pitch angles so far; origins at horizontal reach r, height h
    phi = np.zeros_like(q1)
    r = np.zeros_like(q1)
    h = np.full_like(q1, _L1)
    for i, (angle, length) in enumerate(((q2, _L2), (q3, _L3), (q4, _L4), (None, None)), 1):
        if angle is not None:
            phi = phi + angle
        cp, sp = np.cos(phi), np.sin(phi)
        out[..., i, 0, 0], out[..., i, 0, 1], out[..., i, 0, 2] = c1 * cp, -c1 * sp, s1
        out[..., i, 1, 0], out[..., i, 1, 1], out[..., i, 1, 2] = s1 * cp, -s1 * sp, -c1
        out[..., i, 2, 0], out[..., i, 2, 1] = sp, cp
        out[..., i, 0, 3], out[..., i, 1, 3], out[..., i, 2, 3] = c1 * r, s1 * r, h
        if length is not None:
            r = r + length * cp
            h = h + length * sp
    return out


def jacobian(q: ArrayLike) -> NDArray[np.float64]:
    """Geometric Jacobian of the tool point, expressed in the base frame.

    The rows are ``[v; w]``: the linear velocity of the tool-frame origin (rows 0-2, m/s) and
    the angular velocity of the tool frame (rows 3-5, rad/s), both in base-frame axes, per unit
    joint rate. This is Pinocchio's ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` convention.
    For revolute joint :math:`i` with unit axis :math:`z_{i-1}` through :math:`o_{i-1}`, column
    :math:`i` is :math:`[z_{i-1} \\times (p - o_{i-1});\\ z_{i-1}]`.

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        Joint angles in rad.

    Returns
    -------
    numpy.ndarray, shape (6, 4) or (N, 6, 4)
        The Jacobian; ``J[:3]`` alone is the 3x4 translational Jacobian :math:`\\partial p /
        \\partial \\q`.

    Raises
    ------
    ValueError
        If ``q`` has the wrong shape or is not finite.
    """
    qa = _as_joint_array(q)
    q1, q2, q3, q4 = np.moveaxis(qa, -1, 0)
    q23 = q2 + q3
    q234 = q23 + q4
    c1, s1 = np.cos(q1), np.sin(q1)
    # Horizontal (r) and vertical (h) extent of the chain from joint i to the tool point.
    r4, h4 = _L4 * np.cos(q234), _L4 * np.sin(q234)
    r3, h3 = r4 + _L3 * np.cos(q23), h4 + _L3 * np.sin(q23)
    r2, h2 = r3 + _L2 * np.cos(q2), h3 + _L2 * np.sin(q2)
    J = np.zeros((*qa.shape[:-1], 6, 4))
    J[..., 0, 0] = -s1 * r2
    J[..., 1, 0] = c1 * r2
    J[..., 5, 0] = 1.0
    for col, (r, h) in enumerate(((r2, h2), (r3, h3), (r4, h4)), start=1):
        J[..., 0, col] = -c1 * h
        J[..., 1, col] = -s1 * h
        J[..., 2, col] = r
        J[..., 3, col] = s1  # joint axes 2-4 are z_1 = (s1, -c1, 0), the third column of T
        J[..., 4, col] = -c1
    return J


class UnreachableError(InputError):
    """The requested tool pose lies outside the arm's workspace.

    Attributes
    ----------
    target : tuple of float
        The requested tool position (m, base frame).
    pitch : float
        The requested pitch :math:`\\q_2 + \\q_3 + \\q_4` (rad).
    distance : float
        How far the wrist point is out of reach (m, > 0): beyond :math:`L_2 + L_3` or inside
        :math:`|L_2 - L_3|` from the joint-2 axis.
    """

    def __init__(self, target: tuple[float, float, float], pitch: float, wrist: float) -> None:
        self.target = target
        self.pitch = float(pitch)
        self.wrist_distance = float(wrist)
        if wrist > _REACH_MAX:
            self.distance = wrist - _REACH_MAX
            side = f"beyond the maximum reach L2 + L3 = {_REACH_MAX:.3f} m"
        else:
            self.distance = _REACH_MIN - wrist
            side = f"inside the minimum reach |L2 - L3| = {_REACH_MIN:.3f} m"
        x, y, z = target
        super().__init__(
            f"target ({x:.6g}, {y:.6g}, {z:.6g}) m with pitch {self.pitch:.6g} rad is out of reach"
            f" by {self.distance:.6g} m: its wrist point is {wrist:.6g} m from the joint-2 axis,"
            f" {side}"
        )


def _wrap(angle: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def inverse_kinematics(
    position: ArrayLike,
    pitch: float,
    elbow: Literal["down", "up"] = "down",
    *,
    q1_on_axis: float = 0.0,
) -> NDArray[np.float64]:
    """Closed-form inverse kinematics, Eq. (3) of the seed paper as corrected.

    The pose of this 4-DOF arm is fixed by the tool position and the pitch
    :math:`\\phi = \\q_2 + \\q_3 + \\q_4`: the arm faces the target,
    :math:`\\q_1 = \\operatorname{atan2}(p_y, p_x)`, and the tool rotation is
    :math:`R_z(\\q_1) R_x(\\pi/2) R_z(\\phi)`, so :math:`\\phi` is measured in the vertical
    plane through the target from the horizontal direction pointing away from the joint-1 axis.
    The solution uses two-argument arctangents throughout and the corrected :math:`P, Q` of
    Eq. (3); see ``docs/theory/kinematics.rst`` for each correction.

    Parameters
    ----------
    position : array_like, shape (3,)
        Tool-point position :math:`p = (p_x, p_y, p_z)` in the base frame, m.
    pitch : float
        Tool pitch :math:`\\phi` in rad: :math:`-\\pi/2` points the last link straight down
        (trimming the top), 0 keeps it horizontal pointing outward (trimming the side).
    elbow : {"down", "up"}
        Elbow branch. ``"up"``: :math:`\\q_3 \\in [-\\pi, 0]`, the elbow (joint 3) lies above
        the line from the joint-2 axis to the wrist (joint 4) whenever the wrist is in front
        of the joint-2 axis; the paper's configurations of Eq. (6) and (7) are elbow-up.
        ``"down"``: :math:`\\q_3 \\in [0, \\pi]`, the mirror image below that line.
        At full stretch or fold both branches coincide.
    q1_on_axis : float, keyword-only
        :math:`\\q_1` (rad) to return when the target lies on the joint-1 axis (horizontal
        distance below 1e-12 m), where every :math:`\\q_1` reaches it. Default 0.

    Returns
    -------
    numpy.ndarray, shape (4,)
        Joint angles in rad: :math:`\\q_1 = \\operatorname{atan2}(p_y, p_x) \\in (-\\pi, \\pi]`
        (the branch that faces the target; :math:`\\q_1 + \\pi` with the arm folded back over
        the base is the other family, not returned), :math:`\\q_2, \\q_4 \\in (-\\pi, \\pi]`.
        Joint limits are not checked.

    Raises
    ------
    UnreachableError
        If the wrist point is farther than :math:`L_2 + L_3` or nearer than
        :math:`|L_2 - L_3|` from the joint-2 axis; the message gives the target and by how
        many metres it is out of reach.
    ValueError
        If ``position`` is not three finite numbers, ``pitch`` is not finite or ``elbow`` is
        neither ``"down"`` nor ``"up"``.
    TypeError
        If ``position``, ``pitch`` or ``q1_on_axis`` is not numeric.

    Examples
    --------
    >>> import numpy as np
    >>> from hedgedyn.kinematics import forward_kinematics, inverse_kinematics
    >>> q = inverse_kinematics([1.05, -0.30, 1.70], -np.pi / 2, elbow="up")
    >>> np.round(forward_kinematics(q)[:3, 3], 12)
    array([ 1.05, -0.3 ,  1.7 ])
    """
    try:
        p = np.asarray(position, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputTypeError(f"position must be three real numbers (m), got {position!r}") from exc
    if p.shape != (3,):
        raise InputError(f"position must have shape (3,) (m), got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"position must be finite, got {p!r}")
    phi = _real_scalar(pitch, "pitch", "rad")
    q1_axis = _real_scalar(q1_on_axis, "q1_on_axis", "rad")
    if not isinstance(elbow, str) or elbow not in ("down", "up"):
        raise InputError(f"elbow must be 'down' or 'up', got {elbow!r}")
    px, py, pz = (float(v) for v in p)

    # theta_1: two-argument arctangent (Eq. 3 prints tan^-1(p_y/p_x), which loses the quadrant).
    rho = math.hypot(px, py)
    q1 = _wrap(q1_axis) if rho < _ON_AXIS else math.atan2(py, px)
    c1, s1 = math.cos(q1), math.sin(q1)

    # Wrist point in the arm plane, relative to the joint-2 axis: Eq. (3)'s M and N with
    # n = (c1 c_phi, s1 c_phi, s_phi), i.e. M = L2 s2 + L3 s23 and N = L2 c2 + L3 c23.
    cphi, sphi = math.cos(phi), math.sin(phi)
    M = pz - _L1 - _L4 * sphi
    N = px * c1 + py * s1 - _L4 * cphi
    wrist = math.hypot(M, N)
    if wrist > _REACH_MAX + _STRETCH_TOL or wrist < _REACH_MIN - _STRETCH_TOL:
        raise UnreachableError((px, py, pz), phi, wrist)

    # theta_3: law of cosines, c3 = (M^2 + N^2 - L2^2 - L3^2) / (2 L2 L3); atan2 with the
    # elbow's sign of s3 (Eq. 3 prints a one-argument tan^-1 with the + root only).
    K = M * M + N * N - _L2 * _L2 - _L3 * _L3
    c3 = min(1.0, max(-1.0, K / (2.0 * _L2 * _L3)))
    s3 = math.sqrt(max(0.0, 1.0 - c3 * c3))
    if elbow == "up":
        s3 = -s3
    q3 = math.atan2(s3, c3)

    # theta_2: Eq. (3)'s ratio is right; its signs need atan2.
    A = _L2 + _L3 * c3
    B = _L3 * s3
    q2 = math.atan2(A * M - B * N, A * N + B * M)

    # theta_4 = atan2(P, Q) with P = L4 s4 and Q = L4 c4 (corrected: -L1 c23 in P and
    # s23 p_z in Q); equal to pitch - theta_2 - theta_3 wrapped to (-pi, pi].
    c23, s23 = math.cos(q2 + q3), math.sin(q2 + q3)
    rho_signed = c1 * px + s1 * py
    P = -s23 * rho_signed + c23 * pz + _L2 * math.sin(q3) - _L1 * c23
    Q = c23 * rho_signed + s23 * pz - _L3 - _L2 * math.cos(q3) - _L1 * s23
    q4 = math.atan2(P, Q)
    return np.array([q1, q2, q3, q4])


@dataclass(frozen=True, slots=True, eq=False)
class QuinticTrajectory:
    """Rest-to-rest quintic joint trajectory, Eq. (4) with the constraints of Eq. (5).

    Each joint follows :math:`q(t) = a_0 + a_1 t + \\dots + a_5 t^5` with zero velocity and
    acceleration at :math:`t = 0` and :math:`t = t_f`, which gives :math:`a_0 = q_0`,
    :math:`a_1 = a_2 = 0`, :math:`a_3 = 10\\Delta/t_f^3`, :math:`a_4 = -15\\Delta/t_f^4`,
    :math:`a_5 = 6\\Delta/t_f^5` with :math:`\\Delta = q_f - q_0`.

    Times outside :math:`[0, t_f]` hold the end values: :math:`q = q_0` before 0 and
    :math:`q_f` after :math:`t_f`, with zero velocity and acceleration (the trajectory is
    :math:`C^2` across both ends, so a reference held after the move is still smooth).

    Parameters
    ----------
    q0 : array_like, shape (n,) or scalar
        Initial joint angles (rad).
    qf : array_like, same shape as ``q0``
        Final joint angles (rad).
    tf : float
        Duration :math:`t_f > 0` (s).

    Attributes
    ----------
    coefficients : numpy.ndarray, shape (6, n)
        :math:`a_0 \\dots a_5` in ascending powers of t (row k multiplies :math:`t^k`).

    Raises
    ------
    ValueError
        If the shapes differ, a value is not finite, or ``tf`` is not positive.

    Examples
    --------
    >>> from hedgedyn.kinematics import QuinticTrajectory
    >>> traj = QuinticTrajectory([0.0, 1.0], [1.0, 0.0], 2.0)
    >>> q, qd, qdd = traj([0.0, 1.0, 2.0])
    >>> q
    array([[0. , 1. ],
           [0.5, 0.5],
           [1. , 0. ]])
    """

    q0: NDArray[np.float64]
    qf: NDArray[np.float64]
    tf: float
    coefficients: NDArray[np.float64] = field(init=False, repr=False)
    _delta: NDArray[np.float64] = field(init=False, repr=False)

    @property
    def cache_key(self) -> tuple[str, str, bytes, bytes, float]:
        """What this trajectory is, as a hashable value: equal keys, equal trajectories (and
        equal :meth:`casadi` expressions), so compiled loops that embed the reference can be
        kept by it instead of by object identity."""
        return (
            "quintic",
            type(self).__qualname__,
            self.q0.tobytes(),
            self.qf.tobytes(),
            float(self.tf),
        )

    def __post_init__(self) -> None:
        for name, value in (("q0", self.q0), ("qf", self.qf)):
            try:
                is_bool = np.asarray(value).dtype.kind == "b"
            except (TypeError, ValueError):
                is_bool = False  # not an array at all: the conversion below names it
            if is_bool:
                raise InputTypeError(f"{name} must be real angles (rad), got booleans {value!r}")
        try:
            q0 = np.atleast_1d(np.asarray(self.q0, dtype=np.float64))
            qf = np.atleast_1d(np.asarray(self.qf, dtype=np.float64))
        except (TypeError, ValueError) as exc:
            raise InputTypeError(
                f"q0 and qf must be real angles (rad), got {self.q0!r} and {self.qf!r}"
            ) from exc
        if q0.ndim != 1 or q0.size == 0:
            raise InputError(f"q0 must be a scalar or have shape (n,), got shape {q0.shape}")
        if qf.shape != q0.shape:
            raise InputError(f"qf must have the shape of q0 {q0.shape}, got shape {qf.shape}")
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(qf))):
            raise InputError(f"q0 and qf must be finite, got q0={q0!r}, qf={qf!r}")
        tf = _real_scalar(self.tf, "tf", "s")
        # Bounds keep tf**5 and 1/tf**3 finite in float64 (found by hypothesis,
        # tests/test_reliability.py): 1e-60 s to 1e60 s covers any physical duration.
        if not 1e-60 <= tf <= 1e60:
            raise InputError(
                f"tf must be in [1e-60, 1e60] s (a positive duration), got {self.tf!r}"
            )
        delta = qf - q0
        coeffs = np.zeros((6, q0.size))
        coeffs[0] = q0
        coeffs[3] = 10.0 * delta / tf**3
        coeffs[4] = -15.0 * delta / tf**4
        coeffs[5] = 6.0 * delta / tf**5
        object.__setattr__(self, "q0", _readonly(q0))
        object.__setattr__(self, "qf", _readonly(qf))
        object.__setattr__(self, "tf", tf)
        object.__setattr__(self, "coefficients", _readonly(coeffs))
        object.__setattr__(self, "_delta", _readonly(delta))

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self.q0.size)

    def __call__(
        self, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Evaluate position, velocity and acceleration.

        Parameters
        ----------
        t : float or array_like, shape (m,)
            Time(s) in s. Values outside ``[0, tf]`` hold the end values.

        Returns
        -------
        q, qd, qdd : numpy.ndarray
            Shape (n,) for a scalar ``t``, (m, n) for an array; rad, rad/s, rad/s^2.

        Raises
        ------
        ValueError
            If ``t`` is not finite or has more than one dimension.
        """
        if isinstance(t, (float, int)) and not isinstance(t, bool):
            # Fast path for one time (the closed loop asks once per sample).
            if not math.isfinite(t):
                raise InputError(f"t must be finite (s), got {t!r}")
            s = min(max(float(t), 0.0), self.tf) / self.tf
        else:
            ta = np.asarray(t, dtype=np.float64)
            if ta.ndim > 1:
                raise InputError(f"t must be a scalar or have shape (m,), got shape {ta.shape}")
            if not np.all(np.isfinite(ta)):
                raise InputError(f"t must be finite (s), got {t!r}")
            s = np.clip(ta, 0.0, self.tf)[..., None] / self.tf
        s2 = s * s
        # Normalised quintic blend h(s) = 10 s^3 - 15 s^4 + 6 s^5 and its derivatives; written
        # as q0 (1 - h) + qf h so that q(0) = q0 and q(tf) = qf hold exactly in floating point.
        h = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
        dh = s2 * (30.0 + s * (-60.0 + 30.0 * s))
        ddh = s * (60.0 + s * (-180.0 + 120.0 * s))
        q = self.q0 * (1.0 - h) + self.qf * h
        qd = self._delta * (dh / self.tf)
        qdd = self._delta * (ddh / self.tf**2)
        return q, qd, qdd

    def casadi(self, t: ca.SX | ca.MX, *, order: int = 2) -> tuple[ca.SX | ca.MX, ...]:
        """The trajectory and its derivatives as CasADi expressions of a symbolic time.

        The same blend as :meth:`__call__` (held at the end values outside ``[0, tf]``), so a
        reference can enter a DAE whose time is ``t`` (the ``"continuous"`` engine of
        :func:`hedgedyn.simulate`) or a model-based controller (the jerk, ``order=3``, of the
        flatness-based feedforward).

        Parameters
        ----------
        t : casadi.SX or casadi.MX, scalar
            Time (s).
        order : {0, 1, 2, 3}
            Highest derivative returned.

        Returns
        -------
        tuple of casadi expressions, each (n, 1)
            ``q`` (rad), then ``qd`` (rad/s), ``qdd`` (rad/s^2), ``qddd`` (rad/s^3) up to
            ``order``.
        """
        if order not in (0, 1, 2, 3):
            raise InputError(f"order must be 0, 1, 2 or 3, got {order!r}")
        tf = self.tf
        inside = ca.logic_and(t >= 0.0, t <= tf)
        s = ca.fmin(ca.fmax(t, 0.0), tf) / tf
        s2 = s * s
        h = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
        dh = s2 * (30.0 + s * (-60.0 + 30.0 * s))
        ddh = s * (60.0 + s * (-180.0 + 120.0 * s))
        dddh = 60.0 + s * (-360.0 + 360.0 * s)
        q0, delta = ca.DM(self.q0), ca.DM(self._delta)
        out = [q0 + delta * h]
        # outside [0, tf] the derivatives are zero (the blend is held)
        for k, g in enumerate((dh, ddh, dddh)[:order], start=1):
            out.append(delta * ca.if_else(inside, g / tf**k, 0.0))
        return tuple(out)
