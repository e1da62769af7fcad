r"""Baseline PID gains by a documented, reproducible procedure.

The seed paper gives no PID gains. Because the fuzzy PID and ANFIS-PID add increments to the
same base gains (section 4.4.1), the comparison of Table 1 is only fair if the base gains are
not hand-picked. hedgedyn tunes them per joint by **IAE minimisation on the linearised joint
under a robustness constraint**, in the spirit of Åström and Hägglund's M-constrained tuning
("Advanced PID Control", ISA 2006, ch. 7):

1. Linearise the coupled plant (:class:`hedgedyn.plant.HydraulicArm`) at rest at the start of
   the trajectory, with the Coulomb/Stribeck friction removed: friction has no meaningful
   linearisation at rest (the smoothed :math:`\tanh(v/v_\varepsilon)` would appear as an
   artificial viscous damping :math:`F_c/v_\varepsilon`), and is left for the controller to
   reject.
2. For joint :math:`j`, take the SISO model :math:`P_j(s)` from valve voltage :math:`u_j` to
   angle :math:`q_j` (the other inputs held), discretise it with a zero-order hold at the
   controller's sampling period.
3. Minimise, over :math:`(\log K_p, \log K_i, \log K_d)`, the integral of absolute error of the
   discrete closed loop :math:`C(z)P_j(z)/(1 + C(z)P_j(z))` tracking the joint's reference
   (deviation from its start), with :math:`C(z) = K_p + K_i T_s z/(z-1) + K_d (z-1)/(T_s z)`
   (the law of :mod:`hedgedyn.control`), subject to closed-loop stability and a maximum
   sensitivity :math:`M_s = \max_\omega |1/(1 + C P_j)| \le M_{s,\max}` (1.7 by default, a
   common robustness target: gain margin >= 2.4, phase margin >= 34 degrees).

The optimiser is SciPy's Nelder-Mead from a deterministic start; the procedure is deterministic
and takes a few seconds. :func:`tune_pid_gains` returns the gains together with the per-joint
:math:`M_s`, IAE and model, so a user can check every number.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._native import interrupts_as_themselves
from hedgedyn.control import PIDGains
from hedgedyn.errors import InputError, TuningError
from hedgedyn.params import FrictionParams, HydraulicParams

__all__ = [
    "JointTuning",
    "closed_loop_error",
    "closed_loop_iae",
    "joint_model",
    "linearise",
    "max_sensitivity",
    "tune_pid_gains",
    "without_friction",
]

_N_FREQ = 600


def without_friction(params: HydraulicParams) -> HydraulicParams:
    """A copy of ``params`` with zero static and Coulomb friction on every actuator."""
    acts = []
    for a in params.actuators:
        f = a.friction
        acts.append(
            replace(
                a, friction=FrictionParams(0.0, 0.0, f.stribeck_velocity, f.smoothing_velocity)
            )
        )
    return replace(params, actuators=tuple(acts))


def linearise(
    arm, q: ArrayLike, *, friction: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Continuous linearisation ``(A, B)`` of the arm at rest at ``q``.

    :meth:`hedgedyn.plant.HydraulicArm.linearise`. With ``friction=False`` (what
    :func:`tune_pid_gains` designs on) the Coulomb and Stribeck friction force is held at its
    value: at rest it has no slope a linear design can use, and its smoothed slope would be an
    artefact of ``v_eps``; the viscous terms stay.

    Parameters
    ----------
    arm : HydraulicArm
    q : array_like, shape (n,)
        Joint angles (rad) of the equilibrium.

    Returns
    -------
    A : ndarray, shape (n_states, n_states)
    B : ndarray, shape (n_states, n)
        :math:`\\dot{\\delta x} = A\\,\\delta x + B\\,\\delta u` about the equilibrium.
    """
    A, B, _, _ = arm.linearise(q, friction=friction)
    return np.asarray(A, dtype=float), np.asarray(B, dtype=float)


def joint_model(
    A: NDArray[np.float64], B: NDArray[np.float64], joint: int, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """ZOH-discretised SISO transfer function ``(num, den)`` from ``u_joint`` to ``q_joint``.

    The model keeps the joint's own states (:math:`q_j, \\dot q_j, \tau_j`, or the two
    chamber pressures of a two-chamber arm) of the full linearisation (the diagonal block):
    the effective inertia :math:`(M^{-1})_{jj}` with the other joints free is in it, the
    dynamic coupling to them is not (decentralised design, as
    the paper's "each link adopts a separate controller"). Keeping the full model
    would leave the other joints' open-loop integrators as uncancelled poles at z = 1.
    """
    # scipy.signal pulls in scipy.stats (~0.5 s of import): imported where needed, so
    # that `import hedgedyn` and a cached `hedgedyn table1` do not pay for it
    from scipy import signal

    n = B.shape[1]
    # the joint's own states: one per block of n (q, qd, tau -- or q, qd, p1, p2)
    idx = [joint + k * n for k in range(A.shape[0] // n)]
    a = A[np.ix_(idx, idx)]
    b = B[idx, joint : joint + 1]
    c = np.zeros((1, len(idx)))
    c[0, 0] = 1.0
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, np.zeros((1, 1))), dt, "zoh")
    num, den = signal.ss2tf(ad, bd, cd, dd)
    return np.trim_zeros(num[0], "f"), den


def _controller_tf(kp: float, ki: float, kd: float, dt: float) -> tuple[NDArray, NDArray]:
    # C(z) = kp + ki*dt*z/(z-1) + kd*(z-1)/(dt*z) over the common denominator z(z-1).
    num = (
        kp * np.array([1.0, -1.0, 0.0])
        + ki * dt * np.array([1.0, 0.0, 0.0])
        + (kd / dt) * np.array([1.0, -2.0, 1.0])
    )
    den = np.array([1.0, -1.0, 0.0])
    return num, den


class _JointLoop:
    """The discrete loop of one joint for many gains: what does not depend on them, once.

    The frequency grid of :func:`max_sensitivity` and the plant's polynomials are prepared at
    construction; each candidate then costs two convolutions (no :class:`numpy.poly1d`), the
    roots of the characteristic polynomial, two polynomial evaluations on the grid and one
    filter pass. The arithmetic is the one the module has always used, operation for
    operation, so the tuned gains are the same bit for bit: Nelder-Mead on this cost is
    sensitive to rounding (the M_s penalty makes a ridge), and an algebraically equal form
    (e.g. ``C(z) P(z)`` from precomputed factors) can end in another local optimum.
    """

    def __init__(self, plant: tuple[NDArray, NDArray], dt: float) -> None:
        self.num = np.trim_zeros(np.atleast_1d(np.asarray(plant[0], dtype=float)), "f")
        self.den = np.trim_zeros(np.atleast_1d(np.asarray(plant[1], dtype=float)), "f")
        self.dt = float(dt)
        w = np.logspace(-3, np.log10(np.pi / dt), _N_FREQ)
        self._z = np.exp(1j * w * dt)

    def _polynomials(
        self, gains: tuple[float, float, float]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Loop numerator and denominator and the closed loop's characteristic polynomial."""
        cn, cd = _controller_tf(*gains, self.dt)
        ln = np.convolve(np.trim_zeros(cn, "f"), self.num)
        ld = np.convolve(cd, self.den)
        return ln, ld, np.polyadd(ld, ln)

    def _ms(self, ln: NDArray[np.float64], ld: NDArray[np.float64]) -> float:
        loop = np.polyval(ln, self._z) / np.polyval(ld, self._z)
        return float(np.max(np.abs(1.0 / (1.0 + loop))))

    def max_sensitivity(self, gains: tuple[float, float, float]) -> float:
        """:math:`M_s` on the grid, ``inf`` if the closed loop is unstable."""
        ln, ld, char = self._polynomials(gains)
        if np.any(np.abs(np.roots(char)) >= 1.0 - 1e-12):
            return float("inf")
        return self._ms(ln, ld)

    def _error(
        self, ln: NDArray[np.float64], char: NDArray[np.float64], reference: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        # scipy.signal pulls in scipy.stats (~0.5 s of import): imported where needed, so
        # that `import hedgedyn` and a cached `hedgedyn table1` do not pay for it
        from scipy import signal

        # lfilter reads coefficients in powers of 1/z: pad the numerator to the
        # denominator's degree so that deg(num) < deg(den) keeps its delay.
        num = np.concatenate([np.zeros(len(char) - len(ln)), ln])
        return reference - signal.lfilter(num, char, reference)

    def error(
        self, gains: tuple[float, float, float], reference: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Tracking error (rad) of the linear closed loop on ``reference``."""
        ln, _, char = self._polynomials(gains)
        return self._error(ln, char, reference)

    def cost_terms(
        self, gains: tuple[float, float, float], reference: NDArray[np.float64]
    ) -> tuple[float, float]:
        """``(M_s, IAE)`` of one candidate; ``(inf, nan)`` if the loop is unstable."""
        ln, ld, char = self._polynomials(gains)
        if np.any(np.abs(np.roots(char)) >= 1.0 - 1e-12):
            return float("inf"), float("nan")
        err = self._error(ln, char, reference)
        return self._ms(ln, ld), float(np.sum(np.abs(err)) * self.dt)


def max_sensitivity(
    plant: tuple[NDArray, NDArray], gains: tuple[float, float, float], dt: float
) -> float:
    """:math:`M_s = \\max_\\omega |1/(1 + C P)|` of the discrete loop on a log grid to Nyquist;
    ``inf`` if the closed loop is unstable."""
    return _JointLoop(plant, dt).max_sensitivity(gains)


def closed_loop_error(
    plant: tuple[NDArray, NDArray],
    gains: tuple[float, float, float],
    reference: NDArray[np.float64],
    dt: float,
) -> NDArray[np.float64]:
    """Tracking error (rad) of the linear discrete closed loop, one value per sample."""
    return _JointLoop(plant, dt).error(gains, reference)


def closed_loop_iae(
    plant: tuple[NDArray, NDArray],
    gains: tuple[float, float, float],
    reference: NDArray[np.float64],
    dt: float,
) -> float:
    """Integral of absolute tracking error (rad s) of the linear discrete closed loop."""
    return float(np.sum(np.abs(closed_loop_error(plant, gains, reference, dt))) * dt)


@dataclass(frozen=True, slots=True)
class JointTuning:
    """Result of tuning one joint."""

    kp: float
    """Proportional gain (V/rad)."""
    ki: float
    """Integral gain (V/(rad s))."""
    kd: float
    """Derivative gain (V s/rad)."""
    ms: float
    """Maximum sensitivity of the tuned linear loop."""
    iae: float
    """IAE of the tuned linear loop on the reference (rad s)."""
    plant: tuple[NDArray[np.float64], NDArray[np.float64]]
    """The discrete SISO model ``(num, den)`` it was tuned on."""
    e_max: float
    """Largest absolute tracking error of the tuned linear loop (rad)."""
    ec_max: float
    """Largest absolute error rate of the tuned linear loop (rad/s)."""


#: Nelder-Mead's settings of :func:`tune_pid_gains` (log-gain tolerance, cost tolerance,
#: iterations).
_NM_OPTIONS = {"xatol": 1e-3, "fatol": 1e-9, "maxiter": 400}


def _grid_start(loop: _JointLoop, ms_max: float) -> NDArray[np.float64]:
    # The deterministic start: the largest proportional gain on a log grid for which a P loop
    # (with a negligible integral) meets the M_s bound, a slow integral (Ti = 2 s) and a
    # small derivative (Td = 2 ms).
    feasible = [
        kp for kp in np.logspace(-2, 4, 61) if loop.max_sensitivity((kp, 1e-9, 1e-9)) <= ms_max
    ]
    if not feasible:
        raise TuningError(f"no proportional gain in [1e-2, 1e4] V/rad meets M_s <= {ms_max}")
    kp0 = feasible[-1]
    return np.log([kp0, kp0 / 2.0, kp0 * 2e-3])


def _tune_joint(
    plant: tuple[NDArray, NDArray],
    reference: NDArray[np.float64],
    dt: float,
    ms_max: float,
) -> JointTuning:
    # scipy.optimize pulls in scipy.stats (~0.5 s of import): imported where needed, so
    # that `import hedgedyn` and a cached `hedgedyn table1` do not pay for it
    from scipy import optimize

    loop = _JointLoop(plant, dt)

    def cost(theta: NDArray[np.float64]) -> float:
        ms, iae = loop.cost_terms(tuple(np.exp(theta)), reference)
        if not np.isfinite(ms):
            return 1e6
        penalty = 1e3 * max(0.0, ms - ms_max) ** 2
        return iae * (1.0 + penalty)

    res = optimize.minimize(
        cost, _grid_start(loop, ms_max), method="Nelder-Mead", options=_NM_OPTIONS
    )
    kp, ki, kd = (float(v) for v in np.exp(res.x))
    ms = loop.max_sensitivity((kp, ki, kd))
    if not ms <= ms_max * 1.01:
        raise TuningError(f"tuning did not meet M_s <= {ms_max}: got {ms:.3g}")
    err = loop.error((kp, ki, kd), reference)
    return JointTuning(
        kp=kp,
        ki=ki,
        kd=kd,
        ms=ms,
        iae=float(np.sum(np.abs(err)) * dt),
        plant=plant,
        e_max=float(np.max(np.abs(err))),
        ec_max=float(np.max(np.abs(np.diff(err))) / dt),
    )


@interrupts_as_themselves
@interrupts_as_themselves
def tune_pid_gains(
    arm,
    reference,
    *,
    dt: float = 1e-3,
    t_final: float = 10.0,
    ms_max: float = 1.7,
) -> tuple[PIDGains, tuple[JointTuning, ...]]:
    """Tune the base PID gains of every joint (see the module docstring).

    Parameters
    ----------
    arm : HydraulicArm
        The plant; it is linearised without friction at ``reference(0)``.
    reference : callable
        ``reference(t) -> (q, qd, qdd)``, e.g.
        :func:`hedgedyn.paper.trajectories.paper_trajectory`.
    dt : float
        Sampling period (s).
    t_final : float
        Horizon of the IAE (s).
    ms_max : float
        Robustness bound on the maximum sensitivity, > 1.
    Returns
    -------
    gains : PIDGains
    details : tuple of JointTuning

    Raises
    ------
    hedgedyn.errors.InputError
        On a bound ``ms_max <= 1`` or a non-positive or non-finite ``dt`` or ``t_final``.
    hedgedyn.errors.TuningError
        If no proportional gain meets the bound, or the optimum does not.
    """
    if not ms_max > 1.0:
        raise InputError(f"ms_max must exceed 1, got {ms_max!r}")
    for name, v in (("dt", dt), ("t_final", t_final)):
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive finite time in s, got {v!r}")
    t = np.arange(round(t_final / dt) + 1) * dt
    q_ref = np.asarray(reference(t)[0], dtype=float)
    A, B = linearise(arm, q_ref[0], friction=False)
    details = []
    for j in range(arm.n_joints):
        plant = joint_model(A, B, j, dt)
        details.append(_tune_joint(plant, q_ref[:, j] - q_ref[0, j], dt, ms_max))
    gains = PIDGains([d.kp for d in details], [d.ki for d in details], [d.kd for d in details])
    return gains, tuple(details)


@dataclass(frozen=True, slots=True)
class Tuned:
    """Base gains of a case, the tuning details, and the fuzzy quantisation bounds."""

    gains: PIDGains
    """Baseline PID gains (shared by PID, FPID and ANFIS-PID)."""
    details: tuple[JointTuning, ...]
    """Per-joint tuning results (:class:`hedgedyn.control.tuning.JointTuning`)."""
    e_max: NDArray[np.float64]
    """Largest absolute tracking error of the fixed-gain PID on the scenario (rad), per
    joint: the error that the fuzzy universe E = [-6, 6] spans (ke = 6 / e_max)."""
    ec_max: NDArray[np.float64]
    """Largest absolute error rate of that run (rad/s), per joint (kec = 3 / ec_max)."""
