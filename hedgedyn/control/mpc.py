r"""Nonlinear model predictive control (NMPC) of the arm, on its CasADi DAE, with IPOPT.

Every control period :math:`T_s` the controller solves, from the measured state :math:`x_0`
at :math:`t_0`,

.. math::

   \min_{u_0, \dots, u_{N-1}} \;
   \sum_{k=0}^{N-1} \int_{t_k}^{t_{k+1}} \ell(x(t), t)\,\mathrm{d}t
   + \sum_{k=0}^{N-1} \sum_i \frac{(u_{k,i} - u_{k-1,i})^2}{\sigma_{\Delta u}^2}

   \text{s.t.}\quad \dot x = f(x, z, u_k, w),\ 0 = g(x, z, u_k, w)\ \text{on}\
   [t_k, t_{k+1}),\quad x(t_0) = x_0,\quad |u_k| \le u_{max},\quad
   \theta_{min} \le \theta(t) \le \theta_{max},

with :math:`t_k = t_0 + kT_s`, the input held over each period, :math:`u_{-1}` the input
applied before, and the tracking cost
:math:`\ell = \sum_j ((\theta_j - \theta_{r,j})/\sigma_\theta)^2
+ ((\dot\theta_j - \dot\theta_{r,j})/\sigma_{\dot\theta})^2`. It applies :math:`u_0` for one
period and solves again (receding horizon).

Transcription (:class:`CollocationOCP`): direct collocation of the DAE itself -- no explicit
mass-matrix solve -- with Radau IIA points (degree :math:`d`, order :math:`2d - 1`, L-stable:
the stiff friction mode at rest, about -1900 1/s, is damped instead of resolved) on each
control period; the integral cost by the same Radau quadrature (exact for polynomials of
degree :math:`2d - 2`); the bounds on :math:`\theta` at every collocation point. The NLP is
solved by IPOPT (CasADi ``nlpsol``, MUMPS) with exact Hessians, warm-started from the previous
solution shifted by one period (primal and dual).

Offset-free tracking (:class:`NonlinearMPC`): the model carries a constant torque
disturbance :math:`w_\tau` in its torque balance and a torque-rate offset :math:`w_r` in its
Eq. (16); each period they are updated from the error between the measured velocities and
torques and the model's one-period prediction of them,
:math:`w \mathrel{+}= L\,S^{+}(y_{meas} - \hat y)` with the prediction's sensitivity
:math:`S = \partial\hat y/\partial w` (a prediction-error observer of the unmodelled
dynamics).

The MPC runs on the ``"sampled"`` engine only (a Python step calling the solver); it has no
:class:`~hedgedyn.control.DiscreteLaw`, so the ``"rk4"`` and ``"continuous"`` engines raise
:class:`~hedgedyn.errors.UnsupportedControllerError`. ``docs/theory/model_based.rst`` gives
the formulation and the choice of period, horizon and solver.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn.control.feedforward import FlatnessFeedforward
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.plant import HydraulicArm

__all__ = [
    "CollocationOCP",
    "MPCSettings",
    "NonlinearMPC",
    "OCPSolution",
    "SolveRecord",
    "radau_tableau",
]

#: IPOPT return statuses after which the returned iterate is used (else the previous plan).
USABLE_STATUSES: Final[frozenset[str]] = frozenset(
    {"Solve_Succeeded", "Solved_To_Acceptable_Level", "Maximum_Iterations_Exceeded"}
)


def radau_tableau(
    degree: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    r"""Radau IIA collocation of degree ``d``: points, derivative matrix and quadrature weights.

    Returns
    -------
    tau : ndarray, shape (d + 1,)
        :math:`0, \tau_1, \dots, \tau_d = 1` (the interval start, then the Radau points).
    C : ndarray, shape (d + 1, d)
        :math:`C_{r,j} = \ell_r'(\tau_j)`, the derivative at collocation point ``j`` of the
        Lagrange basis polynomial ``r`` on all ``d + 1`` points: the state polynomial's slope
        is :math:`\dot x(\tau_j) h = \sum_r C_{r,j} x_r`.
    B : ndarray, shape (d,)
        Quadrature weights :math:`b_j = \int_0^1 L_j(\tau)\,d\tau` of the Lagrange basis on
        the ``d`` Radau points (Radau IIA's :math:`b`; they sum to 1).
    """
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or degree < 1:
        raise InputError(f"degree must be a positive integer, got {degree!r}")
    d = int(degree)
    pts = np.asarray(ca.collocation_points(d, "radau"), dtype=float)
    tau = np.concatenate([[0.0], pts])
    C = np.zeros((d + 1, d))
    for r in range(d + 1):
        basis = np.poly1d([1.0])
        for m in range(d + 1):
            if m != r:
                basis *= np.poly1d([1.0, -tau[m]]) / (tau[r] - tau[m])
        slope = np.polyder(basis)
        C[r] = [slope(tau[j + 1]) for j in range(d)]
    B = np.zeros(d)
    for j in range(d):
        basis = np.poly1d([1.0])
        for m in range(d):
            if m != j:
                basis *= np.poly1d([1.0, -pts[m]]) / (pts[j] - pts[m])
        integral = np.polyint(basis)
        B[j] = integral(1.0) - integral(0.0)
    return tau, C, B


@dataclass(frozen=True, slots=True)
class OCPSolution:
    """One solve of a :class:`CollocationOCP`."""

    u: NDArray[np.float64]
    """Planned inputs, shape (N, n_u); ``u[0]`` is the move to apply."""
    x: NDArray[np.float64]
    """Planned states at the period boundaries, shape (N + 1, n_x) (``x[0]`` = the initial
    state)."""
    cost: float
    """Objective value."""
    iterations: int
    """IPOPT iterations."""
    status: str
    """IPOPT's return status."""
    success: bool
    """Whether IPOPT reports success."""
    wall_time: float
    """Wall-clock time of the solve (s)."""
    primal: NDArray[np.float64] = field(repr=False)
    """The NLP's primal solution (for warm starts)."""
    lam_x: NDArray[np.float64] = field(repr=False)
    """Bound multipliers."""
    lam_g: NDArray[np.float64] = field(repr=False)
    """Constraint multipliers."""


def _bounds(name: str, value: ArrayLike | None, n: int, fill: float) -> NDArray[np.float64]:
    if value is None:
        return np.full(n, fill)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,) or np.any(np.isnan(arr)):
        raise InputError(f"{name} must be {n} numbers (inf for none), got {value!r}")
    return arr


class CollocationOCP:
    r"""A tracking optimal control problem of a DAE, by Radau collocation, solved by IPOPT.

    The general core of :class:`NonlinearMPC` (module docstring): it knows nothing of the
    arm, so a small problem (e.g. a linear system whose optimum is a hand-solved QP) exercises
    the same code.

    Parameters
    ----------
    dae : casadi.Function
        ``dae(x, z, u, w) -> (ode, alg)``: :math:`\dot x` (n_x) and the algebraic residual
        (n_z, may be 0) at state ``x``, algebraic variables ``z``, input ``u`` (n_u) and
        constant parameters ``w`` (n_w, may be 0).
    stage_cost : casadi.Function
        ``l(x, z, u, t, w) -> scalar``, integrated over the horizon by the Radau quadrature.
    period : float
        Control period :math:`T_s` (s): the input is held over each.
    horizon : int
        Number of periods :math:`N`.
    degree : int
        Radau collocation points per period.
    input_rate_weight : array_like, shape (n_u,)
        Weights of :math:`(u_k - u_{k-1})^2` (1/V^2 for voltages).
    u_min, u_max : array_like, shape (n_u,)
        Input bounds.
    x_min, x_max : array_like, shape (n_x,), optional
        State bounds at every collocation point (``-inf``/``inf``: none).
    max_iter : int
        IPOPT iteration limit.
    tol : float
        IPOPT's convergence tolerance on the scaled NLP error.
    """

    def __init__(
        self,
        dae: ca.Function,
        stage_cost: ca.Function,
        *,
        period: float,
        horizon: int,
        degree: int = 3,
        input_rate_weight: ArrayLike,
        u_min: ArrayLike,
        u_max: ArrayLike,
        x_min: ArrayLike | None = None,
        x_max: ArrayLike | None = None,
        max_iter: int = 100,
        tol: float = 1e-8,
    ) -> None:
        if not isinstance(dae, ca.Function) or dae.n_in() != 4 or dae.n_out() != 2:
            raise InputTypeError("dae must be a casadi.Function (x, z, u, w) -> (ode, alg)")
        if not isinstance(stage_cost, ca.Function) or stage_cost.n_in() != 5:
            raise InputTypeError("stage_cost must be a casadi.Function (x, z, u, t, w) -> l")
        if not (math.isfinite(period) and period > 0):
            raise InputError(f"period must be a positive time in s, got {period!r}")
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise InputError(f"horizon must be a positive number of periods, got {horizon!r}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)):
            raise InputTypeError(f"max_iter must be an integer, got {max_iter!r}")
        if max_iter < 1 or not (math.isfinite(tol) and tol > 0):
            raise InputError(f"max_iter must be >= 1 and tol > 0, got {max_iter!r}, {tol!r}")
        nx, nz, nu, nw = (dae.numel_in(i) for i in range(4))
        if dae.numel_out(0) != nx or dae.numel_out(1) != nz:
            raise InputError(
                f"dae must return ode of {nx} and alg of {nz} elements, got "
                f"{dae.numel_out(0)} and {dae.numel_out(1)}"
            )
        self.n_x, self.n_z, self.n_u, self.n_w = nx, nz, nu, nw
        self.period = float(period)
        self.horizon = int(horizon)
        self.degree = int(degree)
        rate_w = _bounds("input_rate_weight", input_rate_weight, nu, 0.0)
        if np.any(rate_w < 0) or not np.all(np.isfinite(rate_w)):
            raise InputError(f"input_rate_weight must be finite and >= 0, got {rate_w}")
        self.u_min = _bounds("u_min", u_min, nu, -np.inf)
        self.u_max = _bounds("u_max", u_max, nu, np.inf)
        self.x_min = _bounds("x_min", x_min, nx, -np.inf)
        self.x_max = _bounds("x_max", x_max, nx, np.inf)
        if np.any(self.u_min > self.u_max) or np.any(self.x_min > self.x_max):
            raise InputError("every lower bound must be <= its upper bound")
        self._block = nu + self.degree * (nx + nz)
        self._build(dae, stage_cost, rate_w, int(max_iter), float(tol))

    # ------------------------------------------------------------------ transcription
    def _build(
        self, dae: ca.Function, cost: ca.Function, rate_w: NDArray, max_iter: int, tol: float
    ) -> None:
        nx, nz, nu, nw, d = self.n_x, self.n_z, self.n_u, self.n_w, self.degree
        h = self.period
        tau, C, B = radau_tableau(d)
        x0, t0 = ca.SX.sym("x0", nx), ca.SX.sym("t0")
        u_prev, w = ca.SX.sym("u_prev", nu), ca.SX.sym("w", nw)
        X0 = ca.SX.sym("X0", nx)
        vars_, lbw, ubw = [X0], [np.full(nx, -np.inf)], [np.full(nx, np.inf)]
        g, J = [X0 - x0], 0
        xk, uk_prev = X0, u_prev
        for k in range(self.horizon):
            U = ca.SX.sym(f"U{k}", nu)
            vars_.append(U)
            lbw.append(self.u_min)
            ubw.append(self.u_max)
            J += ca.sum1(rate_w * (U - uk_prev) ** 2)
            Xc, Zc = [], []
            for j in range(d):
                Xc.append(ca.SX.sym(f"X{k}_{j}", nx))
                Zc.append(ca.SX.sym(f"Z{k}_{j}", nz))
                vars_ += [Xc[-1], Zc[-1]]
                lbw += [self.x_min, np.full(nz, -np.inf)]
                ubw += [self.x_max, np.full(nz, np.inf)]
            points = [xk, *Xc]
            for j in range(d):
                slope = sum(C[r, j] * points[r] for r in range(d + 1))
                ode, alg = dae(Xc[j], Zc[j], U, w)
                g += [h * ode - slope, alg]
                tj = t0 + (k + tau[j + 1]) * h
                J += h * B[j] * cost(Xc[j], Zc[j], U, tj, w)
            xk, uk_prev = Xc[-1], U
        nlp = {
            "x": ca.vertcat(*vars_),
            "f": J,
            "g": ca.vertcat(*g),
            "p": ca.vertcat(x0, t0, u_prev, w),
        }
        opts = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": max_iter,
            "ipopt.tol": tol,
            "ipopt.linear_solver": "mumps",
        }
        self._solver = ca.nlpsol("ocp", "ipopt", nlp, opts)
        self._warm = ca.nlpsol(
            "ocp_warm",
            "ipopt",
            nlp,
            {
                **opts,
                # a shifted solution is close to the next optimum: start near the central path
                "ipopt.warm_start_init_point": "yes",
                "ipopt.warm_start_bound_push": 1e-8,
                "ipopt.warm_start_mult_bound_push": 1e-8,
                "ipopt.mu_init": 1e-6,
            },
        )
        self._lbw = np.concatenate(lbw)
        self._ubw = np.concatenate(ubw)
        self.n_vars = int(nlp["x"].numel())
        self.n_constraints = int(nlp["g"].numel())

    # ------------------------------------------------------------------ layout
    def _unpack(self, primal: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        nx, nz, nu, d = self.n_x, self.n_z, self.n_u, self.degree
        blocks = primal[nx:].reshape(self.horizon, self._block)
        u = blocks[:, :nu]
        last = nu + (d - 1) * (nx + nz)
        x = np.vstack([primal[:nx], blocks[:, last : last + nx]])
        return u, x

    def initial_guess(
        self,
        x: ArrayLike,
        z: ArrayLike,
        u: ArrayLike,
    ) -> NDArray[np.float64]:
        """A primal guess from states ``x`` (N d + 1, n_x) at the start and the collocation
        points, algebraic values ``z`` (N d, n_z) and inputs ``u`` (N, n_u)."""
        nd = self.horizon * self.degree
        xs = np.asarray(x, dtype=float).reshape(nd + 1, self.n_x)
        zs = np.asarray(z, dtype=float).reshape(nd, self.n_z)
        us = np.asarray(u, dtype=float).reshape(self.horizon, self.n_u)
        parts = [xs[0]]
        for k in range(self.horizon):
            parts.append(us[k])
            for j in range(self.degree):
                i = k * self.degree + j
                parts += [xs[i + 1], zs[i]]
        return np.concatenate(parts)

    def collocation_times(self, t0: float) -> NDArray[np.float64]:
        """Times (s) of the collocation points of a solve at ``t0``, shape (N d,)."""
        tau = radau_tableau(self.degree)[0][1:]
        k = np.arange(self.horizon)[:, None]
        return (t0 + (k + tau[None, :]) * self.period).ravel()

    def shift(self, sol: OCPSolution) -> tuple[NDArray, NDArray, NDArray]:
        """The solution moved one period ahead, for a warm start: ``(primal, lam_x, lam_g)``
        (the last period is repeated)."""
        nx, b = self.n_x, self._block
        ng_b = self.degree * (nx + self.n_z)

        def move(v: NDArray, head: int, size: int, start_of_next: NDArray) -> NDArray:
            blocks = v[head:]
            return np.concatenate([start_of_next, blocks[size:], blocks[-size:]])

        _, x = self._unpack(sol.primal)
        primal = move(sol.primal, nx, b, x[1])
        lam_x = move(sol.lam_x, nx, b, sol.lam_x[:nx])
        lam_g = move(sol.lam_g, nx, ng_b, sol.lam_g[:nx])
        return primal, lam_x, lam_g

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        x0: ArrayLike,
        t0: float,
        u_prev: ArrayLike,
        w: ArrayLike = (),
        *,
        guess: NDArray[np.float64] | None = None,
        warm: tuple[NDArray, NDArray, NDArray] | None = None,
    ) -> OCPSolution:
        """Solve from state ``x0`` at time ``t0`` (s) after input ``u_prev``.

        Parameters
        ----------
        guess : ndarray, optional
            Primal guess (:meth:`initial_guess`); default ``x0`` everywhere and zero inputs.
        warm : (primal, lam_x, lam_g), optional
            A warm start (:meth:`shift` of the previous solution), solved with IPOPT's
            warm-start options; overrides ``guess``.
        """
        x0 = np.asarray(x0, dtype=float).ravel()
        u_prev = np.asarray(u_prev, dtype=float).ravel()
        w = np.asarray(w, dtype=float).ravel()
        if x0.size != self.n_x or u_prev.size != self.n_u or w.size != self.n_w:
            raise InputError(
                f"expected x0 of {self.n_x}, u_prev of {self.n_u} and w of {self.n_w} values, "
                f"got {x0.size}, {u_prev.size}, {w.size}"
            )
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(u_prev))):
            raise InputError(f"non-finite initial state or input at t = {t0!r}: {x0}, {u_prev}")
        p = np.concatenate([x0, [float(t0)], u_prev, w])
        args: dict[str, Any] = {
            "p": p,
            "lbx": self._lbw,
            "ubx": self._ubw,
            "lbg": 0.0,
            "ubg": 0.0,
        }
        solver = self._solver
        if warm is not None:
            solver = self._warm
            args.update(x0=warm[0], lam_x0=warm[1], lam_g0=warm[2])
        else:
            if guess is None:
                guess = self.initial_guess(
                    np.tile(x0, (self.horizon * self.degree + 1, 1)),
                    np.zeros((self.horizon * self.degree, self.n_z)),
                    np.clip(np.zeros((self.horizon, self.n_u)), self.u_min, self.u_max),
                )
            args["x0"] = guess
        start = time.perf_counter()
        out = solver(**args)
        wall = time.perf_counter() - start
        st = solver.stats()
        primal = np.asarray(out["x"], dtype=float).ravel()
        u, x = self._unpack(primal)
        return OCPSolution(
            u=u,
            x=x,
            cost=float(out["f"]),
            iterations=int(st.get("iter_count", -1)),
            status=str(st.get("return_status", "unknown")),
            success=bool(st.get("success", False)),
            wall_time=wall,
            primal=primal,
            lam_x=np.asarray(out["lam_x"], dtype=float).ravel(),
            lam_g=np.asarray(out["lam_g"], dtype=float).ravel(),
        )


# ---------------------------------------------------------------------------- the arm
@dataclass(frozen=True, slots=True)
class MPCSettings:
    """Choices of :class:`NonlinearMPC`, each with its unit and reason
    (``docs/theory/model_based.rst``)."""

    period: float = 0.01
    """Control period :math:`T_s` (s), 10 samples of the 1 ms loop: the longest period with
    at least 4 samples per cycle of every oscillatory mode of the arm linearised along the
    paper's trajectories (4.7-19 Hz top, 6.3-22 Hz side: 4.5 to 21 periods per cycle;
    the theory page on model-based control; the same to 0.02 Hz on the re-sourced plant).
    20 ms would put the 22 Hz mode near the Nyquist frequency (25 Hz)."""
    horizon: int = 25
    """Periods in the horizon :math:`N`: 0.25 s, longer than one cycle of the slowest
    coupled mode (4.7 Hz: 0.21 s), so every mode the input excites is seen to swing back."""
    degree: int = 3
    """Radau points per period (order 5): the plan agrees with IDAS within 1e-6 rad
    (``tests/test_control_mpc.py``)."""
    position_scale: float = 1e-4
    r""":math:`\sigma_\theta` (rad): a tracking error of this size held over 1 s costs 1 (the
    tuned PID's MAE is 5e-5 to 1.2e-2 rad in the top case)."""
    velocity_scale: float = 1e-2
    r""":math:`\sigma_{\dot\theta}` (rad/s): velocity errors, for damping."""
    input_rate_scale: float = 0.3
    r""":math:`\sigma_{\Delta u}` (V): a voltage step of this size between periods costs 1."""
    disturbance_gain: float = 0.1
    """Gain :math:`L` of the prediction-error observer of :math:`w_\\tau, w_r`, in [0, 1]
    (0: off, no offset-free tracking). 0.1 makes the estimate's time constant
    :math:`T_s/L` = 0.1 s; 0.2 already destabilises the loop on a plant with half the bulk
    modulus (its prediction errors are dynamics, not constant disturbances), 0.05 doubles the
    MAE under leakage x3 (measured on the plant before the parameters were re-sourced;
    the theory page on model-based control)."""
    angle_gain: float = 1.0
    r"""Gain :math:`K` in [0, 1] of the angle estimate
    :math:`\hat\theta = \theta_{pred} + K(\theta_{meas} - \theta_{pred})` from the model's
    one-period prediction (driven by the measured velocities): 1 uses the measured angles
    as they are (default); below 1 it filters angle-sensor noise, with the time constant
    :math:`T_s/K`."""
    max_iter: int = 100
    """IPOPT iteration limit per solve."""
    tol: float = 1e-8
    """IPOPT's tolerance on the scaled NLP error."""

    def __post_init__(self) -> None:
        for name in ("period", "position_scale", "velocity_scale", "input_rate_scale", "tol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"MPCSettings.{name} must be positive, got {v!r}")
        if not (0.0 <= self.angle_gain <= 1.0):
            raise InputError(f"MPCSettings.angle_gain must be in [0, 1], got {self.angle_gain!r}")
        if not (0.0 <= self.disturbance_gain <= 1.0):
            raise InputError(
                f"MPCSettings.disturbance_gain must be in [0, 1], got {self.disturbance_gain!r}"
            )
        for name in ("horizon", "degree", "max_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise InputError(f"MPCSettings.{name} must be a positive integer, got {v!r}")


@dataclass(frozen=True, slots=True)
class SolveRecord:
    """One solve of a run of :class:`NonlinearMPC`."""

    t: float
    """Time of the solve (s)."""
    wall_time: float
    """Wall-clock time of the solve (s)."""
    iterations: int
    """IPOPT iterations."""
    status: str
    """IPOPT's return status."""
    used: bool
    """Whether its move was applied (else the previous plan's was)."""


class NonlinearMPC:
    r"""NMPC of the arm: the module's optimal control problem solved every control period.

    Parameters
    ----------
    model : HydraulicArm
        The prediction model (the nominal arm): its DAE (:meth:`HydraulicArm.dae`), rated
        voltages and stroke limits.
    reference : QuinticTrajectory or similar
        The reference over the horizon: ``reference.casadi(t, order=1)`` is required (the
        controller's ``r`` input is only the current sample); with ``order=3`` too, the first
        solve starts from the flatness-based inverse along it
        (:class:`~hedgedyn.control.feedforward.FlatnessFeedforward`).
    dt : float
        Sampling period of the engine (s); the controller solves every
        ``settings.period / dt`` samples and holds its move in between.
    settings : MPCSettings
    u_max : array_like, shape (n,), optional
        Input bounds (V), default the rated voltages.
    q_min, q_max : array_like, shape (n,), optional
        Angle bounds (rad), default the actuators' strokes (:attr:`HydraulicArm.stroke_limits`).
    name : str

    Attributes
    ----------
    solves : list of SolveRecord
        Every solve of the current run (cleared by :meth:`reset`).
    """

    def __init__(
        self,
        model: HydraulicArm,
        reference: Any,
        *,
        dt: float = 1e-3,
        settings: MPCSettings | None = None,
        u_max: ArrayLike | None = None,
        q_min: ArrayLike | None = None,
        q_max: ArrayLike | None = None,
        name: str = "NMPC",
    ) -> None:
        if not isinstance(model, HydraulicArm) or model.n_states != 3 * model.n_joints:
            raise InputTypeError(
                "the NMPC predicts with a hedgedyn.plant.HydraulicArm of state (q, qd, tau); "
                f"got {type(model).__name__}"
            )
        make = getattr(reference, "casadi", None)
        if make is None or not callable(make):
            raise InputTypeError(
                "the NMPC needs the reference over its horizon as reference.casadi(t, order=1) "
                f"(e.g. a QuinticTrajectory); got {type(reference).__name__}"
            )
        self.settings = MPCSettings() if settings is None else settings
        if not isinstance(self.settings, MPCSettings):
            raise InputTypeError(f"settings must be MPCSettings, got {type(settings).__name__}")
        if not (math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a positive sampling period in s, got {dt!r}")
        ratio = self.settings.period / dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise InputError(
                f"the control period {self.settings.period} s must be a whole number of "
                f"samples of dt = {dt} s"
            )
        self.model = model
        self.reference = reference
        self.dt = float(dt)
        self.name = str(name)
        n = model.n_joints
        self.n_joints = n
        self._ratio = round(ratio)
        lo, hi = model.stroke_limits
        if u_max is None:
            self.u_max = model.rated_voltage.copy()
        else:
            self.u_max = _bounds("u_max", u_max, n, np.nan)
        if np.any(~np.isfinite(self.u_max)) or np.any(self.u_max <= 0):
            raise InputError(f"u_max must be positive voltages, got {self.u_max}")
        self.q_min = lo.copy() if q_min is None else _bounds("q_min", q_min, n, -np.inf)
        self.q_max = hi.copy() if q_max is None else _bounds("q_max", q_max, n, np.inf)
        try:
            self._ff: FlatnessFeedforward | None = FlatnessFeedforward.cached(model, reference)
        except (InputTypeError, InputError):
            self._ff = None
        self.ocp = self._build_ocp()
        self._predict = self._predictor()
        self.solves: list[SolveRecord] = []
        self.reset()

    # ------------------------------------------------------------------ construction
    def _build_ocp(self) -> CollocationOCP:
        model, s, n = self.model, self.settings, self.n_joints
        x, z = ca.SX.sym("x", 3 * n), ca.SX.sym("z", n)
        u, w = ca.SX.sym("u", n), ca.SX.sym("w", 2 * n)
        ode, alg = model.dae_function(x, z, ca.vertcat(u, w[:n]))
        ode = ca.vertcat(ode[: 2 * n], ode[2 * n :] + w[n:])
        dae = ca.Function(
            "mpc_dae", [x, z, u, w], [ode, alg], ["x", "z", "u", "w"], ["ode", "alg"]
        )
        t = ca.SX.sym("t")
        q_r, qd_r = self.reference.casadi(t, order=1)
        e_q = (x[:n] - q_r) / s.position_scale
        e_v = (x[n : 2 * n] - qd_r) / s.velocity_scale
        cost = ca.Function(
            "mpc_stage",
            [x, z, u, t, w],
            [ca.sumsqr(e_q) + ca.sumsqr(e_v)],
            ["x", "z", "u", "t", "w"],
            ["l"],
        )
        x_min = np.concatenate([self.q_min, np.full(2 * n, -np.inf)])
        x_max = np.concatenate([self.q_max, np.full(2 * n, np.inf)])
        return CollocationOCP(
            dae,
            cost,
            period=s.period,
            horizon=s.horizon,
            degree=s.degree,
            input_rate_weight=np.full(n, 1.0 / s.input_rate_scale**2),
            u_min=-self.u_max,
            u_max=self.u_max,
            x_min=x_min,
            x_max=x_max,
            max_iter=s.max_iter,
            tol=s.tol,
        )

    def _predictor(self) -> ca.Function:
        """``predict(x, u, w) -> (x_next, S)``: one control period of the model with the
        input held (classical RK4, 0.5 ms steps, inside its stability region for this plant,
        :mod:`hedgedyn.simulation.rk4`) and the sensitivity ``S = d(qd, tau)_next / dw``."""
        n = self.n_joints
        x, u, w = ca.SX.sym("x", 3 * n), ca.SX.sym("u", n), ca.SX.sym("w", 2 * n)
        xdot = self.model.rates_function(x, u, w[:n])
        xdot = ca.vertcat(xdot[: 2 * n], xdot[2 * n :] + w[n:])
        f = ca.Function("mpc_rates", [x, u, w], [xdot], {"never_inline": True})
        steps = max(1, math.ceil(self.settings.period / 5e-4 - 1e-9))
        h = self.settings.period / steps
        xm, um, wm = ca.MX.sym("x", 3 * n), ca.MX.sym("u", n), ca.MX.sym("w", 2 * n)
        xs = xm
        for _ in range(steps):
            k1 = f(xs, um, wm)
            k2 = f(xs + 0.5 * h * k1, um, wm)
            k3 = f(xs + 0.5 * h * k2, um, wm)
            k4 = f(xs + h * k3, um, wm)
            xs = xs + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        sens = ca.jacobian(xs[n:], wm)
        return ca.Function(
            "mpc_predict", [xm, um, wm], [xs, sens], ["x", "u", "w"], ["x_next", "S"]
        )

    def _first_guess(
        self, x0: NDArray[np.float64], t0: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """A primal guess for the first solve and the input assumed before it."""
        ocp, n = self.ocp, self.n_joints
        if self._ff is None:
            try:
                _, u_hold = self.model.equilibrium(x0[:n])
            except InputError:  # not holdable there: start from 0 V
                u_hold = np.zeros(n)
            u_hold = np.clip(u_hold, -self.u_max, self.u_max)
            nd = ocp.horizon * ocp.degree
            guess = ocp.initial_guess(
                np.tile(x0, (nd + 1, 1)), np.zeros((nd, n)), np.tile(u_hold, (ocp.horizon, 1))
            )
            return guess, u_hold
        tc = ocp.collocation_times(t0)
        q, qd, qdd = (np.asarray(v, dtype=float) for v in self.reference(tc))
        _, tau, _ = self._ff(tc)
        xs = np.vstack([x0, np.column_stack([q, qd, tau])])
        t_mid = t0 + (np.arange(ocp.horizon) + 0.5) * ocp.period
        u = np.clip(self._ff(t_mid)[0], -self.u_max, self.u_max)
        return ocp.initial_guess(xs, qdd, u), u[0]

    @property
    def plan(self) -> OCPSolution | None:
        """The last solve whose move was used (its planned inputs and states), or None."""
        return self._last

    # ------------------------------------------------------------------ protocol
    def reset(self) -> None:
        """Forget the warm start, the disturbance estimates and the solve records."""
        n = self.n_joints
        self._k = 0
        self._u = np.zeros(n)
        self._last: OCPSolution | None = None
        self._plan_index = 0
        self._w = np.zeros(2 * n)
        self._x_prev: NDArray[np.float64] | None = None
        self._iterations = 0.0
        self.solves = []

    def step(
        self, t: float, r: NDArray[np.float64], y: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """One sample: solve at the start of each control period, else hold the move.

        ``y = (q, qd, tau)`` is the state of the prediction model (the arm's outputs are its
        states); ``r`` is not used (the reference over the horizon comes from
        ``reference``).
        """
        n = self.n_joints
        y = np.asarray(y, dtype=float).ravel()
        if y.size != 3 * n or not np.all(np.isfinite(y)):
            raise InputError(f"{self.name}: expected {3 * n} finite outputs at t = {t!r}")
        if self._k % self._ratio == 0:
            self._solve(float(t), y)
        self._k += 1
        return self._u.copy()

    def _solve(self, t: float, x: NDArray[np.float64]) -> None:
        n, s, ocp = self.n_joints, self.settings, self.ocp
        last = self._last
        x = x.copy()
        if self._x_prev is not None and (s.disturbance_gain > 0 or s.angle_gain < 1):
            x_hat, sens = self._predict(self._x_prev, self._u, self._w)
            x_hat = np.asarray(x_hat, dtype=float).ravel()
            # the angles: the prediction corrected towards the measurement (module docstring)
            x[:n] = x_hat[:n] + s.angle_gain * (x[:n] - x_hat[:n])
            # prediction error of velocities and torques -> constant disturbances
            err = x[n:] - x_hat[n:]
            step, *_ = np.linalg.lstsq(np.asarray(sens, dtype=float), err, rcond=None)
            self._w = self._w + s.disturbance_gain * step
        self._x_prev = x
        if last is None:
            # no input before the run: rate-penalise against the guess's first move (the
            # feedforward or the holding voltage), not against 0 V
            guess, self._u = self._first_guess(x, t)
            sol = ocp.solve(x, t, self._u, self._w, guess=guess)
        else:
            sol = ocp.solve(x, t, self._u, self._w, warm=ocp.shift(last))
        used = sol.status in USABLE_STATUSES and np.all(np.isfinite(sol.u))
        if used:
            self._last, self._plan_index = sol, 0
            move = sol.u[0]
        elif last is not None and self._plan_index + 1 < ocp.horizon:
            # keep to the last usable plan
            self._plan_index += 1
            move = last.u[self._plan_index]
        else:
            move = self._u
        # IPOPT may relax bounds by its bound_relax_factor (1e-8): apply exactly within them
        self._u = np.clip(move, -self.u_max, self.u_max)
        self._iterations = float(sol.iterations)
        self.solves.append(SolveRecord(t, sol.wall_time, sol.iterations, sol.status, bool(used)))

    def logged(self) -> dict[str, NDArray[np.float64]]:
        """``{"disturbance": (2, n)}``: the estimates :math:`w_\\tau` (N m) and :math:`w_r`
        (N m/s), and ``{"iterations": ()}``: IPOPT iterations of the last solve."""
        n = self.n_joints
        return {
            "disturbance": self._w.reshape(2, n).copy(),
            "iterations": np.array(self._iterations),
        }

    def timing(self) -> Mapping[str, float]:
        """Solve-time statistics of the current run against the control period (s).

        Keys ``solves``, ``median``, ``worst``, ``mean``, ``period``, ``real_time_fraction``
        (share of solves that finished within the period), ``failed`` (solves whose move was
        not used) and ``iterations_median``.
        """
        if not self.solves:
            raise InputError(f"{self.name}: no solve recorded yet (run a simulation first)")
        w = np.array([r.wall_time for r in self.solves])
        it = np.array([r.iterations for r in self.solves])
        return {
            "solves": float(w.size),
            "median": float(np.median(w)),
            "worst": float(np.max(w)),
            "mean": float(np.mean(w)),
            "period": self.settings.period,
            "real_time_fraction": float(np.mean(w <= self.settings.period)),
            "failed": float(sum(not r.used for r in self.solves)),
            "iterations_median": float(np.median(it)),
        }

    def __repr__(self) -> str:
        s = self.settings
        return (
            f"NonlinearMPC(name={self.name!r}, period={s.period}, horizon={s.horizon}, "
            f"degree={s.degree}, dt={self.dt})"
        )
