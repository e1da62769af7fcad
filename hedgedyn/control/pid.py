"""The discrete PID law shared by the seed paper's controllers (PID, fuzzy PID, ANFIS-PID).

The PID is sampled every ``dt`` (1 ms in the paper, section 5), maps the tracking error of the
measured angles to the four valve voltages, and holds them over the sample (zero-order hold);
it implements :class:`hedgedyn.control.Controller` in both forms (the Python step and the
CasADi :class:`~hedgedyn.control.DiscreteLaw`). "Each link adopts a separate controller"
(section 5): all gains and states
are per joint, and the joints are coupled only through the plant.

The discrete law shared by PID, fuzzy PID and ANFIS-PID (gains :math:`K_{p,k}, K_{i,k},
K_{d,k}` may change every sample; for PID they are constant)::

    e_k = q_ref,k - q_k
    D_k = (e_k - e_{k-1}) / dt                              (no filter)
    D_k = (D_{k-1} + N (e_k - e_{k-1})) / (1 + N dt)        (filter N, backward Euler of N s/(s+N))
    I_k = I_{k-1} + dt Ki_k e_k                             (backward Euler; integrates Ki e)
    v_k = Kp_k e_k + I_k + Kd_k D_k
    u_k = clip(v_k, -u_max, u_max)

with ``e_{-1} = e_0`` after a reset, so the first sample has no derivative kick. The integral
state accumulates :math:`K_i e` rather than :math:`e`, so a scheduled :math:`K_i` changes the
integral's rate, not its stored value (no bump when the gain changes). Anti-windup:

- ``"clamping"`` (default, Simulink's *clamping*): when :math:`v_k` saturates and the error
  drives it further into saturation, the integral is not updated that sample;
- ``"back-calculation"``: :math:`I_k \\mathrel{+}= dt\\,K_b (u_{k-1} - v_{k-1})`;
- ``"none"``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._checks import float_array, real_number
from hedgedyn.control.protocol import ContinuousLaw, DiscreteLaw
from hedgedyn.errors import InputError, InputTypeError, UnsupportedControllerError

__all__ = [
    "PID",
    "GainSchedule",
    "PIDGains",
    "PIDState",
]

_ANTI_WINDUP = ("clamping", "back-calculation", "none")

# discrete_law() Functions by PID options and schedule (the schedule is kept to pin its id).
_LAW_CACHE: dict[tuple, tuple[ca.Function, ca.Function | None]] = {}


def _vector(name: str, value: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
    arr = float_array(value, name, finite=False).copy()
    if arr.ndim == 0 and n is not None:
        arr = np.full(n, float(arr))
    if arr.ndim != 1 or (n is not None and arr.shape != (n,)):
        expected = f"({n},)" if n is not None else "(n,)"
        raise InputError(f"{name} must have shape {expected}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True)
class PIDGains:
    """Per-joint PID gains.

    Units for a joint angle in rad and a valve voltage in V: ``kp`` in V/rad, ``ki`` in
    V/(rad s), ``kd`` in V s/rad.
    """

    kp: NDArray[np.float64]
    """Proportional gains (V/rad), shape (n,)."""
    ki: NDArray[np.float64]
    """Integral gains (V/(rad s)), shape (n,)."""
    kd: NDArray[np.float64]
    """Derivative gains (V s/rad), shape (n,)."""

    def __post_init__(self) -> None:
        kp = _vector("kp", self.kp)
        n = kp.shape[0]
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "ki", _vector("ki", self.ki, n))
        object.__setattr__(self, "kd", _vector("kd", self.kd, n))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.kp.shape[0])

    def as_array(self) -> NDArray[np.float64]:
        """Return the gains stacked as ``(3, n)``: rows Kp, Ki, Kd."""
        return np.stack([self.kp, self.ki, self.kd])


@dataclass(frozen=True, slots=True)
class PIDState:
    """The explicit state of the discrete PID law (per joint)."""

    integral: NDArray[np.float64]
    """Integral term :math:`I_k` (V)."""
    prev_error: NDArray[np.float64]
    """Error of the previous sample (rad)."""
    derivative: NDArray[np.float64]
    """(Filtered) error rate of the previous sample (rad/s)."""
    windup: NDArray[np.float64]
    """:math:`u_{k-1} - v_{k-1}` for back-calculation (V)."""
    started: bool = False
    """Whether a sample has been taken since the reset."""

    @classmethod
    def zeros(cls, n: int) -> PIDState:
        """The state after a reset."""
        z = np.zeros(n)
        return cls(integral=z, prev_error=z, derivative=z, windup=z, started=False)


#: A gain schedule maps the error and error rate (rad, rad/s), each shape (n,), to the gain
#: increments (dKp, dKi, dKd), an array of shape (3, n).
GainSchedule = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]


@dataclass(slots=True)
class PID:
    """Discrete per-joint PID with saturation, anti-windup and optional gain schedule.

    The fixed-gain PID of the paper's Table 1 is ``PID(gains, dt=1e-3, u_max=...)``. The fuzzy
    PID and ANFIS-PID are the same law with ``schedule`` set: at each sample the schedule maps
    ``(e, ec)`` to increments added to the base gains, ``K = K0 + dK`` (paper section 4.4.1).

    Parameters
    ----------
    gains : PIDGains
        Base gains :math:`K_{p0}, K_{i0}, K_{d0}`.
    dt : float
        Sampling period (s), positive.
    u_max : float or array_like, shape (n,)
        Output saturation (V): the valve's rated voltage.
    derivative_filter : float or None
        Filter coefficient :math:`N` (rad/s) of the derivative; ``None`` for the raw backward
        difference (the paper's "derivative on the error").
    anti_windup : {"clamping", "back-calculation", "none"}
    kb : float
        Back-calculation gain (1/s), used only with ``"back-calculation"``.
    schedule : callable or None
        Gain schedule ``(e, ec) -> (3, n)`` increments, or ``None`` for fixed gains.
    name : str
        Label used in tables and plots.
    schedule_casadi : casadi.Function or None
        The same schedule as a CasADi Function ``(e[n], ec[n]) -> dk[3, n]``, for the compiled
        closed loop (:func:`hedgedyn.simulate` with ``engine="rk4"``); required there when
        ``schedule`` is set.
    """

    gains: PIDGains
    dt: float
    u_max: float | NDArray[np.float64]
    derivative_filter: float | None = None
    anti_windup: str = "clamping"
    kb: float = 0.0
    schedule: GainSchedule | None = None
    name: str = "PID"
    schedule_casadi: ca.Function | None = None
    state: PIDState = field(init=False)
    _last_gains: NDArray[np.float64] = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.gains, PIDGains):
            raise InputTypeError(f"gains must be a PIDGains, got {type(self.gains).__name__}")
        if not (real_number(self.dt, "dt") > 0):
            raise InputError(f"dt must be a positive sampling period in s, got {self.dt!r}")
        self.u_max = _vector("u_max", self.u_max, self.gains.n)
        if np.any(self.u_max <= 0):
            raise InputError(f"u_max must be positive, got {self.u_max.tolist()}")
        if self.derivative_filter is not None and not (
            np.isfinite(self.derivative_filter) and self.derivative_filter > 0
        ):
            raise InputError(
                f"derivative_filter must be a positive coefficient N in rad/s or None, "
                f"got {self.derivative_filter!r}"
            )
        if self.anti_windup not in _ANTI_WINDUP:
            raise InputError(
                f"anti_windup must be one of {_ANTI_WINDUP}, got {self.anti_windup!r}"
            )
        if not (np.isfinite(self.kb) and self.kb >= 0):
            raise InputError(f"kb must be a non-negative gain in 1/s, got {self.kb!r}")
        self.reset()

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return self.gains.n

    def reset(self) -> None:
        """Clear the integral and derivative memory; gains return to the base gains."""
        self.state = PIDState.zeros(self.n_joints)
        self._last_gains = self.gains.as_array()

    def update(
        self, state: PIDState, e: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], PIDState, NDArray[np.float64]]:
        """One sample of the law, as a pure function of the state.

        Parameters
        ----------
        state : PIDState
            State before the sample.
        e : ndarray, shape (n,)
            Tracking error :math:`q_{ref} - q` (rad).

        Returns
        -------
        u : ndarray, shape (n,)
            Saturated output (V).
        new_state : PIDState
        gains : ndarray, shape (3, n)
            The gains used at this sample.
        """
        dt = self.dt
        prev = state.prev_error if state.started else e
        diff = e - prev
        if self.derivative_filter is None:
            d = diff / dt
        else:
            n_f = self.derivative_filter
            d = (state.derivative + n_f * diff) / (1.0 + n_f * dt)
        k = self.gains.as_array()
        if self.schedule is not None:
            dk = np.asarray(self.schedule(e, d), dtype=float)
            if dk.shape != k.shape or not np.all(np.isfinite(dk)):
                raise InputError(
                    f"gain schedule returned {dk!r}; expected finite increments of shape {k.shape}"
                )
            k = k + dk
        kp, ki, kd = k
        integral = state.integral + dt * ki * e
        if self.anti_windup == "back-calculation":
            integral = integral + dt * self.kb * state.windup
        v = kp * e + integral + kd * d
        u = np.clip(v, -self.u_max, self.u_max)
        if self.anti_windup == "clamping":
            pushing = (v != u) & (np.sign(ki * e) == np.sign(v))
            if np.any(pushing):
                integral = np.where(pushing, state.integral, integral)
                v = kp * e + integral + kd * d
                u = np.clip(v, -self.u_max, self.u_max)
        new_state = PIDState(
            integral=integral, prev_error=e, derivative=d, windup=u - v, started=True
        )
        return u, new_state, k

    def step(
        self, t: float, r: NDArray[np.float64], y: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Sample the controller (:meth:`hedgedyn.control.Controller.step`).

        Parameters
        ----------
        t : float
            Time (s).
        r : ndarray, shape (3n,)
            Reference sample ``(q_ref, qd_ref, qdd_ref)``; the PID uses ``q_ref``.
        y : ndarray, shape (3n,)
            Measured outputs ``(q, qd, tau)``; the PID reads the angles ``y[:n]``.

        Returns
        -------
        ndarray, shape (n,)
            Valve voltages (V).

        Raises
        ------
        hedgedyn.errors.InputError
            If a measurement or reference is not finite or has the wrong shape.
        """
        n = self.n_joints
        r = float_array(r, "r", finite=False).ravel()
        y = float_array(y, "y", finite=False).ravel()
        if r.shape != (3 * n,) or y.shape != (3 * n,):
            raise InputError(
                f"{self.name}: expected r and y of shape ({3 * n},), got {r.shape} and {y.shape}"
            )
        q_ref, q = r[:n], y[:n]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(q_ref))):
            raise InputError(
                f"non-finite measurement or reference at t = {t!r}: q = {q.tolist()}, "
                f"q_ref = {q_ref.tolist()}"
            )
        u, self.state, self._last_gains = self.update(self.state, q_ref - q)
        return u

    def logged(self) -> dict[str, NDArray[np.float64]]:
        """``{"gains": (3, n)}``: the gains (Kp, Ki, Kd) used at the last sample."""
        return {"gains": self._last_gains}

    # ------------------------------------------------------------------ CasADi form
    @property
    def n_law_states(self) -> int:
        """Length of the flat state vector of :meth:`casadi_law` and :meth:`discrete_law`."""
        return 4 * self.n_joints + 1

    def law_state_vector(self, state: PIDState | None = None) -> NDArray[np.float64]:
        """``state`` (default: the state after a reset) as the flat vector of :meth:`casadi_law`:
        ``(integral, prev_error, derivative, windup, started)``."""
        st = PIDState.zeros(self.n_joints) if state is None else state
        return np.concatenate(
            [st.integral, st.prev_error, st.derivative, st.windup, [float(st.started)]]
        )

    def casadi_law(self) -> ca.Function:
        """The law of :meth:`update` as a CasADi Function of the error.

        ``pid_law(s, e, k0, u_max) -> (u, s_next, k)`` with ``s`` the flat state of
        :meth:`law_state_vector`, ``e`` the error (n), ``k0`` the base gains as the (3, n)
        matrix (Kp; Ki; Kd) and ``u_max`` (n); ``k`` the gains used. The base gains are inputs,
        so one compiled loop serves any gains. Equal to :meth:`update` to rounding
        (``tests/test_control.py``).

        Raises
        ------
        ValueError
            If the controller has a Python ``schedule`` but no ``schedule_casadi``.
        """
        self._require_casadi_schedule()
        n = self.n_joints
        s, e = ca.SX.sym("s", self.n_law_states), ca.SX.sym("e", n)
        k0, u_max = ca.SX.sym("k0", 3, n), ca.SX.sym("u_max", n)
        u, s_next, k = self.discrete_terms(s, e, k0, u_max)
        return ca.Function(
            "pid_law",
            [s, e, k0, u_max],
            [u, s_next, k],
            ["s", "e", "k0", "u_max"],
            ["u", "s_next", "k"],
        )

    def discrete_terms(
        self, s: ca.SX, e: ca.SX, k0: ca.SX, u_max: ca.SX, u_ff: Any = 0.0
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The sampled law as CasADi expressions: ``(u, s_next, k)`` of :meth:`casadi_law`.

        ``u_ff`` (V, n or scalar) is added to the PID's output before the saturation, and the
        anti-windup sees the sum (what a feedforward + PID controller such as
        :class:`~hedgedyn.control.feedforward.FeedforwardPID` needs); 0 gives the PID itself.
        """
        n, dt = self.n_joints, self.dt
        integral, prev_e = s[:n], s[n : 2 * n]
        deriv, windup, started = s[2 * n : 3 * n], s[3 * n : 4 * n], s[4 * n]
        prev = ca.if_else(started > 0.5, prev_e, e)
        diff = e - prev
        if self.derivative_filter is None:
            d = diff / dt
        else:
            nf = self.derivative_filter
            d = (deriv + nf * diff) / (1.0 + nf * dt)
        k = k0
        if self.schedule_casadi is not None:
            k = k0 + self.schedule_casadi(e, d)
        kp, ki, kd = k[0, :].T, k[1, :].T, k[2, :].T
        integ = integral + dt * ki * e
        if self.anti_windup == "back-calculation":
            integ = integ + dt * self.kb * windup
        v = u_ff + kp * e + integ + kd * d
        u = ca.fmin(ca.fmax(v, -u_max), u_max)
        if self.anti_windup == "clamping":
            pushing = ca.logic_and(v != u, ca.sign(ki * e) == ca.sign(v))
            integ = ca.if_else(pushing, integral, integ)
            v = u_ff + kp * e + integ + kd * d
            u = ca.fmin(ca.fmax(v, -u_max), u_max)
        return u, ca.vertcat(integ, e, d, u - v, 1.0), k

    def continuous_terms(
        self, x: ca.SX, r: ca.SX, y: ca.SX, k0: ca.SX, u_max: ca.SX, u_ff: Any = 0.0
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The continuous law of :meth:`continuous_law` as CasADi expressions:
        ``(u, x_dot, k)`` of the states ``x``, reference ``r`` and outputs ``y``.

        ``u_ff`` (V) is added before the saturation, as in :meth:`discrete_terms`.
        """
        n = self.n_joints
        integral = x[:n]
        e = r[:n] - y[:n]
        e_rate = r[n : 2 * n] - y[n : 2 * n]
        if self.derivative_filter is None:
            d, xf_dot = e_rate, ca.SX(0, 1)
        else:
            xf = x[n:]
            d, xf_dot = xf, self.derivative_filter * (e_rate - xf)
        k = k0 if self.schedule_casadi is None else k0 + self.schedule_casadi(e, d)
        kp, ki, kd = k[0, :].T, k[1, :].T, k[2, :].T
        v = u_ff + kp * e + integral + kd * d
        u = ca.fmin(ca.fmax(v, -u_max), u_max)
        i_dot = ki * e
        if self.anti_windup == "clamping":
            pushing = ca.logic_and(v != u, ca.sign(ki * e) == ca.sign(v))
            i_dot = ca.if_else(pushing, 0.0, i_dot)
        elif self.anti_windup == "back-calculation":
            i_dot = i_dot + self.kb * (u - v)
        return u, ca.vertcat(i_dot, xf_dot), k

    def discrete_law(self) -> DiscreteLaw:
        """The controller as a :class:`~hedgedyn.control.DiscreteLaw` (for the ``rk4`` engine).

        ``p = (Kp0, Ki0, Kd0, u_max)`` (4n values); the log is ``{"gains": (3, n)}``. The
        CasADi Function is built once per set of options and schedule and shared by every PID
        with them, so compiled loops are reused across gains.
        """
        n = self.n_joints
        key = (
            n,
            float(self.dt),
            self.derivative_filter,
            self.anti_windup,
            float(self.kb),
            id(self.schedule_casadi),
        )
        cached = _LAW_CACHE.get(key)
        if cached is None or cached[1] is not self.schedule_casadi:
            core = self.casadi_law()
            s = ca.SX.sym("s", self.n_law_states)
            t, r = ca.SX.sym("t"), ca.SX.sym("r", 3 * n)
            y, p = ca.SX.sym("y", 3 * n), ca.SX.sym("p", 4 * n)
            k0 = ca.reshape(p[: 3 * n], n, 3).T  # p holds Kp0, Ki0, Kd0 row after row
            u, s_next, k = core(s, r[:n] - y[:n], k0, p[3 * n :])
            fn = ca.Function(
                f"{self.name.lower().replace('-', '_')}_law",
                [s, t, r, y, p],
                [u, s_next, ca.vec(k.T)],
                ["s", "t", "r", "y", "p"],
                ["u", "s_next", "log"],
            )
            cached = (fn, self.schedule_casadi)
            _LAW_CACHE[key] = cached
        params = np.concatenate([self.gains.as_array().ravel(), self.u_max])
        return DiscreteLaw(cached[0], self.law_state_vector(), params, {"gains": (3, n)})

    def _require_casadi_schedule(self) -> None:
        if self.schedule is not None and self.schedule_casadi is None:
            raise UnsupportedControllerError(
                f"controller {self.name!r} has a gain schedule but no schedule_casadi: the "
                "'rk4' and 'continuous' engines need the schedule as a CasADi Function "
                "(PID(..., schedule_casadi=...)); run it with engine='sampled'"
            )

    def continuous_law(self) -> ContinuousLaw:
        r"""The continuous-time PID, for the ``"continuous"`` engine (the law of a Simulink
        model with continuous PID blocks).

        .. math:: e = \theta_{ref} - \theta, \quad D = \dot e = \dot\theta_{ref} - \dot\theta
                  \ (\text{or } \dot x_f = N(\dot e - x_f),\ D = x_f), \quad
                  K = K_0 + \Delta K(e, D),

        .. math:: v = K_p e + I + K_d D, \quad u = \operatorname{sat}(v), \quad
                  \dot I = K_i e \ (0 \text{ while clamped}; \ + K_b (u - v)
                  \text{ with back-calculation}).

        The derivative is the exact error rate from the measured velocity (the sampled law's
        backward difference is its 1 kHz approximation); the gain schedule's ``ec`` input is
        that rate. States: the integral ``I`` (V), and the filter ``x_f`` (rad/s) when a
        derivative filter is set; ``p`` and the log as in :meth:`discrete_law`.
        """
        self._require_casadi_schedule()
        n = self.n_joints
        key = (
            "continuous",
            n,
            self.derivative_filter,
            self.anti_windup,
            float(self.kb),
            id(self.schedule_casadi),
        )
        cached = _LAW_CACHE.get(key)
        n_x = 2 * n if self.derivative_filter is not None else n
        if cached is None or cached[1] is not self.schedule_casadi:
            x = ca.SX.sym("x", n_x)
            t, r = ca.SX.sym("t"), ca.SX.sym("r", 3 * n)
            y, p = ca.SX.sym("y", 3 * n), ca.SX.sym("p", 4 * n)
            k0 = ca.reshape(p[: 3 * n], n, 3).T
            u, x_dot, k = self.continuous_terms(x, r, y, k0, p[3 * n :])
            fn = ca.Function(
                f"{self.name.lower().replace('-', '_')}_ct_law",
                [x, t, r, y, p],
                [u, x_dot, ca.vec(k.T)],
                ["x", "t", "r", "y", "p"],
                ["u", "x_dot", "log"],
            )
            cached = (fn, self.schedule_casadi)
            _LAW_CACHE[key] = cached
        params = np.concatenate([self.gains.as_array().ravel(), self.u_max])
        # tolerances in the states' units: integral in V, filtered rate in rad/s
        atol = np.concatenate([np.full(n, 1e-7), np.full(n_x - n, 1e-6)])
        return ContinuousLaw(cached[0], np.zeros(n_x), params, {"gains": (3, n)}, atol=atol)

    def with_gains(self, gains: PIDGains) -> PID:
        """Return a fresh controller with other base gains and the same options."""
        return dataclasses.replace(self, gains=gains)
