r"""Flatness-based feedforward and the two-degree-of-freedom controller FF+PID.

The load-pressure model of the arm (:mod:`hedgedyn.plant`) is *flat* in the joint angles
:math:`\theta`: its states :math:`(\theta, \dot\theta, \tau)`, its algebraic acceleration and
its input :math:`u` are functions of :math:`\theta` and its derivatives up to the third. Along
a reference :math:`\theta_r(t)` with derivatives up to the jerk (the quintic of Eq. (4)-(5)
gives them exactly, :meth:`hedgedyn.kinematics.QuinticTrajectory.casadi`) the inversion is

.. math::

   \tau_r &= M(\theta_r)\ddot\theta_r + C(\theta_r, \dot\theta_r)\dot\theta_r + G(\theta_r)
            + m J^2(\theta_r)\,\ddot\theta_r + F(\theta_r, \dot\theta_r), \\
   \dot\tau_r &= \frac{\partial\tau_r}{\partial\theta}\dot\theta_r
            + \frac{\partial\tau_r}{\partial\dot\theta}\ddot\theta_r
            + \frac{\partial\tau_r}{\partial\ddot\theta}\dddot\theta_r, \\
   u_r &: \quad f_{hyd}(\theta_r, \dot\theta_r, \tau_r, u_r) = \dot\tau_r,

with the rigid body from the CasADi twin of the URDF model
(:attr:`hedgedyn.dynamics.RigidBodyModel.symbolic`), the reflected piston inertia
:math:`mJ^2`, the loss torques :math:`F` (damping, Stribeck friction, :math:`mJ\dot J\dot\theta`)
and the torque rate :math:`f_{hyd}` of Eq. (16) with its :math:`\dot J/J` term, all from the
model's own actuators (:attr:`hedgedyn.hydraulic.ActuatorSet.function`). For the linear valve
of Eq. (9) :math:`f_{hyd}` is affine in the (unsaturated) voltage, so one Newton step from
:math:`u = 0` is the exact inverse; for the orifice valve a few Newton steps are taken
(:class:`FlatnessFeedforward`). ``docs/theory/model_based.rst`` derives it.

:class:`FeedforwardPID` adds the base PID of :mod:`hedgedyn.control.pid` as feedback:
:math:`u = \mathrm{sat}(u_r + K_p e + I + K_d D)`, with the PID's sampled law and clamping
anti-windup on the *total* voltage. It runs on every engine: the sampled form holds
:math:`u_r(t_k + \Delta t/2)` over the sample (the midpoint rule, second order in
:math:`\Delta t`), the continuous form uses :math:`u_r(t)`.
"""

from __future__ import annotations

import math
from typing import Any, Final, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn.control.pid import PID
from hedgedyn.control.protocol import ContinuousLaw, DiscreteLaw, LawController
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.plant import HydraulicArm

__all__ = [
    "HOLDS",
    "NONLINEAR_NEWTON_STEPS",
    "FeedforwardPID",
    "FlatnessFeedforward",
    "feedforward_voltage",
]

#: How the sampled law evaluates the feedforward over a sample ``[t_k, t_k + dt)``:
#: ``"midpoint"`` at ``t_k + dt/2`` (default), ``"sample"`` at ``t_k``.
HOLDS: Final[tuple[str, ...]] = ("midpoint", "sample")

#: Newton steps of the voltage inversion for a nonlinear (orifice) valve: from u = 0 the
#: iteration of the square-root flow converges to rounding in 4-5 steps on the paper's
#: trajectories (``tests/test_control_feedforward.py``); 8 leaves a margin.
NONLINEAR_NEWTON_STEPS: Final[int] = 8

# Feedforward objects by (model, reference, newton steps); the objects are kept to pin ids.
_FF_CACHE: dict[tuple[int, int, int], tuple[Any, Any, FlatnessFeedforward]] = {}
# Law Functions by (feedforward, PID options, hold, form).
_LAW_CACHE: dict[tuple, tuple[ca.Function, Any]] = {}


def _check_model(model: object) -> HydraulicArm:
    if not isinstance(model, HydraulicArm):
        raise InputTypeError(
            "the feedforward inverts a hedgedyn.plant.HydraulicArm (the load-pressure model, "
            f"state (q, qd, tau)); got {type(model).__name__}"
        )
    if model.n_states != 3 * model.n_joints:
        raise InputError(
            f"the feedforward inverts the load-pressure model with state (q, qd, tau), "
            f"{3 * model.n_joints} states; this model has {model.n_states}"
        )
    return model


def _check_reference(reference: object, n: int) -> Any:
    make = getattr(reference, "casadi", None)
    if make is None or not callable(make):
        raise InputTypeError(
            "the feedforward needs the reference's derivatives up to the jerk as CasADi "
            "expressions, reference.casadi(t, order=3) (e.g. a "
            f"hedgedyn.kinematics.QuinticTrajectory); got {type(reference).__name__}"
        )
    t = ca.SX.sym("t")
    try:
        parts = make(t, order=3)
    except (TypeError, ValueError) as exc:
        raise InputTypeError(
            f"reference.casadi(t, order=3) failed ({exc}); the feedforward needs the jerk"
        ) from exc
    if len(parts) != 4 or any(p.numel() != n for p in parts):
        raise InputError(
            f"reference.casadi(t, order=3) must return (q, qd, qdd, qddd), each of {n} "
            f"elements; got {len(parts)} parts"
        )
    return reference


class FlatnessFeedforward:
    r"""The inverse of the load-pressure model along a reference (module docstring).

    Parameters
    ----------
    model : HydraulicArm
        The design model (the nominal arm): its rigid body (symbolic twin), reflected piston
        inertias, loss torques and torque rates are inverted. Any valve model and piston
        option of :meth:`HydraulicArm.default` is inverted exactly (to the Newton iteration's
        rounding); a plant with another state (e.g. chamber pressures) is not a model this
        class inverts, but it can be the plant a :class:`FeedforwardPID` runs on.
    reference : QuinticTrajectory or similar
        Must provide ``reference.casadi(t, order=3) -> (q, qd, qdd, qddd)``.
    newton_steps : int, optional
        Newton steps of the voltage inversion from :math:`u = 0`; default 1 for linear
        valves (exact) and :data:`~hedgedyn.control.feedforward.NONLINEAR_NEWTON_STEPS` otherwise.

    Attributes
    ----------
    inverse : casadi.Function
        ``inverse(q, qd, qdd, qddd) -> (u, tau, tau_dot)`` (each (n,)): the inversion at one
        point of any trajectory (rad, rad/s, rad/s^2, rad/s^3 -> V, N m, N m/s). The voltage
        is *not* saturated: beyond the rated voltage the reference is not feasible.
    function : casadi.Function
        ``feedforward(t) -> (u, tau, tau_dot)`` along ``reference``.
    """

    __slots__ = ("function", "inverse", "model", "n_joints", "newton_steps", "reference")

    def __init__(
        self, model: HydraulicArm, reference: Any, *, newton_steps: int | None = None
    ) -> None:
        self.model = _check_model(model)
        n = self.model.n_joints
        self.n_joints = n
        self.reference = _check_reference(reference, n)
        linear = all(a.valve.model == "linear" for a in self.model.actuators.actuators)
        if newton_steps is None:
            steps = 1 if linear else NONLINEAR_NEWTON_STEPS
        elif isinstance(newton_steps, bool) or not isinstance(newton_steps, (int, np.integer)):
            raise InputTypeError(f"newton_steps must be an integer, got {newton_steps!r}")
        else:
            steps = int(newton_steps)
        if steps < 1:
            raise InputError(f"newton_steps must be >= 1, got {newton_steps!r}")
        self.newton_steps = steps
        self.inverse = self._build_inverse()
        t = ca.SX.sym("t")
        u, tau, tau_dot = self.inverse(*self.reference.casadi(t, order=3))
        self.function = ca.Function(
            "feedforward", [t], [u, tau, tau_dot], ["t"], ["u", "tau", "tau_dot"]
        )

    @classmethod
    def cached(
        cls, model: HydraulicArm, reference: Any, *, newton_steps: int | None = None
    ) -> FlatnessFeedforward:
        """The same as the constructor, but one object per (model, reference, steps), so
        that compiled loops built from it are reused."""
        key = (id(model), id(reference), -1 if newton_steps is None else int(newton_steps))
        hit = _FF_CACHE.get(key)
        if hit is not None and hit[0] is model and hit[1] is reference:
            return hit[2]
        ff = cls(model, reference, newton_steps=newton_steps)
        _FF_CACHE[key] = (model, reference, ff)
        return ff

    def _build_inverse(self) -> ca.Function:
        n = self.n_joints
        sym = self.model.rigid_body.symbolic
        hyd = self.model.actuators.function
        q, qd, qdd, qddd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "qddd"))
        u_s, tau_s = ca.SX.sym("u", n), ca.SX.sym("tau", n)
        _, refl, loss = hyd(q, qd, tau_s, u_s)
        # Torque balance of the plant's algebraic equation (Eq. 17 with Eq. 12's piston terms)
        tau = sym.inverse_dynamics(q, qd, qdd) + refl * qdd + loss
        # Its time derivative along the trajectory: directional derivative in (q, qd, qdd)
        tau_dot = ca.jtimes(tau, ca.vertcat(q, qd, qdd), ca.vertcat(qd, qdd, qddd))
        # Voltage: solve f_hyd(q, qd, tau, u) = tau_dot by Newton's method from u = 0. Each
        # joint's rate depends on its own voltage only, so the Jacobian is diagonal.
        rate = hyd(q, qd, tau_s, u_s)[0]
        slope = ca.diag(ca.jacobian(rate, u_s))
        step = ca.Function("newton_terms", [q, qd, tau_s, u_s], [rate, slope])
        u_max = ca.DM(self.model.rated_voltage)
        u = ca.DM.zeros(n)
        for _ in range(self.newton_steps):
            # the slope of a hard-saturated valve vanishes beyond the rating: evaluate it just
            # inside (for the linear valve one step from 0 never gets there)
            inside = ca.fmin(ca.fmax(u, -0.999 * u_max), 0.999 * u_max)
            r_i, _ = step(q, qd, tau, u)
            _, s_i = step(q, qd, tau, inside)
            u = u - (r_i - tau_dot) / s_i
        return ca.Function(
            "flat_inverse",
            [q, qd, qdd, qddd],
            [ca.cse(u), ca.cse(tau), ca.cse(tau_dot)],
            ["q", "qd", "qdd", "qddd"],
            ["u", "tau", "tau_dot"],
        )

    def __call__(self, t: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """``(u, tau, tau_dot)`` at the times ``t`` (s), each (len(t), n) (V, N m, N m/s)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        if ts.ndim != 1 or not np.all(np.isfinite(ts)):
            raise InputError(f"t must be finite times of shape (m,), got {t!r}")
        out = self.function.map(ts.size)(ts[None, :])
        return tuple(np.asarray(o, dtype=float).T for o in out)

    def voltage(
        self,
        t: ArrayLike,
        *,
        hold: Literal["midpoint", "sample"] | None = "midpoint",
        dt: float | None = None,
    ) -> NDArray[np.float64]:
        """The feedforward voltages (V), shape (len(t), n), for a sampled or continuous run.

        Parameters
        ----------
        t : array_like, shape (m,)
            Sample times (s).
        hold : {"midpoint", "sample"} or None
            ``"midpoint"``: :math:`u_r(t_k + dt/2)`, the value to hold over
            ``[t_k, t_k + dt)`` (default); ``"sample"``: :math:`u_r(t_k)`; None: the same
            as ``"sample"`` (the continuous-time signal at ``t``).
        dt : float, optional
            The sampling period (s), needed for ``"midpoint"``; default the spacing of ``t``.
        """
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        if hold not in (*HOLDS, None):
            raise InputError(f"hold must be one of {HOLDS} or None, got {hold!r}")
        if hold == "midpoint":
            if dt is None:
                if ts.size < 2:
                    raise InputError("hold='midpoint' needs dt or at least two times")
                dt = float(ts[1] - ts[0])
            if not (math.isfinite(dt) and dt > 0):
                raise InputError(f"dt must be a positive sampling period (s), got {dt!r}")
            ts = ts + 0.5 * dt
        return self(ts)[0]


def feedforward_voltage(
    model: HydraulicArm,
    reference: Any,
    t: ArrayLike,
    *,
    hold: Literal["midpoint", "sample"] | None = "midpoint",
    dt: float | None = None,
) -> NDArray[np.float64]:
    """The flatness-based feedforward voltages of ``model`` along ``reference`` at ``t``.

    Shorthand for ``FlatnessFeedforward(model, reference).voltage(t, hold=hold, dt=dt)``;
    apply them open loop with :func:`hedgedyn.simulate_open_loop` to see the model follow the
    reference.
    """
    return FlatnessFeedforward.cached(model, reference).voltage(t, hold=hold, dt=dt)


def _check_pid(pid: object) -> PID:
    if not isinstance(pid, PID):
        raise InputTypeError(f"pid must be a hedgedyn.control.PID, got {type(pid).__name__}")
    if pid.schedule is not None and pid.schedule_casadi is None:
        raise InputError(
            f"the PID {pid.name!r} has a gain schedule without schedule_casadi: FF+PID needs "
            "the schedule as a CasADi Function"
        )
    return pid


class FeedforwardPID(LawController):
    r"""Two degrees of freedom: the flatness-based feedforward plus the base PID as feedback.

    .. math:: u_k = \mathrm{sat}\bigl(u_r(t_k + \Delta t/2) + K_p e_k + I_k + K_d D_k\bigr)

    with the PID's error, derivative (backward difference or filter), backward-Euler integral
    and anti-windup exactly as :class:`~hedgedyn.control.PID` (``docs/theory/pid.rst``), the
    saturation and the clamping acting on the total voltage. Runs on the ``"sampled"``,
    ``"rk4"`` and ``"continuous"`` engines; the continuous form is
    :math:`u = \mathrm{sat}(u_r(t) + K_p e + I + K_d\dot e)`, :math:`\dot I = K_i e`.

    Parameters
    ----------
    model : HydraulicArm
        The design model inverted by the feedforward (:class:`FlatnessFeedforward`); keep it
        the nominal arm when the plant is perturbed.
    reference : QuinticTrajectory or similar
        The reference the controller will be run with; it must provide
        ``reference.casadi(t, order=3)``. (The controller's ``r`` input carries no jerk.)
    pid : PID
        The feedback: gains, sampling period, output limit, derivative filter, anti-windup
        and gain schedule are taken from it. Its ``dt`` is the controller's.
    name : str
        Label for tables and plots.
    hold : {"midpoint", "sample"}
        Where the sampled law evaluates the feedforward in its sample (:data:`HOLDS`).
    newton_steps : int, optional
        Passed to :class:`FlatnessFeedforward`.

    Notes
    -----
    ``p = (Kp0, Ki0, Kd0, u_max)`` as for the PID, so one compiled loop serves any gains.
    Logged: ``"u_ff"`` (n,), the feedforward voltage of the sample, and ``"gains"`` (3, n).
    """

    def __init__(
        self,
        model: HydraulicArm,
        reference: Any,
        pid: PID,
        *,
        name: str = "FF+PID",
        hold: Literal["midpoint", "sample"] = "midpoint",
        newton_steps: int | None = None,
    ) -> None:
        pid = _check_pid(pid)
        if hold not in HOLDS:
            raise InputError(f"hold must be one of {HOLDS}, got {hold!r}")
        self.feedforward = FlatnessFeedforward.cached(model, reference, newton_steps=newton_steps)
        if pid.n_joints != self.feedforward.n_joints:
            raise InputError(
                f"the PID has {pid.n_joints} joints, the model {self.feedforward.n_joints}"
            )
        self.pid = pid
        self.hold = hold
        params = np.concatenate([pid.gains.as_array().ravel(), pid.u_max])
        n = pid.n_joints
        shapes = {"u_ff": (n,), "gains": (3, n)}
        discrete = DiscreteLaw(self._discrete_function(), pid.law_state_vector(), params, shapes)
        fn, n_x = self._continuous_function()
        atol = np.concatenate([np.full(n, 1e-7), np.full(n_x - n, 1e-6)])
        continuous = ContinuousLaw(fn, np.zeros(n_x), params, shapes, atol=atol)
        super().__init__(discrete, dt=pid.dt, name=name, continuous=continuous)

    def _key(self, form: str) -> tuple:
        pid = self.pid
        return (
            form,
            id(self.feedforward),
            float(pid.dt),
            pid.derivative_filter,
            pid.anti_windup,
            float(pid.kb),
            id(pid.schedule_casadi),
            self.hold,
        )

    def _pins(self) -> tuple[Any, ...]:
        return (self.feedforward, self.pid.schedule_casadi)

    def _cached(self, form: str) -> ca.Function | None:
        hit = _LAW_CACHE.get(self._key(form))
        if hit is not None and all(a is b for a, b in zip(hit[1], self._pins(), strict=True)):
            return hit[0]
        return None

    def _discrete_function(self) -> ca.Function:
        fn = self._cached("discrete")
        if fn is not None:
            return fn
        pid = self.pid
        n, dt = pid.n_joints, pid.dt
        s = ca.SX.sym("s", pid.n_law_states)
        t, r = ca.SX.sym("t"), ca.SX.sym("r", 3 * n)
        y, p = ca.SX.sym("y", 3 * n), ca.SX.sym("p", 4 * n)
        k0 = ca.reshape(p[: 3 * n], n, 3).T
        t_ff = t + 0.5 * dt if self.hold == "midpoint" else t
        u_ff = self.feedforward.function(t_ff)[0]
        # the PID's own law, with the feedforward inside the saturation
        u, s_next, k = pid.discrete_terms(s, r[:n] - y[:n], k0, p[3 * n :], u_ff)
        fn = ca.Function(
            "ff_pid_law",
            [s, t, r, y, p],
            [u, s_next, ca.vertcat(u_ff, ca.vec(k.T))],
            ["s", "t", "r", "y", "p"],
            ["u", "s_next", "log"],
        )
        _LAW_CACHE[self._key("discrete")] = (fn, self._pins())
        return fn

    def _continuous_function(self) -> tuple[ca.Function, int]:
        pid = self.pid
        n = pid.n_joints
        n_x = 2 * n if pid.derivative_filter is not None else n
        fn = self._cached("continuous")
        if fn is not None:
            return fn, n_x
        x = ca.SX.sym("x", n_x)
        t, r = ca.SX.sym("t"), ca.SX.sym("r", 3 * n)
        y, p = ca.SX.sym("y", 3 * n), ca.SX.sym("p", 4 * n)
        k0 = ca.reshape(p[: 3 * n], n, 3).T
        u_ff = self.feedforward.function(t)[0]
        u, x_dot, k = pid.continuous_terms(x, r, y, k0, p[3 * n :], u_ff)
        fn = ca.Function(
            "ff_pid_ct_law",
            [x, t, r, y, p],
            [u, x_dot, ca.vertcat(u_ff, ca.vec(k.T))],
            ["x", "t", "r", "y", "p"],
            ["u", "x_dot", "log"],
        )
        _LAW_CACHE[self._key("continuous")] = (fn, self._pins())
        return fn, n_x

    def with_pid(self, pid: PID) -> FeedforwardPID:
        """The same feedforward with another feedback PID (e.g. other gains)."""
        return FeedforwardPID(
            self.feedforward.model,
            self.feedforward.reference,
            pid,
            name=self.name,
            hold=self.hold,  # type: ignore[arg-type]
            newton_steps=self.feedforward.newton_steps,
        )

    def __repr__(self) -> str:
        return (
            f"FeedforwardPID(name={self.name!r}, n_joints={self.n_joints}, dt={self.dt}, "
            f"hold={self.hold!r})"
        )
