r"""The controller protocol: what a simulation engine needs of a control law.

A controller of hedgedyn is sampled every ``dt`` seconds. At sample :math:`k` it reads

- the time :math:`t_k` (s),
- the reference sample :math:`r_k = (q_{ref}, \dot q_{ref}, \ddot q_{ref})` stacked as one
  vector of length :math:`3n` (rad, rad/s, rad/s^2),
- the measured outputs :math:`y_k = (\theta, \dot\theta, \tau)` of the plant: joint
  angles (rad), velocities (rad/s) and actuator torques (N m), length :math:`3n`, whatever the
  plant's internal state (:attr:`hedgedyn.plant.HydraulicArm.output_function`); a sensor
  model, if any, has replaced the angles :math:`y_{k,1..n}` by their measurement,

and returns the valve voltages :math:`u_k` (V, length :math:`n`), held until the next sample.
A controller keeps its own internal state (integrators, filters, previous samples) and says
what it logs (a PID logs its gains; another law may log nothing, or its feedforward).

It provides its law in one or more *forms*; each engine of :func:`hedgedyn.simulate` uses one:

``step(t, r, y) -> u``
    The sampled step in Python, for the ``"sampled"`` engine (IDAS between samples). Required.
``discrete_law() -> DiscreteLaw``
    The same law as a CasADi Function ``(s, t, r, y, p) -> (u, s_next, log)`` of its explicit
    state ``s``, for the compiled ``"rk4"`` engine. Optional.
``continuous_law() -> ContinuousLaw``
    The controller's continuous-time law ``(x, t, r, y, p) -> (u, x_dot, log)``, whose
    states (integrators, filters) join the plant's DAE in the ``"continuous"`` engine: one
    IDAS call per 1 s segment of the run. Optional. It is the law a Simulink model with continuous
    blocks simulates; the sampled forms are its 1 kHz discrete implementation.

An engine asked to run a controller without the form it needs raises
:class:`~hedgedyn.errors.UnsupportedControllerError` naming the missing form. The easiest way
to write a new controller is to write its :class:`DiscreteLaw` (and, for the continuous
engine, its :class:`ContinuousLaw`; :func:`static_laws` makes both from one memoryless law)
and wrap them in :class:`LawController`, which derives the Python step from the discrete law:
the controller then runs on every engine (``docs/tutorials/custom_controller.rst``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn.errors import InputError, InputTypeError, UnsupportedControllerError

__all__ = [
    "ContinuousLaw",
    "Controller",
    "DiscreteLaw",
    "LawController",
    "reference_vector",
    "static_laws",
]

#: Names of the inputs of a :class:`DiscreteLaw` function, in order.
LAW_INPUTS: tuple[str, ...] = ("s", "t", "r", "y", "p")
#: Names of its outputs, in order.
LAW_OUTPUTS: tuple[str, ...] = ("u", "s_next", "log")


@runtime_checkable
class Controller(Protocol):
    """What every engine of :func:`hedgedyn.simulate` needs of a controller.

    Attributes
    ----------
    name : str
        Label for tables and plots.
    n_joints : int
        Number of outputs (valve voltages).
    dt : float
        Sampling period (s).
    """

    name: str
    n_joints: int
    dt: float

    def reset(self) -> None:
        """Return the controller to its initial state (engines call it before a run)."""

    def step(
        self, t: float, r: NDArray[np.float64], y: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """One sample: the valve voltages (V), shape (n_joints,), at time ``t``.

        ``r`` is the reference sample ``(q_ref, qd_ref, qdd_ref)``, shape (3 n_joints,);
        ``y`` the measured outputs ``(q, qd, tau)``, shape (3 n_joints,).
        """

    def logged(self) -> Mapping[str, NDArray[np.float64]]:
        """What the controller logs at the last sample, by name (empty if nothing)."""


def reference_vector(
    q_ref: ArrayLike, qd_ref: ArrayLike, qdd_ref: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Stack a reference sample as the ``r`` input of :meth:`Controller.step`, shape (3n,).

    ``qdd_ref`` defaults to zeros.
    """
    q = np.asarray(q_ref, dtype=float).ravel()
    qd = np.asarray(qd_ref, dtype=float).ravel()
    qdd = np.zeros_like(q) if qdd_ref is None else np.asarray(qdd_ref, dtype=float).ravel()
    if not (q.shape == qd.shape == qdd.shape):
        raise InputError(
            f"q_ref, qd_ref and qdd_ref must have one shape, got {q.shape}, {qd.shape}, "
            f"{qdd.shape}"
        )
    return np.concatenate([q, qd, qdd])


def _shape(value: object, name: str) -> tuple[int, ...]:
    try:
        shape = tuple(int(s) for s in value)  # type: ignore[union-attr]
    except TypeError:
        raise InputTypeError(
            f"log shape of {name!r} must be a tuple of ints, got {value!r}"
        ) from None
    if any(s < 1 for s in shape):
        raise InputError(f"log shape of {name!r} must have positive sizes, got {shape}")
    return shape


@dataclass(frozen=True)
class DiscreteLaw:
    """A controller's sampled law as one CasADi Function of its explicit state.

    Parameters
    ----------
    function : casadi.Function
        ``law(s, t, r, y, p) -> (u, s_next, log)``: ``s`` the internal state before the
        sample (n_s), ``t`` the time (1), ``r`` the reference sample (3n), ``y`` the measured
        outputs ``(q, qd, tau)`` (3n), ``p`` numeric parameters (n_p, e.g. gains: one compiled
        loop then
        serves any values); ``u`` the voltages (n), ``s_next`` the state after the sample,
        ``log`` the logged values flattened in the order of ``log_shapes`` (row-major).
    s0 : array_like, shape (n_s,)
        The internal state after :meth:`Controller.reset`.
    p : array_like, shape (n_p,)
        The parameter values of this controller.
    log_shapes : mapping of str to tuple of int
        Name and per-sample shape of each logged quantity, e.g. ``{"gains": (3, n)}``.

    Raises
    ------
    hedgedyn.errors.InputError
        If the Function's inputs and outputs do not match ``s0``, ``p`` and ``log_shapes``.
    """

    function: ca.Function
    s0: NDArray[np.float64]
    p: NDArray[np.float64]
    log_shapes: Mapping[str, tuple[int, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        f = self.function
        if not isinstance(f, ca.Function):
            raise InputTypeError(
                f"DiscreteLaw.function must be a casadi.Function, got {type(f).__name__}"
            )
        if f.n_in() != 5 or f.n_out() != 3:
            raise InputError(
                f"DiscreteLaw.function must map {LAW_INPUTS} to {LAW_OUTPUTS}, got "
                f"{f.n_in()} inputs and {f.n_out()} outputs"
            )
        s0 = np.array(self.s0, dtype=float).ravel()
        p = np.array(self.p, dtype=float).ravel()
        if not (np.all(np.isfinite(s0)) and np.all(np.isfinite(p))):
            raise InputError("DiscreteLaw.s0 and DiscreteLaw.p must be finite")
        shapes = {str(k): _shape(v, str(k)) for k, v in dict(self.log_shapes).items()}
        n = f.numel_out(0)
        sizes = {"s": s0.size, "t": 1, "r": 3 * n, "y": 3 * n, "p": p.size}
        for i, name in enumerate(LAW_INPUTS):
            if name in sizes and f.numel_in(i) != sizes[name]:
                raise InputError(
                    f"DiscreteLaw.function input {i} ({name!r}) has {f.numel_in(i)} elements, "
                    f"expected {sizes[name]}"
                )
        if f.numel_out(1) != s0.size:
            raise InputError(
                f"DiscreteLaw.function output 's_next' has {f.numel_out(1)} elements, "
                f"expected len(s0) = {s0.size}"
            )
        n_log = sum(math.prod(s) for s in shapes.values())
        if f.numel_out(2) != n_log:
            raise InputError(
                f"DiscreteLaw.function output 'log' has {f.numel_out(2)} elements, expected "
                f"{n_log} from log_shapes {shapes}"
            )
        s0.setflags(write=False)
        p.setflags(write=False)
        object.__setattr__(self, "s0", s0)
        object.__setattr__(self, "p", p)
        object.__setattr__(self, "log_shapes", shapes)

    @property
    def n_u(self) -> int:
        """Number of outputs."""
        return int(self.function.numel_out(0))

    @property
    def n_r(self) -> int:
        """Length of the reference input."""
        return int(self.function.numel_in(2))

    @property
    def n_y(self) -> int:
        """Length of the measurement input."""
        return int(self.function.numel_in(3))

    def unpack_log(self, log: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """Split logged rows ``(K, n_log)`` into named arrays ``(K, *shape)``."""
        rows = np.atleast_2d(np.asarray(log, dtype=float))
        out, start = {}, 0
        for name, shape in self.log_shapes.items():
            size = math.prod(shape)
            out[name] = rows[:, start : start + size].reshape(rows.shape[0], *shape)
            start += size
        return out


@dataclass(frozen=True)
class ContinuousLaw:
    """A controller's continuous-time law as one CasADi Function of its states.

    Parameters
    ----------
    function : casadi.Function
        ``law(x, t, r, y, p) -> (u, x_dot, log)``: ``x`` the controller's states (n_x, may be
        0), ``t`` the time (1), ``r`` the reference ``(q_ref, qd_ref, qdd_ref)`` (3n), ``y``
        the measured outputs ``(q, qd, tau)`` (3n), ``p`` numeric parameters (n_p); ``u`` the
        valve voltages (n), ``x_dot`` the states' time derivatives, ``log`` the logged values
        flattened in the order of ``log_shapes``.
    x0 : array_like, shape (n_x,)
        The states at the start of a run.
    p : array_like, shape (n_p,)
    log_shapes : mapping of str to tuple of int
    atol : array_like, shape (n_x,), optional
        Absolute tolerances of the states for IDAS (default 1e-8 each); give them in the
        states' units (an angle in rad, a pressure in Pa: one value for all fits neither).

    Raises
    ------
    hedgedyn.errors.InputError
        If the Function's inputs and outputs do not match the other fields.
    """

    function: ca.Function
    x0: NDArray[np.float64]
    p: NDArray[np.float64]
    log_shapes: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    atol: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        # Same checks as a discrete law: x plays the role of s, x_dot of s_next.
        as_discrete = DiscreteLaw(self.function, self.x0, self.p, self.log_shapes)
        atol = (
            np.full(as_discrete.s0.size, 1e-8)
            if self.atol is None
            else np.array(self.atol, dtype=float).ravel()
        )
        if atol.shape != as_discrete.s0.shape or not np.all(np.isfinite(atol) & (atol > 0)):
            raise InputError(
                f"ContinuousLaw.atol must be {as_discrete.s0.size} positive tolerances, got "
                f"{self.atol!r}"
            )
        atol.setflags(write=False)
        object.__setattr__(self, "x0", as_discrete.s0)
        object.__setattr__(self, "p", as_discrete.p)
        object.__setattr__(self, "log_shapes", as_discrete.log_shapes)
        object.__setattr__(self, "atol", atol)

    @property
    def n_u(self) -> int:
        """Number of outputs."""
        return int(self.function.numel_out(0))

    def unpack_log(self, log: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """Split logged rows ``(K, n_log)`` into named arrays ``(K, *shape)``."""
        return DiscreteLaw(self.function, self.x0, self.p, self.log_shapes).unpack_log(log)


def static_laws(
    function: ca.Function,
    p: ArrayLike = (),
    log_shapes: Mapping[str, tuple[int, ...]] | None = None,
) -> tuple[DiscreteLaw, ContinuousLaw]:
    """Both forms of a memoryless law ``u = f(t, r, y, p)`` (no internal state).

    Parameters
    ----------
    function : casadi.Function
        ``f(t, r, y, p) -> (u, log)`` (the ``log`` output may be empty, size 0).
    p : array_like
        Its parameter values.
    log_shapes : mapping, optional
        Layout of ``log``.

    Returns
    -------
    (DiscreteLaw, ContinuousLaw)
        For :class:`LawController` (``law=..., continuous=...``).
    """
    if not isinstance(function, ca.Function) or function.n_in() != 4 or function.n_out() != 2:
        raise InputTypeError(
            "static_laws needs a casadi.Function f(t, r, y, p) -> (u, log) with 4 inputs and "
            "2 outputs"
        )
    s = ca.SX.sym("s", 0)
    t = ca.SX.sym("t")
    r = ca.SX.sym("r", function.sparsity_in(1))
    y = ca.SX.sym("y", function.sparsity_in(2))
    pp = ca.SX.sym("p", function.sparsity_in(3))
    u, log = function(t, r, y, pp)
    name = function.name()
    disc = ca.Function(
        name, [s, t, r, y, pp], [u, s, log], ["s", "t", "r", "y", "p"], ["u", "s_next", "log"]
    )
    cont = ca.Function(
        f"{name}_ct",
        [s, t, r, y, pp],
        [u, s, log],
        ["x", "t", "r", "y", "p"],
        ["u", "x_dot", "log"],
    )
    shapes = dict(log_shapes or {})
    return DiscreteLaw(disc, [], p, shapes), ContinuousLaw(cont, [], p, shapes)


class LawController:
    """A controller made from a :class:`DiscreteLaw`: the Python step evaluates the law.

    Runs on every engine: ``"sampled"`` calls :meth:`step`, ``"rk4"`` compiles
    :meth:`discrete_law` into its loop, ``"continuous"`` puts :meth:`continuous_law` (if
    given) into the plant's DAE.

    Parameters
    ----------
    law : DiscreteLaw
    dt : float
        Sampling period (s).
    name : str
        Label for tables and plots.
    continuous : ContinuousLaw, optional
        The continuous-time form, for the ``"continuous"`` engine.
    """

    def __init__(
        self,
        law: DiscreteLaw,
        *,
        dt: float,
        name: str = "controller",
        continuous: ContinuousLaw | None = None,
    ) -> None:
        if not isinstance(law, DiscreteLaw):
            raise InputTypeError(f"law must be a DiscreteLaw, got {type(law).__name__}")
        if continuous is not None and not isinstance(continuous, ContinuousLaw):
            raise InputTypeError(
                f"continuous must be a ContinuousLaw, got {type(continuous).__name__}"
            )
        if continuous is not None and continuous.n_u != law.n_u:
            raise InputError(
                f"the continuous law has {continuous.n_u} outputs, the discrete law {law.n_u}"
            )
        self._continuous = continuous
        if not (math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a positive sampling period in s, got {dt!r}")
        self._law = law
        self.dt = float(dt)
        self.name = str(name)
        self.n_joints = law.n_u
        self._s = law.s0.copy()
        self._log: dict[str, NDArray[np.float64]] = {}

    def reset(self) -> None:
        """Return the internal state to the law's ``s0``."""
        self._s = self._law.s0.copy()

    def step(
        self, t: float, r: NDArray[np.float64], y: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Evaluate the law at one sample and advance the internal state."""
        law = self._law
        r = np.asarray(r, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        if r.size != law.n_r or y.size != law.n_y:
            raise InputError(
                f"{self.name}: expected r of length {law.n_r} and y of length {law.n_y}, got "
                f"{r.size} and {y.size}"
            )
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(y))):
            raise InputError(f"{self.name}: non-finite reference or measurement at t = {t!r}")
        u, s_next, log = law.function(self._s, float(t), r, y, law.p)
        u = np.asarray(u, dtype=float).ravel()
        if not np.all(np.isfinite(u)):
            raise InputError(f"{self.name}: the law returned non-finite voltages at t = {t!r}")
        self._s = np.asarray(s_next, dtype=float).ravel()
        self._log = {k: v[0] for k, v in law.unpack_log(np.asarray(log).ravel()[None, :]).items()}
        return u

    def logged(self) -> dict[str, NDArray[np.float64]]:
        """The values logged at the last sample."""
        return dict(self._log)

    def discrete_law(self) -> DiscreteLaw:
        """The law itself."""
        return self._law

    def continuous_law(self) -> ContinuousLaw:
        """The continuous-time form given to the constructor.

        Raises
        ------
        hedgedyn.errors.UnsupportedControllerError
            If none was given.
        """
        if self._continuous is None:
            raise UnsupportedControllerError(
                f"controller {self.name!r} has no continuous-time law: pass "
                "LawController(..., continuous=ContinuousLaw(...)) (or build both forms with "
                "hedgedyn.control.static_laws) to run it on engine='continuous'"
            )
        return self._continuous

    def __repr__(self) -> str:
        return f"LawController(name={self.name!r}, n_joints={self.n_joints}, dt={self.dt})"
