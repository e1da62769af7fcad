r"""The coupled hydraulic arm of Eq. (17): one CasADi DAE, integrated by SUNDIALS IDAS.

State and equations (per joint :math:`i = 1..4`, stacked as vectors):

.. math::

   \dot\theta &= \omega \\
   \dot\omega &= \alpha \\
   \dot h &= f_{hyd}(\theta, \omega, h, u) \qquad\text{(the actuators of }
   :mod:`hedgedyn.hydraulic`) \\
   0 &= \bigl(M(\theta) + \operatorname{diag}(m J^2)\bigr)\alpha + C(\theta, \omega)\omega
        + G(\theta) + F(\theta, \omega) + \tau_d - \tau(\theta, h)

with differential states :math:`x = (\theta, \omega, h)`, algebraic states
:math:`z = \alpha = \ddot\theta` (4) and parameters :math:`p = (u, \tau_d)` held over each
sample. The hydraulic states :math:`h` depend on the cylinder model
(``HydraulicArm.default(cylinder_model=...)``):

* ``"load-pressure"`` (default, the paper's Eq. 10 and 16): :math:`h = \tau`, the pressure
  torque :math:`JAP_L` of each actuator; :math:`x` has 12 entries ``(q, qd, tau)``;
* ``"two-chamber"``: :math:`h = (P_1, P_2)`, the chamber pressures of each actuator (Pa, gauge),
  :math:`\tau = J(A_1P_1 - A_2P_2)`; :math:`x` has 16 entries ``(q, qd, p1, p2)``.

Controllers read the measured outputs :math:`y = (\theta, \omega, \tau)` of either layout
(:attr:`HydraulicArm.output_function`). :math:`mJ^2` and
:math:`F = mJ\dot J\omega + B_cJ^2\omega + JF_f(J\omega)` are Eq. (12)'s piston mass, damping
and Stribeck friction reflected to the joint, which Eq. (17) as printed lumps into
:math:`F(\dot\theta)` (see the hydraulics theory page). The rigid-body terms come from the
CasADi twin of the URDF model (:class:`hedgedyn.dynamics.SymbolicDynamics`), checked against
Pinocchio in ``tests/test_dynamics.py``.

Physics checks: :meth:`HydraulicArm.physics_violation` finds, vectorised over a run's states,
the first sample at which a pressure leaves its physical range (:math:`|P_L| \le P_s` for the
load-pressure model, :math:`0 \le P_{1,2} \le P_s` for the chambers) or a cylinder leaves its
stroke; :meth:`HydraulicArm.check_physics` raises :class:`PhysicsLimitError` for it.

Modes: :meth:`HydraulicArm.modes` linearises the coupled plant at rest and returns its natural
frequencies and damping ratios.

Units: rad, rad/s, rad/s^2, N m, Pa, m^3/s, V.
"""

from __future__ import annotations

import hashlib
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._jit import c_compiler, compile_function, map_rows, scratch_dir
from hedgedyn._native import captured_stderr, check_interrupt, idas_diagnostic
from hedgedyn.dynamics import (
    ParametricDynamics,
    RigidBodyModel,
    inertial_parameters,
    kinematic_key,
    with_inertial_parameters,
)
from hedgedyn.errors import InputError, InputTypeError, PhysicsError, SimulationError
from hedgedyn.hydraulic import Actuator, ActuatorSet, CylinderModel
from hedgedyn.hydraulic.valve import ValveModel
from hedgedyn.params import HydraulicParams, load_params, symbolic_params

__all__ = [
    "HydraulicArm",
    "IdasOptions",
    "IdasSampler",
    "Modes",
    "PhysicsLimitError",
    "PhysicsViolation",
    "PlantStructure",
    "check_tolerance_length",
    "plant_structure",
]


@dataclass(frozen=True, slots=True)
class IdasOptions:
    """Tolerances and options of the IDAS integrator (CasADi plugin ``"idas"``).

    The absolute tolerances are per kind of state (one tolerance for all would be too loose for
    angles or too tight for pressures): angles are O(1) rad,
    velocities O(0.1-1) rad/s, torques O(10^2-10^3) N m, chamber pressures O(10^6-10^7) Pa and
    accelerations O(1) rad/s^2.
    """

    reltol: float = 1e-6
    """Relative tolerance (IDAS ``reltol``)."""
    atol_angle: float = 1e-8
    """Absolute tolerance of the joint angles (rad)."""
    atol_velocity: float = 1e-7
    """Absolute tolerance of the joint velocities (rad/s)."""
    atol_torque: float = 1e-4
    """Absolute tolerance of the pressure torques (N m)."""
    atol_acceleration: float = 1e-5
    """Absolute tolerance of the algebraic joint accelerations (rad/s^2). The ``"continuous"``
    engine's default is looser, 1e-3 (:data:`hedgedyn.simulation.continuous.DEFAULT_OPTIONS`,
    where the reason is measured)."""
    atol_pressure: float = 1.0
    r"""Absolute tolerance of the chamber pressures (Pa) of the two-chamber model, 1 Pa on a
    1-16 MPa scale, the torque tolerance's 1e-4 N m times :math:`1/(|J|A) \approx 4000` 1/m^3."""
    max_num_steps: int = 10_000
    """Maximum number of internal steps per sample (IDAS ``max_num_steps``)."""
    max_order: int = 5
    """Maximum BDF order (IDAS ``max_order``)."""
    jit: bool | Literal["auto"] = "auto"
    """Compile the DAE residual and its Jacobian to machine code with the system's C compiler
    (:func:`hedgedyn._jit.compile_function` with ``-O2``, cached on disk; a Ctrl-C while it
    compiles is a ``KeyboardInterrupt``). ``"auto"``: when ``gcc`` or ``cc`` is on the PATH.
    It makes IDAS's Jacobian evaluations about 10x cheaper; results are the same to
    rounding."""

    def __post_init__(self) -> None:
        for name in (
            "reltol",
            "atol_angle",
            "atol_velocity",
            "atol_torque",
            "atol_acceleration",
            "atol_pressure",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"IdasOptions.{name} must be positive, got {v!r}")
        if int(self.max_num_steps) <= 0:
            raise InputError(f"max_num_steps must be positive, got {self.max_num_steps!r}")
        if not 1 <= int(self.max_order) <= 5:
            raise InputError(f"max_order must be in 1..5 (BDF), got {self.max_order!r}")
        if self.jit not in (True, False, "auto"):
            raise InputError(f"jit must be True, False or 'auto', got {self.jit!r}")

    @property
    def use_jit(self) -> bool:
        """Whether :attr:`jit` resolves to compiling on this machine."""
        if self.jit == "auto":
            return c_compiler() is not None
        return bool(self.jit)

    def casadi_options(self, n: int, *, chamber_pressures: bool = False) -> dict[str, Any]:
        """The ``casadi.integrator`` options for ``n`` joints.

        ``chamber_pressures``: the hydraulic states are ``(P_1, P_2)`` (``2n``, Pa) instead of
        the pressure torques (``n``, N m).
        """
        hydraulic = (
            np.full(2 * n, self.atol_pressure)
            if chamber_pressures
            else np.full(n, self.atol_torque)
        )
        abstol = np.concatenate(
            [
                np.full(n, self.atol_angle),
                np.full(n, self.atol_velocity),
                hydraulic,
                np.full(n, self.atol_acceleration),
            ]
        )
        opts: dict[str, Any] = {
            "reltol": float(self.reltol),
            "abstolv": abstol.tolist(),
            "max_num_steps": int(self.max_num_steps),
            "max_order": float(self.max_order),
            "calc_ic": True,
            "disable_internal_warnings": True,
            "show_eval_warnings": False,
        }
        if self.use_jit:
            opts.update(
                {
                    "jit": True,
                    "compiler": "shell",
                    # Built inside hedgedyn._jit.scratch_dir(): CasADi writes the generated
                    # sources to the working directory.
                    "jit_name": "hedgedyn_arm",
                    "jit_cleanup": True,
                    "jit_options": {
                        "compiler": c_compiler(),
                        "flags": ["-O2"],
                    },
                }
            )
        return opts


#: Flags of the compiled DAE of :func:`idas_integrator`: those CasADi's ``shell`` JIT compiler
#: used (``-O2``; no fast-math, so the residual's arithmetic is IEEE's).
IDAS_JIT_FLAGS: tuple[str, ...] = ("-O2", "-fPIC", "-shared")

_SHELL_OPTIONS = ("jit", "compiler", "jit_name", "jit_cleanup", "jit_options")


def idas_integrator(
    name: str, dae: dict[str, Any], tout: float | list[float], opts: dict[str, Any]
) -> ca.Function:
    """``casadi.integrator(name, "idas", dae, 0, tout, opts)``, its DAE compiled if asked.

    When ``opts`` asks for CasADi's ``shell`` JIT (:meth:`IdasOptions.casadi_options`), the
    DAE residual and its Jacobian are generated to C and compiled by
    :func:`hedgedyn._jit.compile_function` instead (the same ``-O2`` flags,
    :data:`IDAS_JIT_FLAGS`), and IDAS calls that library. Unlike the ``shell`` compiler, which
    runs the C compiler through ``system(3)`` -- the calling process ignores SIGINT meanwhile,
    so a Ctrl-C kills the compiler and CasADi reports a compilation failure -- this is
    interruptible (a :class:`KeyboardInterrupt`), and the library is cached on disk: a second
    process does not compile it again. A DAE that is not SX (e.g. one calling Python) is
    integrated uncompiled.
    """
    opts = dict(opts)
    jit = bool(opts.get("jit", False))
    for key in _SHELL_OPTIONS:
        opts.pop(key, None)
    S = type(dae["x"])
    if jit and S is ca.SX and c_compiler() is not None:
        t = dae.get("t", S.sym("t"))
        empty = S(0, 1)
        oracle = ca.Function(
            f"{name}_dae",
            [t, dae["x"], dae.get("z", empty), dae.get("p", empty), dae.get("u", empty)],
            [dae["ode"], dae.get("alg", empty), empty, empty],
            ["t", "x", "z", "p", "u"],
            ["ode", "alg", "quad", "zero"],
        )
        fn: Any = compile_function(oracle, flags=IDAS_JIT_FLAGS, with_jacobian=True)
    else:
        fn = dae
    with scratch_dir():
        return ca.integrator(name, "idas", fn, 0.0, tout, opts)


def check_tolerance_length(abstolv: Any, n: int, what: str) -> None:
    """Raise :class:`~hedgedyn.errors.InputError` unless ``abstolv`` has ``n`` positive
    finite entries (one per differential and algebraic state of ``what``).

    SUNDIALS' own examples check every tolerance vector against the problem size; CasADi
    passes a short vector to IDAS unchecked, which then reads memory past its end.
    """
    tol = np.asarray(abstolv, dtype=float).ravel()
    if tol.size != n:
        raise InputError(
            f"IDAS absolute-tolerance vector of {what} has {tol.size} entries, but the DAE has "
            f"{n} states (differential and algebraic)"
        )
    if not np.all(np.isfinite(tol) & (tol > 0)):
        raise InputError(f"IDAS absolute tolerances of {what} must be positive, got {tol}")


class PhysicsLimitError(PhysicsError):
    """A run left the model's physical domain: a pressure beyond its range or a cylinder
    beyond its stroke (a :class:`~hedgedyn.errors.PhysicsError`, hence a
    :class:`~hedgedyn.errors.SimulationError`).

    Parameters
    ----------
    message : str
        What left which range.
    time : float
        Simulated time (s) of the first sample outside the range.
    joint : int
        Joint number, 1-based.
    quantity : str
        ``"p_load"``, ``"p1"``, ``"p2"`` (Pa) or ``"angle"`` (rad).
    value, limit : float
        The value and the limit it crossed (Pa or rad).
    """

    def __init__(
        self,
        message: str,
        time: float,
        *,
        joint: int = 0,
        quantity: str = "",
        value: float = math.nan,
        limit: float = math.nan,
    ) -> None:
        super().__init__(message, time)
        self.joint = int(joint)
        self.quantity = str(quantity)
        self.value = float(value)
        self.limit = float(limit)

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle with the attributes (process-pool sweeps send errors between processes)."""
        return (
            _physics_limit_error,
            (self.solver_message, self.time, self.joint, self.quantity, self.value, self.limit),
        )


def _physics_limit_error(
    message: str, time: float, joint: int, quantity: str, value: float, limit: float
) -> PhysicsLimitError:
    return PhysicsLimitError(
        message, time, joint=joint, quantity=quantity, value=value, limit=limit
    )


#: Descriptions of the checked quantities, for messages.
_QUANTITY_TEXT = {
    "p_load": "load pressure P_L",
    "p1": "chamber pressure P_1",
    "p2": "chamber pressure P_2",
    "angle": "angle",
}


@dataclass(frozen=True, slots=True)
class PhysicsViolation:
    """The first sample of a run outside the model's physical domain
    (:meth:`HydraulicArm.physics_violation`)."""

    index: int
    """Row of the states (sample number)."""
    time: float
    """Its time (s)."""
    joint: int
    """Joint number, 1-based."""
    quantity: str
    """``"p_load"``, ``"p1"``, ``"p2"`` (Pa) or ``"angle"`` (rad)."""
    value: float
    """The offending value (Pa or rad)."""
    limit: float
    """The limit it crossed (Pa or rad)."""
    bounds: tuple[float, float]
    """The allowed range ``(low, high)``."""

    @property
    def message(self) -> str:
        """The violation in words, with joint, value, limit and (through the error) time."""
        lo, hi = self.bounds
        if self.quantity == "angle":
            return (
                f"joint {self.joint} at {self.value:.6g} rad is outside its cylinder's stroke "
                f"[{lo:.6g}, {hi:.6g}] rad (end stop; the model does not cover it)"
            )
        side = "above" if self.value > hi else "below"
        return (
            f"joint {self.joint}: {_QUANTITY_TEXT[self.quantity]} = {self.value / 1e6:.4g} MPa "
            f"is {side} its physical limit {self.limit / 1e6:.4g} MPa (range "
            f"[{lo / 1e6:.4g}, {hi / 1e6:.4g}] MPa; the supply pressure bounds every pressure a "
            "valve can make)"
        )

    def error(self) -> PhysicsLimitError:
        """The :class:`PhysicsLimitError` to raise for this violation."""
        return PhysicsLimitError(
            self.message,
            self.time,
            joint=self.joint,
            quantity=self.quantity,
            value=self.value,
            limit=self.limit,
        )


@dataclass(frozen=True, slots=True)
class Modes:
    r"""Modes of the plant linearised at rest (:meth:`HydraulicArm.modes`), sorted by
    frequency.

    A complex pair :math:`\lambda = -\zeta\omega_n \pm i\omega_n\sqrt{1 - \zeta^2}` is one
    mode of natural frequency :math:`\omega_n = |\lambda|` and damping ratio
    :math:`\zeta = -\operatorname{Re}\lambda/|\lambda|`; a real eigenvalue is a first-order
    mode with :math:`|\lambda|` and :math:`\zeta = 1` (decaying), -1 (growing) or NaN (zero).
    """

    frequency: NDArray[np.float64]
    r"""Natural frequencies :math:`|\lambda|/2\pi` (Hz), ascending."""
    damping: NDArray[np.float64]
    """Damping ratios (1), same order."""
    oscillatory: NDArray[np.bool_]
    """True for a complex pair, same order."""
    eigenvalues: NDArray[np.complex128]
    """Every eigenvalue of the state matrix (1/s), by ascending modulus."""
    x: NDArray[np.float64] = field(repr=False)
    """The equilibrium state linearised about."""
    u: NDArray[np.float64] = field(repr=False)
    """The holding voltages there (V)."""


#: Statistics of IDAS that are summed over the samples of a run.
_SUMMED_STATS = (
    "nsteps",
    "nfevals",
    "nlinsetups",
    "netfails",
    "nniters",
    "nncfails",
    "n_call_daeF",
    "n_call_jacF",
)


class IdasSampler:
    """Integrates the arm over one sample with the input held (used by ``simulate``).

    Parameters
    ----------
    arm : HydraulicArm
    dt : float
        Sampling period (s).
    options : IdasOptions
    """

    __slots__ = ("_F", "_arm", "_calls", "_stats", "_theta", "_z", "dt")

    def __init__(self, arm: HydraulicArm, dt: float, options: IdasOptions) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a positive sampling period in s, got {dt!r}")
        self.dt = float(dt)
        self._arm = arm
        self._F = arm.integrator(dt, options=options, parametric=True)
        self._theta = arm.parameter_vector
        self._z: NDArray[np.float64] | None = None
        self._stats = dict.fromkeys(_SUMMED_STATS, 0)
        self._calls = 0

    def __call__(
        self,
        t: float,
        x: NDArray[np.float64],
        u: NDArray[np.float64],
        tau_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Return the state at ``t + dt`` from ``x`` at ``t``, with ``u`` and ``tau_d`` held.

        Raises
        ------
        SimulationError
            If IDAS fails, with the time of the sample and IDAS's message; or if the result is
            not finite.
        """
        n = self._arm.n_joints
        self._arm.check_stroke(x[:n], t)
        z0 = self._z if self._z is not None else np.zeros(n)
        p = np.concatenate([u, tau_d, self._theta])
        try:
            with captured_stderr() as err:
                out = self._F(x0=x, z0=z0, p=p)
        except RuntimeError as exc:
            check_interrupt()  # a Ctrl-C inside IDAS's residual: not a failure of the run
            reached, said = idas_diagnostic(err.text)
            message = _idas_message(exc)
            if said:
                message = f"IDAS: {said} ({message})"
            # where IDAS stopped inside the sample (its diagnostics name it), else its start
            t_fail = t + reached if reached is not None and 0 <= reached <= self.dt else t
            raise SimulationError(message, t_fail) from exc
        # IDAS may recover from the residual failure a Ctrl-C caused and succeed: the
        # interrupt is raised here, not at the end of the run
        check_interrupt()
        if err.text:
            sys.stderr.write(err.text)  # a successful call's diagnostics are not ours to drop
        xf = np.asarray(out["xf"], dtype=float).ravel()
        if not np.all(np.isfinite(xf)):
            raise SimulationError("IDAS returned a non-finite state", t)
        self._arm.check_stroke(xf[:n], t + self.dt)
        self._z = np.asarray(out["zf"], dtype=float).ravel()
        st = self._F.stats()
        for key in _SUMMED_STATS:
            self._stats[key] += int(st.get(key, 0))
        self._calls += 1
        return xf

    def stats(self) -> dict[str, Any]:
        """IDAS statistics summed over the samples, plus the solver class and sample count.

        ``solver`` is CasADi's class name of the integrator (``"IdasInterface"`` for IDAS).
        """
        return {"solver": self._F.class_name(), "samples": self._calls, **self._stats}


def _idas_message(exc: BaseException) -> str:
    text = str(exc).strip()
    for line in reversed(text.splitlines()):
        if "IDA" in line or "idas" in line.lower():
            # CasADi's source location (".../idas_interface.cpp:620: ") is not the user's
            line = line.strip().rsplit(".cpp:", 1)[-1]
            return line.split(": ", 1)[-1].strip() if line[:1].isdigit() else line
    return text.splitlines()[-1] if text else type(exc).__name__


class PlantStructure:
    """What every arm of one structure shares: its DAE and functions with the parameters as
    an input, and the engines' compiled loops (STYLE lesson 13: build once, solve for many).

    A structure is the rigid body's kinematic tree (joint types, axes, placements), the
    actuators' kinds and models (cylinder model, valve model, saturation, piston dynamics,
    orientation) and the parameter names; the parameter vector :math:`\theta` (SI units,
    :attr:`HydraulicArm.parameter_names`) is an input of every Function here. Arms of equal
    structure get the same object (:func:`plant_structure`), so a perturbed plant, a sweep row
    or a gradient reuses everything compiled for the first.

    Every Function takes ``theta`` as its last input: ``dae_function(x, z, p, theta) -> (ode,
    alg)`` with ``p = (u, tau_d)``, ``acc(x, p, theta)``, ``rates(x, u, tau_d, theta)``,
    ``outputs(x, theta)``, ``tau(x, theta)``, ``pressures(x, theta)``, ``signals(x, u,
    theta)``. A non-parametric structure (a rigid body that is not the symbolic twin, e.g.
    Pinocchio in the loop) belongs to one arm and has an empty ``theta``.
    """

    def __init__(self, arm: HydraulicArm, key: tuple[Any, ...], parametric: bool) -> None:
        n = arm.n_joints
        self.key = key
        self.parametric = parametric
        self.symbol_type = arm.symbol_type
        acts_num = arm.actuators
        k = acts_num.n_hydraulic_states
        self.n_hydraulic_states = k
        self.cylinder_model = acts_num.cylinder_model
        if parametric:
            hp = arm.hydraulic_params
            hyd_names = tuple(hp.names())
            dyn = _parametric_dynamics(arm.rigid_body)
            rb_names = dyn.names
        else:
            hyd_names, rb_names = (), ()
        self.hydraulic_names = hyd_names
        self.inertial_names = rb_names
        self.parameter_names: tuple[str, ...] = hyd_names + rb_names
        nh, nr = len(hyd_names), len(rb_names)
        th_sx = ca.SX.sym("theta", nh + nr)
        if parametric:
            sym = symbolic_params(hp, dict(zip(hyd_names, ca.vertsplit(th_sx[:nh]), strict=True)))
            a0 = acts_num.actuators[0]
            acts = ActuatorSet.from_params(
                sym,
                valve_model=a0.valve.model,
                saturation=a0.valve.saturation,
                piston_dynamics=a0.piston_dynamics,
                cylinder_model=acts_num.cylinder_model,
                orientations=[a.orientation for a in acts_num.actuators],
            )
            pi = th_sx[nh:]

            def mass_matrix(q: Any) -> Any:
                return dyn.mass_matrix(q, pi)

            def bias(q: Any, w: Any) -> Any:
                return dyn.bias(q, w, pi)

        else:
            acts = acts_num
            twin = arm.rigid_body.symbolic
            mass_matrix, bias = twin.mass_matrix, twin.bias
        self.actuators = acts
        # ---- the DAE (symbol type of the arm: SX, or MX for a rigid body that calls Python)
        S = self.symbol_type
        nhs = k * n
        q, w, h = S.sym("q", n), S.sym("qd", n), S.sym("tau" if k == 1 else "p", nhs)
        a = S.sym("qdd", n)
        u, tau_d = S.sym("u", n), S.sym("tau_d", n)
        theta = th_sx if S is ca.SX else S.sym("theta", nh + nr)
        x = ca.vertcat(q, w, h)
        p = ca.vertcat(u, tau_d)
        # the SX pieces as Functions of theta, called on the DAE's symbols (inlined for SX)
        xs_, us_, ds_, fs_ = (
            ca.SX.sym("x", (2 + k) * n),
            ca.SX.sym("u", n),
            ca.SX.sym("tau_d", n),
            ca.SX.sym("friction", n),
        )
        qs, ws, hs = xs_[:n], xs_[n : 2 * n], xs_[2 * n :]
        h_dot_s, refl_s, loss_s = acts.function(qs, ws, hs, us_)
        hyd_fn = ca.Function("hydraulics", [xs_, us_, th_sx], [h_dot_s, refl_s, loss_s])
        #: ``hydraulics(x, u, theta) -> (h_dot, reflected_inertia, loss_torque)``
        self.hydraulics = hyd_fn
        h_dot, refl, loss = hyd_fn(x, u, theta)
        if parametric:
            rigid = dyn.inverse_dynamics(q, w, a, theta[nh:])
        else:
            rigid = arm.rigid_inverse_dynamics(q, w, a)
        taus = acts.torque_function(qs, hs)
        tau_fn = ca.Function("tau", [xs_, th_sx], [taus], ["x", "theta"], ["tau"])
        alg = rigid + refl * a + loss + tau_d - tau_fn(x, theta)
        ode = ca.vertcat(w, a, h_dot)
        self.dae = {"x": x, "z": a, "p": p, "theta": theta, "ode": ode, "alg": alg}
        self.dae_function = ca.Function(
            "dae", [x, a, p, theta], [ode, alg], ["x", "z", "p", "theta"], ["ode", "alg"]
        )
        self.tau = tau_fn
        # ---- explicit forms (SX; the symbolic twin even when the DAE calls Pinocchio)
        fric_s = acts.friction_function(qs, ws)
        m_tot = mass_matrix(qs) + ca.diag(refl_s)
        rhs = taus - bias(qs, ws) - ds_
        acc = ca.solve(m_tot, rhs - loss_s)
        acc_frozen = ca.solve(m_tot, rhs - (loss_s - fric_s) - fs_)
        ps_ = ca.vertcat(us_, ds_)
        self.acc = ca.Function("qdd", [xs_, ps_, th_sx], [acc], ["x", "p", "theta"], ["qdd"])
        xdot = ca.vertcat(ws, acc, h_dot_s)
        xdot_frozen = ca.vertcat(ws, acc_frozen, h_dot_s)
        self.rates = ca.Function(
            "rates",
            [xs_, us_, ds_, th_sx],
            [ca.cse(xdot)],
            ["x", "u", "tau_d", "theta"],
            ["xdot"],
        )
        self._linear = {
            True: (xs_, us_, ds_, fs_, th_sx, xdot),
            False: (xs_, us_, ds_, fs_, th_sx, xdot_frozen),
        }
        self._linearisations: dict[bool, ca.Function] = {}
        pres = _pressure_exprs(acts, qs, hs)
        self.pressures = ca.Function("pressures", [xs_, th_sx], [pres], ["x", "theta"], ["p"])
        if k == 1:
            p_load = pres
            y = xs_[: 3 * n]
        else:
            ja = ca.vertcat(
                *(
                    act.functions["jacobian"](qs[i]) * act.effective_area
                    for i, act in enumerate(acts.actuators)
                )
            )
            p_load = taus / ja
            y = ca.vertcat(xs_[: 2 * n], taus)
        self.signals = ca.Function(
            "signals",
            [xs_, us_, th_sx],
            [taus, p_load, pres, acts.flow_function(qs, hs, us_)],
            ["x", "u", "theta"],
            ["tau", "p_load", "pressures", "flows"],
        )
        self.outputs = ca.Function("outputs", [xs_, th_sx], [y], ["x", "theta"], ["y"])
        #: The engines' compiled loops of this structure, by their own keys.
        self.loops: dict[Any, Any] = {}
        self._integrators: dict[tuple[float, IdasOptions], ca.Function] = {}

    @property
    def n_parameters(self) -> int:
        """Length of the parameter vector."""
        return len(self.parameter_names)

    def values_of(self, arm: HydraulicArm) -> NDArray[np.float64]:
        """The parameter vector of ``arm`` (an arm of this structure)."""
        if not self.parametric:
            return np.zeros(0)
        hp = arm.hydraulic_params
        hyd = [hp.value(name) for name in self.hydraulic_names]
        _, rb = inertial_parameters(arm.rigid_body.pinocchio_model)
        return np.concatenate([np.asarray(hyd, dtype=float), rb])

    def linearisation(self, friction: bool) -> ca.Function:
        """``linearisation(x, u, tau_d, friction, theta) -> (A, B)`` of the explicit rates;
        with ``friction=False`` the friction torque is the input ``friction`` (held)."""
        if friction not in self._linearisations:
            xs, us, ds, fs, th, xdot = self._linear[friction]
            self._linearisations[friction] = ca.Function(
                "linearisation",
                [xs, us, ds, fs, th],
                [ca.jacobian(xdot, xs), ca.jacobian(xdot, us)],
                ["x", "u", "tau_d", "friction", "theta"],
                ["A", "B"],
            )
        return self._linearisations[friction]

    def integrator(self, dt: float, options: IdasOptions, opts: dict[str, Any]) -> ca.Function:
        """An IDAS integrator over ``dt`` with ``p = (u, tau_d, theta)`` (cached)."""
        key = (float(dt), options)
        if key not in self._integrators:
            dae = {
                "x": self.dae["x"],
                "z": self.dae["z"],
                "p": ca.vertcat(self.dae["p"], self.dae["theta"]),
                "ode": self.dae["ode"],
                "alg": self.dae["alg"],
            }
            self._integrators[key] = idas_integrator("arm", dae, float(dt), opts)
        return self._integrators[key]

    def describe(self) -> str:
        """The structure in words (for messages)."""
        return f"{self.cylinder_model} arm, {len(self.parameter_names)} parameters"


#: Structures by key (:func:`plant_structure`); parametric ones are shared by every arm.
_STRUCTURES: dict[tuple[Any, ...], PlantStructure] = {}


def _pressure_exprs(acts: ActuatorSet, q: Any, h: Any) -> Any:
    """Load pressures (n) or chamber pressures (2n) of the hydraulic states (SX)."""
    if acts.n_hydraulic_states == 2:
        return h
    return ca.vertcat(
        *(a.functions["load_pressure"](q[i], h[i]) for i, a in enumerate(acts.actuators))
    )


_DYNAMICS: dict[tuple[Any, ...], ParametricDynamics] = {}


def _parametric_dynamics(rigid_body: RigidBodyModel) -> ParametricDynamics:
    model = rigid_body.pinocchio_model
    key = kinematic_key(model)
    if key not in _DYNAMICS:
        _DYNAMICS[key] = ParametricDynamics.from_model(model)
    return _DYNAMICS[key]


def plant_structure(arm: HydraulicArm) -> PlantStructure:
    """The :class:`PlantStructure` of ``arm``: the one already built for its structure, or a
    new one (then kept for every later arm of that structure).

    An arm is parametric when its rigid-body term is the symbolic twin
    (:meth:`HydraulicArm.rigid_inverse_dynamics` not overridden, SX symbols) and all its
    actuators share one supply; otherwise its structure is its own (keyed by the arm).
    """
    acts = arm.actuators.actuators
    parametric = (
        type(arm).rigid_inverse_dynamics is HydraulicArm.rigid_inverse_dynamics
        and arm.symbol_type is ca.SX
        and all(a.supply == acts[0].supply for a in acts)
    )
    if not parametric:
        return PlantStructure(arm, ("own", id(arm)), False)
    parts: list[Any] = [type(arm).__qualname__, kinematic_key(arm.rigid_body.pinocchio_model)]
    for a in acts:
        width = a.valve.saturation_width
        default_width = abs(width - 0.01 * a.valve.params.rated_voltage) <= 1e-15 * width
        parts.append(
            (
                a.kind,
                a.valve.model,
                a.valve.saturation,
                # the default corner width is 1 % of the rated voltage (a parameter); another
                # is a constant of the structure
                "1% of rated" if default_width else float(width),
                a.piston_dynamics,
                a.cylinder_model,
                a.orientation,
            )
        )
    key = tuple(parts)
    hit = _STRUCTURES.get(key)
    if hit is None:
        hit = _STRUCTURES[key] = PlantStructure(arm, key, True)
    return hit


def _check_params(params: object) -> None:
    if params is not None and not isinstance(params, HydraulicParams):
        raise InputTypeError(
            f"params must be a HydraulicParams (e.g. hedgedyn.params.load_params(path) for a "
            f"TOML file) or None for the shipped defaults, got {params!r} "
            f"({type(params).__name__})"
        )


class HydraulicArm:
    """The 4-DOF hydraulic arm of the seed paper: rigid body (URDF) + valve-controlled actuators.

    Parameters
    ----------
    rigid_body : RigidBodyModel
        Rigid-body model of the arm (Pinocchio, with its CasADi twin).
    actuators : ActuatorSet
        One actuator per joint (all load-pressure or all two-chamber).
    params : HydraulicParams, optional
        The parameters the actuators were built from (kept for reports).

    Notes
    -----
    The DAE is built once, in the constructor, as SX expressions and the named Function
    ``dae(x, z, p) -> (ode, alg)``; integrators are made by :meth:`integrator`. The state is
    ``x = (q, qd, tau)`` (``3n``) for the load-pressure model and ``x = (q, qd, p1, p2)``
    (``4n``) for the two-chamber model; :meth:`unpack` names its parts.
    """

    n_joints: int
    n_states: int

    def __init__(
        self,
        rigid_body: RigidBodyModel,
        actuators: ActuatorSet,
        *,
        params: HydraulicParams | None = None,
    ) -> None:
        if not isinstance(rigid_body, RigidBodyModel):
            raise InputTypeError(
                f"rigid_body must be a RigidBodyModel, got {type(rigid_body).__name__}"
            )
        if not isinstance(actuators, ActuatorSet):
            raise InputTypeError(
                f"actuators must be an ActuatorSet, got {type(actuators).__name__}"
            )
        n = rigid_body.nq
        if len(actuators) != n:
            raise InputError(f"the arm has {n} joints but {len(actuators)} actuators were given")
        _check_params(params)
        self.rigid_body = rigid_body
        self.actuators = actuators
        self.params = params
        self.n_joints = n
        self.n_states = (2 + actuators.n_hydraulic_states) * n
        self._integrators: dict[tuple[float, IdasOptions], ca.Function] = {}
        self._stroke = self.stroke_limits
        self._rates_fn: ca.Function | None = None
        self._out_fn: ca.Function | None = None
        self._build()

    @classmethod
    def default(
        cls,
        *,
        params: HydraulicParams | None = None,
        cylinder_model: CylinderModel = "load-pressure",
        valve_model: ValveModel | None = None,
        piston_dynamics: bool = True,
        saturation: Literal["hard", "smooth"] = "hard",
        urdf: str | None = None,
    ) -> HydraulicArm:
        """The paper's arm (packaged URDF) with the default hydraulic parameters.

        Parameters
        ----------
        params : HydraulicParams, optional
            Hydraulic parameters; the shipped defaults (:func:`hedgedyn.params.load_params`)
            if omitted.
        cylinder_model : {"load-pressure", "two-chamber"}
            The paper's load-pressure model, Eq. (10)/(16) (default), or chamber pressures
            :math:`P_1, P_2` as states with position-dependent volumes
            (:doc:`/theory/hydraulics`).
        valve_model : {"linear", "orifice"}, optional
            Eq. (9) or the four-edge orifice flow; by default ``"linear"`` for the
            load-pressure model and ``"orifice"`` (the only choice) for the two-chamber model.
        piston_dynamics : bool
            Include Eq. (12)'s piston mass, damping and friction (default True).
        saturation : {"hard", "smooth"}
            Valve voltage limit.
        urdf : str, optional
            Another URDF of a 4-joint arm.

        Raises
        ------
        hedgedyn.errors.InputTypeError
            If ``params`` is not a :class:`~hedgedyn.params.HydraulicParams` (e.g. a file
            name: load it with :func:`hedgedyn.params.load_params`).
        """
        _check_params(params)
        hp = load_params() if params is None else params
        if valve_model is None:
            valve_model = "orifice" if cylinder_model == "two-chamber" else "linear"
        acts = ActuatorSet.from_params(
            hp,
            valve_model=valve_model,
            saturation=saturation,
            piston_dynamics=piston_dynamics,
            cylinder_model=cylinder_model,
        )
        return cls(RigidBodyModel.from_urdf(urdf), acts, params=hp)

    # ------------------------------------------------------------------ the DAE
    #: Symbol class of the DAE: SX for the fully symbolic arm; a subclass whose rigid-body
    #: term is a CasADi Callback (e.g. Pinocchio in the loop) needs MX.
    symbol_type: type = ca.SX

    @property
    def cylinder_model(self) -> CylinderModel:
        """``"load-pressure"`` or ``"two-chamber"`` (the actuators' chamber model)."""
        return self.actuators.cylinder_model

    @property
    def state_names(self) -> list[str]:
        """Names of the state entries, e.g. ``["q1", ..., "qd4", "tau1", ...]`` or
        ``[..., "p1_1", ..., "p2_4"]`` (``p1_j``: chamber 1 of joint j)."""
        n = self.n_joints
        names = [f"q{j + 1}" for j in range(n)] + [f"qd{j + 1}" for j in range(n)]
        if self.actuators.n_hydraulic_states == 1:
            return names + [f"tau{j + 1}" for j in range(n)]
        return names + [f"p1_{j + 1}" for j in range(n)] + [f"p2_{j + 1}" for j in range(n)]

    def rigid_inverse_dynamics(self, q: Any, qd: Any, qdd: Any) -> Any:
        r"""Rigid-body torques :math:`M(q)\ddot q + C(q, \dot q)\dot q + G(q)` as a CasADi
        expression of the symbols ``q, qd, qdd``; the CasADi twin by default. Subclasses
        override it to put another implementation (e.g. Pinocchio) in the DAE."""
        return self.rigid_body.symbolic.inverse_dynamics(q, qd, qdd)

    def _build(self) -> None:
        self.structure = plant_structure(self)
        self._theta = self.structure.values_of(self)

    @property
    def parametric(self) -> bool:
        """Whether this arm's parameters are inputs of its compiled functions, shared by every
        arm of the same :class:`PlantStructure` (the attribute ``structure``); false for a
        variant whose rigid body is not the symbolic twin (e.g. Pinocchio in the loop), which
        compiles its own."""
        return self.structure.parametric

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Dotted names of the plant parameters that are inputs of the compiled loops: every
        numeric :class:`~hedgedyn.params.HydraulicParams` field
        (:meth:`~hedgedyn.params.HydraulicParams.names`) and the links' inertial parameters
        (:func:`hedgedyn.dynamics.inertial_parameters`: ``"link2.mass"``, ``"link2.com_x"``,
        ``"link2.ixx"``, ...). Empty for a non-parametric arm."""
        return self.structure.parameter_names

    @property
    def parameter_vector(self) -> NDArray[np.float64]:
        """The values of :attr:`parameter_names` (SI units), a copy."""
        return self._theta.copy()

    def parameter_values(self) -> dict[str, float]:
        """:attr:`parameter_names` with their values."""
        return dict(zip(self.parameter_names, self._theta.tolist(), strict=True))

    @property
    def fingerprint(self) -> str:
        """A hash of the plant: its structure and its parameter values (SHA-256, 20 hex
        digits). Equal fingerprints, equal dynamics; for caches keyed by plant."""
        digest = hashlib.sha256(repr(self.structure.key).encode())
        digest.update(np.ascontiguousarray(self._theta).tobytes())
        if not self.structure.parametric:
            digest.update(self.structure.dae_function.serialize().encode())
        return digest.hexdigest()[:20]

    def with_parameters(
        self, changes: Mapping[str, float], *, outside_range: Literal["error", "warn"] = "error"
    ) -> HydraulicArm:
        """A validated arm of the same structure with the parameters ``changes`` replaced.

        Names are those of :attr:`parameter_names`: hydraulic ones go through
        :meth:`HydraulicParams.with_values` (the same rule as a parameter file: the field's
        own check, then its declared range), inertial ones through
        :func:`hedgedyn.dynamics.with_inertial_parameters`. The new arm shares this one's
        compiled functions and engines' loops (nothing is generated or compiled again).

        Parameters
        ----------
        changes : mapping of str to float
            New values by name (:attr:`parameter_names`).
        outside_range : {"error", "warn"}
            A hydraulic value outside its declared range (:attr:`hydraulic_params`'
            ``ranges``): refused (default), or accepted with a
            :class:`~hedgedyn.errors.HedgedynWarning`, as in
            :meth:`~hedgedyn.params.HydraulicParams.with_values`.

        Raises
        ------
        hedgedyn.errors.InputError
            On an unknown name, an invalid value or a value outside its declared range
            (naming it), or for a non-parametric arm.
        """
        if not isinstance(changes, Mapping):
            raise InputTypeError(
                f"changes must be a mapping of parameter names to values, got "
                f"{type(changes).__name__}"
            )
        if not self.structure.parametric:
            raise InputError(
                f"{type(self).__name__} is not parametric (its rigid body is not the symbolic "
                "twin): build a new arm from changed parameters instead"
            )
        inertial = set(self.structure.inertial_names)
        hyd = {k: v for k, v in changes.items() if k not in inertial}
        rig = {k: v for k, v in changes.items() if k in inertial}
        hp = (
            self.hydraulic_params.with_values(hyd, outside_range=outside_range)
            if hyd
            else self.hydraulic_params
        )
        rb = self.rigid_body
        if rig:
            rb = RigidBodyModel(
                with_inertial_parameters(rb.pinocchio_model, rig),
                source=f"{rb!r} with changed inertias",
            )
        acts = self.actuators
        if hyd:
            a0 = self.actuators.actuators[0]
            acts = ActuatorSet.from_params(
                hp,
                valve_model=a0.valve.model,
                saturation=a0.valve.saturation,
                piston_dynamics=a0.piston_dynamics,
                cylinder_model=self.actuators.cylinder_model,
            )
        arm = type(self)(rb, acts, params=hp)
        if arm.structure is not self.structure:
            raise InputError(  # e.g. a change that flips an actuator's orientation
                "the changed parameters give a plant of another structure "
                f"({arm.structure.describe()} instead of {self.structure.describe()})"
            )
        return arm

    @property
    def hydraulic_params(self) -> HydraulicParams:
        """The hydraulic parameters of the actuators, which are what the arm simulates
        (:attr:`params`, with its ranges and sources, when it holds the same values)."""
        hit = self.__dict__.get("_hydraulic_params")
        if hit is None:
            acts = self.actuators.actuators
            hit = HydraulicParams(supply=acts[0].supply, actuators=tuple(a.params for a in acts))
            if self.params is not None and self.params == hit:
                hit = self.params
            self.__dict__["_hydraulic_params"] = hit
        return hit

    @property
    def n_outputs(self) -> int:
        """Length of the measured outputs ``y = (q, qd, tau)`` that controllers read (3n)."""
        return 3 * self.n_joints

    @property
    def output_function(self) -> ca.Function:
        """``outputs(x) -> y``: the measured outputs ``(q, qd, tau)`` (rad, rad/s, N m) of a
        state, as a CasADi Function (for the two-chamber model the pressure torques
        :math:`J(A_1P_1 - A_2P_2)` are computed from the chamber pressures)."""
        if self._out_fn is None:
            x = self.symbol_type.sym("x", self.n_states)
            y = self.structure.outputs(x, ca.DM(self._theta))
            self._out_fn = ca.Function("outputs", [x], [y], ["x"], ["y"])
        return self._out_fn

    def outputs(self, x: ArrayLike) -> NDArray[np.float64]:
        """The measured outputs ``(q, qd, tau)`` of states ``x`` (n_states,) or (N, n_states)."""
        xs = np.asarray(x, dtype=float)
        if self.actuators.n_hydraulic_states == 1:
            return xs[..., : self.n_outputs].copy()
        rows = np.atleast_2d(xs)
        (tau,) = self._rowwise(self.structure.tau, rows)
        y = np.hstack([rows[:, : 2 * self.n_joints], tau])
        return y.reshape(*xs.shape[:-1], self.n_outputs)

    def dae(self) -> dict[str, ca.SX]:
        """The semi-explicit DAE as CasADi expressions: keys ``x, z, p, ode, alg``.

        Pass it to ``casadi.integrator(name, "idas", arm.dae(), t0, tf, opts)``.
        """
        return dict(self._bound_dae()[0])

    @property
    def dae_function(self) -> ca.Function:
        """``dae(x, z, p) -> (ode, alg)`` as one named CasADi Function."""
        return self._bound_dae()[1]

    def acceleration(
        self, x: ArrayLike, u: ArrayLike, tau_d: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Joint accelerations (rad/s^2) that satisfy the algebraic equation at ``x``."""
        xv = self._state(x)
        acc = self.structure.acc(xv, self._params(u, tau_d), self._theta)
        return np.asarray(acc, dtype=float).ravel()

    @property
    def rates_function(self) -> ca.Function:
        """The explicit ODE form ``rates(x, u, tau_d) -> xdot`` as one SX CasADi Function.

        The algebraic equation is solved for the accelerations with the symbolic twin
        (``casadi.solve`` of the 4x4 system), so fixed-step explicit integrators (e.g. the RK4
        of :func:`hedgedyn.simulation.rk4.simulate_rk4`) can use it. Built once, on first use.
        """
        if self._rates_fn is None:
            n = self.n_joints
            x, u, d = ca.SX.sym("x", self.n_states), ca.SX.sym("u", n), ca.SX.sym("tau_d", n)
            xdot = self.structure.rates(x, u, d, ca.DM(self._theta))
            self._rates_fn = ca.Function(
                "rates", [x, u, d], [ca.cse(xdot)], ["x", "u", "tau_d"], ["xdot"]
            )
        return self._rates_fn

    def rates(
        self, x: ArrayLike, u: ArrayLike, tau_d: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Time derivative of the differential state at ``x`` (explicit form, for oracles)."""
        xv = self._state(x)
        p = self._params(u, tau_d)
        th = self._theta
        z = self.structure.acc(xv, p, th)
        return np.asarray(self.structure.dae_function(xv, z, p, th)[0], dtype=float).ravel()

    # ------------------------------------------------------------------ integration
    def integrator(
        self, dt: float, *, options: IdasOptions | None = None, parametric: bool = False
    ) -> ca.Function:
        """An IDAS integrator over one interval of length ``dt`` (s).

        Returns the ``casadi.integrator`` Function with inputs ``x0, z0, p`` and outputs
        ``xf, zf``; the system is time-invariant, so the same Function serves every sample.
        Integrators are cached per ``(dt, options)``: building one (and JIT-compiling it) is
        done once per arm.

        Parameters
        ----------
        dt : float
            Interval length (s), positive.
        options : IdasOptions, optional
            Tolerances; :class:`IdasOptions` defaults if omitted.
        parametric : bool
            Return the integrator of the arm's :class:`PlantStructure` instead, whose ``p`` is
            ``(u, tau_d, theta)`` with ``theta`` = :attr:`parameter_vector`: built once for
            every arm of the structure (what the ``"sampled"`` engine uses).
        """
        if not (np.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a positive interval in s, got {dt!r}")
        options = options or IdasOptions()
        if parametric:
            return self.structure.integrator(dt, options, self.integrator_options(options))
        key = (float(dt), options)
        if key not in self._integrators:
            opts = self.integrator_options(options)
            self._integrators[key] = idas_integrator("arm", self._bound_dae()[0], float(dt), opts)
        return self._integrators[key]

    def integrator_options(self, options: IdasOptions | None = None) -> dict[str, Any]:
        """The ``casadi.integrator`` options of this arm's DAE, tolerances per state.

        The absolute-tolerance vector ``abstolv`` follows this arm's state layout (pressure
        torques or chamber pressures, then the algebraic accelerations) and its length is
        checked against the DAE's ``n_states + n_joints`` entries: CasADi does not check it,
        and IDAS reads past the end of a short vector (uninitialised weights can make its
        initial-condition search loop for ever).

        Raises
        ------
        hedgedyn.errors.InputError
            If the vector does not match the DAE (a subclass with another layout must
            override this method).
        """
        options = options or IdasOptions()
        opts = options.casadi_options(
            self.n_joints, chamber_pressures=self.actuators.n_hydraulic_states == 2
        )
        check_tolerance_length(opts["abstolv"], self.n_states + self.n_joints, "the arm's DAE")
        return opts

    def sampler(self, dt: float, *, options: IdasOptions | None = None) -> IdasSampler:
        """A one-sample stepper (the ``"sampled"`` engine and open-loop runs)."""
        return IdasSampler(self, dt, options or IdasOptions())

    # ------------------------------------------------------------------ states
    def _rows(self, x: ArrayLike, what: str = "x") -> NDArray[np.float64]:
        xs = np.atleast_2d(np.asarray(x, dtype=float))
        if xs.ndim != 2 or xs.shape[1] != self.n_states:
            raise InputError(
                f"{what} must have shape (N, {self.n_states}) = (N, n_states) with the layout "
                f"{self.state_names[0]}..{self.state_names[-1]}, got {np.shape(x)}"
            )
        return xs

    def unpack(self, x: ArrayLike, u: ArrayLike | None = None) -> dict[str, NDArray[np.float64]]:
        """Split states ``(N, n_states)`` into named ``(N, n)`` arrays, one column per joint.

        Parameters
        ----------
        x : array_like, shape (N, n_states) or (n_states,)
            States.
        u : array_like, shape (N, n) or (n,), optional
            Valve voltages at those states (V); with them the valve flows are included.

        Returns
        -------
        dict
            ``q`` (rad), ``qd`` (rad/s), ``tau`` (N m: the pressure torques) and ``p_load``
            (Pa: :math:`\\tau/(JA)`; :math:`P_1 - \\alpha P_2` for the two-chamber model,
            Jelali & Kroll 2003); for the two-chamber model also ``p1``, ``p2`` (Pa). With
            ``u``: ``flow_load`` (:math:`Q_L`, m^3/s) for the load-pressure model, ``flow1``,
            ``flow2`` (:math:`Q_1, Q_2` into the chambers, m^3/s) for the two-chamber model.
        """
        xs = self._rows(x)
        n, rows = self.n_joints, xs.shape[0]
        if u is None:
            us = np.zeros((rows, n))
        else:
            us = np.asarray(u, dtype=float)
            us = np.broadcast_to(us, (rows, n)) if us.ndim == 1 else us
            if us.shape != (rows, n) or not np.all(np.isfinite(us)):
                raise InputError(
                    f"u must be finite with shape ({rows}, {n}) or ({n},), got {np.shape(u)}"
                )
        tau, p_load, pres, flows = self._rowwise(self.structure.signals, xs, us)
        out = {"q": xs[:, :n].copy(), "qd": xs[:, n : 2 * n].copy(), "tau": tau, "p_load": p_load}
        two = self.actuators.n_hydraulic_states == 2
        if two:
            out["p1"], out["p2"] = pres[:, :n], pres[:, n:]
        if u is not None:
            if two:
                out["flow1"], out["flow2"] = flows[:, :n], flows[:, n:]
            else:
                out["flow_load"] = flows
        return out

    def _rowwise(self, fn: ca.Function, *rows: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """Evaluate the structure's ``fn`` on every row of ``rows`` (each ``(N, size_in)``),
        this arm's parameters as its last input (shared by the rows).

        :func:`hedgedyn._jit.map_rows`: compiled chunks of rows when a C compiler is present
        (one library per Function of a structure, cached on disk), CasADi's virtual machine
        otherwise; the same numbers either way.
        """
        return map_rows(fn, *rows, self._theta, shared=(len(rows),))

    def _bound_dae(self) -> tuple[dict[str, Any], ca.Function]:
        """The DAE with this arm's parameter values in it: expressions and Function."""
        hit = self.__dict__.get("_bound")
        if hit is None:
            st = self.structure
            x, z, p = st.dae["x"], st.dae["z"], st.dae["p"]
            ode, alg = st.dae_function(x, z, p, ca.DM(self._theta))
            fn = ca.Function("dae", [x, z, p], [ode, alg], ["x", "z", "p"], ["ode", "alg"])
            hit = ({"x": x, "z": z, "p": p, "ode": ode, "alg": alg}, fn)
            self.__dict__["_bound"] = hit
        return hit

    # ------------------------------------------------------------------ physics
    @property
    def pressure_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Physical range ``(low, high)`` (Pa) of the pressure states of every joint.

        Load-pressure model: :math:`-P_s \\le P_L \\le P_s` (shape ``(n,)``); two-chamber:
        :math:`0 \\le P_{1,2} \\le P_s` (shape ``(2n,)``, chambers 1 then 2). A valve fed at
        :math:`P_s` cannot make a higher pressure; a chamber below 0 Pa gauge cavitates (the
        model has no cavitation), so the numbers there mean nothing.
        """
        ps = np.array([a.supply.supply_pressure for a in self.actuators.actuators])
        if self.actuators.n_hydraulic_states == 2:
            hi = np.concatenate([ps, ps])
            return np.zeros_like(hi), hi
        return -ps, ps

    def physics_violation(
        self, t: ArrayLike, x: ArrayLike, *, margin: float = 0.0
    ) -> PhysicsViolation | None:
        """The first sample of a run that leaves the model's physical domain, or None.

        Vectorised over the run (one CasADi call for the pressures). Checked, per sample and
        joint: the pressures against :attr:`pressure_bounds` and the cylinders' angles against
        :attr:`stroke_limits`. At the first offending sample the lowest joint is reported,
        pressures before angles.

        Parameters
        ----------
        t : array_like, shape (N,)
            Sample times (s).
        x : array_like, shape (N, n_states)
            States at those times (e.g. ``SimulationResult.x``).
        margin : float
            Tolerance (Pa) outside the pressure range before it counts (default 0).

        Returns
        -------
        PhysicsViolation or None
        """
        xs = self._rows(x)
        ts = np.asarray(t, dtype=float).ravel()
        if ts.shape != (xs.shape[0],):
            raise InputError(f"t must have {xs.shape[0]} entries (one per state), got {ts.shape}")
        if not (np.isfinite(margin) and margin >= 0):
            raise InputError(f"margin must be a non-negative pressure in Pa, got {margin!r}")
        n = self.n_joints
        (pres,) = self._rowwise(self.structure.pressures, xs)
        lo, hi = self.pressure_bounds
        bad_p = (pres < lo - margin) | (pres > hi + margin)
        q = xs[:, :n]
        slo, shi = self._stroke
        bad_q = (q < slo) | (q > shi)
        rows = np.flatnonzero(np.any(bad_p, axis=1) | np.any(bad_q, axis=1))
        if rows.size == 0:
            return None
        k = int(rows[0])
        if np.any(bad_p[k]):
            cols = np.flatnonzero(bad_p[k])
            c = int(min(cols, key=lambda c: (c % n, c)))
            j = c % n
            if self.actuators.n_hydraulic_states == 2:
                quantity = "p1" if c < n else "p2"
            else:
                quantity = "p_load"
            value = float(pres[k, c])
            limit = float(hi[c] if value > hi[c] else lo[c])
            bounds = (float(lo[c]), float(hi[c]))
        else:
            j = int(np.flatnonzero(bad_q[k])[0])
            quantity, value = "angle", float(q[k, j])
            limit = float(shi[j] if value > shi[j] else slo[j])
            bounds = (float(slo[j]), float(shi[j]))
        return PhysicsViolation(
            index=k,
            time=float(ts[k]),
            joint=j + 1,
            quantity=quantity,
            value=value,
            limit=limit,
            bounds=bounds,
        )

    def check_physics(self, t: ArrayLike, x: ArrayLike, *, margin: float = 0.0) -> None:
        """Raise :class:`PhysicsLimitError` at the first sample outside the physical domain.

        See :meth:`physics_violation`; the error names the joint, the time, the value and the
        limit (``err.joint``, ``err.time``, ``err.quantity``, ``err.value``, ``err.limit``).
        """
        violation = self.physics_violation(t, x, margin=margin)
        if violation is not None:
            raise violation.error()

    # ------------------------------------------------------------------ equilibrium
    def equilibrium(
        self, q: ArrayLike, *, tau_d: ArrayLike | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The state at rest at ``q`` and the valve voltages that hold it there.

        At rest (:math:`\\dot\\theta = \\ddot\\theta = 0`) the pressure torques balance gravity
        (and ``tau_d``), :math:`\\tau = G(q) + \\tau_d`; with leakage and the valve's
        flow-pressure coefficient, holding a load pressure needs a flow, so the holding input is
        the :math:`u` at which the hydraulic states stand still -- found per joint by a Newton
        iteration (exact in one step for the linear valve; for the two-chamber model on
        :math:`(P_1, P_2, u)` with the torque balance and both chambers' continuity).

        Parameters
        ----------
        q : array_like, shape (4,)
            Joint angles (rad).
        tau_d : array_like, shape (4,), optional
            Constant disturbance torque (N m).

        Returns
        -------
        x : ndarray, shape (n_states,)
            ``(q, 0, tau)`` or ``(q, 0, p1, p2)``.
        u : ndarray, shape (4,)
            Holding voltages (V).

        Raises
        ------
        ValueError
            If a holding voltage exceeds the valve's rated voltage, or a holding pressure its
            physical range (the arm cannot be held there).
        """
        n = self.n_joints
        qv = self._vec("q", q)
        lo, hi = self._stroke
        outside = (qv < lo) | (qv > hi)
        if np.any(outside):
            # the same domain simulate checks at t = 0: no state at rest exists beyond an end stop
            j = int(np.flatnonzero(outside)[0])
            raise InputError(
                f"cannot hold the arm at q = {qv.tolist()}: joint {j + 1} at {qv[j]:.6g} rad is "
                f"outside its cylinder's stroke [{lo[j]:.6g}, {hi[j]:.6g}] rad"
            )
        d = np.zeros(n) if tau_d is None else self._vec("tau_d", tau_d)
        zero = np.zeros(n)
        at_rest = np.concatenate([qv, zero, np.zeros(self.n_states - 2 * n)])
        loss = np.asarray(self.structure.hydraulics(at_rest, zero, self._theta)[2]).ravel()
        tau = self.rigid_body.gravity(qv) + loss + d
        if self.actuators.n_hydraulic_states == 1:
            h, u = tau, self._hold_load_pressure(qv, tau)
        else:
            h, u = self._hold_chambers(qv, tau)
        x = np.concatenate([qv, np.zeros(n), h])
        # A pressure beyond the supply cannot be held by any valve (the linear valve of Eq. 9
        # would not notice: it has no supply pressure in it).
        pres = np.asarray(self.structure.pressures(x, self._theta), dtype=float).ravel()
        lo, hi = self.pressure_bounds
        bad = (pres < lo) | (pres > hi)
        if np.any(bad):
            c = int(np.flatnonzero(bad)[0])
            j = c % n
            what = (
                "load pressure" if self.actuators.n_hydraulic_states == 1 else "chamber pressure"
            )
            raise InputError(
                f"cannot hold the arm at q = {qv.tolist()}: joint {j + 1} needs a {what} "
                f"of {pres[c] / 1e6:.4g} MPa, beyond the supply pressure {hi[c] / 1e6:.4g} MPa"
                if pres[c] > hi[c]
                else f"cannot hold the arm at q = {qv.tolist()}: joint {j + 1} needs a {what} "
                f"of {pres[c] / 1e6:.4g} MPa, below {lo[c] / 1e6:.4g} MPa (beyond the supply "
                "pressure in the other direction)"
            )
        limit = self.rated_voltage
        if np.any(np.abs(u) > limit):
            j = int(np.argmax(np.abs(u) / limit))
            raise InputError(
                f"cannot hold the arm at q = {qv.tolist()}: joint {j + 1} needs u = {u[j]:.4g} V, "
                f"beyond the valve's rated {limit[j]:.4g} V"
            )
        return x, u

    def _hold_load_pressure(
        self, qv: NDArray[np.float64], tau: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        zero = np.zeros(self.n_joints)
        u = np.zeros(self.n_joints)
        x = np.concatenate([qv, zero, tau])  # at rest with the holding torques
        hyd, th = self.structure.hydraulics, self._theta

        def torque_rate(u: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.asarray(hyd(x, u, th)[0], dtype=float).ravel()

        for _ in range(20):
            r = torque_rate(u)
            h = 1e-6
            slope = (torque_rate(u + h) - r) / h
            if np.any(slope == 0):
                # Flat only where the voltage is saturated: the holding input is beyond it.
                j = int(np.argmax(slope == 0))
                raise InputError(
                    f"cannot hold the arm at q = {qv.tolist()}: joint {j + 1} would need more "
                    f"than the valve's rated voltage (the Newton iterate reached u = {u[j]:.4g} V)"
                )
            step = r / slope
            u = u - step
            if np.all(np.abs(step) < 1e-13):
                break
        return u

    def _hold_chambers(
        self, qv: NDArray[np.float64], tau: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        n = self.n_joints
        p1, p2, u = np.zeros(n), np.zeros(n), np.zeros(n)
        for j, act in enumerate(self.actuators.actuators):
            p1[j], p2[j], u[j] = _hold_chamber(act, float(qv[j]), float(tau[j]), qv)
        return np.concatenate([p1, p2]), u

    # ------------------------------------------------------------------ modes
    def modes(
        self, q: ArrayLike, *, tau_d: ArrayLike | None = None, friction: bool = True
    ) -> Modes:
        """Natural frequencies and damping ratios of the plant linearised at rest at ``q``.

        The state matrix :math:`A = \\partial\\dot x/\\partial x` of :attr:`rates_function` at
        the equilibrium (:meth:`equilibrium`, holding voltages held) is computed by CasADi's
        algorithmic differentiation and its eigenvalues by ``numpy.linalg.eigvals``: the
        coupled rigid body, oil springs, valves, leakage and damping of all joints together.

        Parameters
        ----------
        q : array_like, shape (4,)
            Joint angles (rad).
        tau_d : array_like, shape (4,), optional
            Constant disturbance torque (N m).
        friction : bool
            True (default): linearise the smoothed Stribeck friction too; at rest its slope
            :math:`F_s/v_\\varepsilon` (the tanh smoothing) is a steep viscous damper.
            False: hold the friction force at its value (the Coulomb-like sliding friction of
            a joint in motion), which leaves the oil-spring modes that the per-joint estimate
            :meth:`hedgedyn.hydraulic.Actuator.natural_frequency` approximates.

        Returns
        -------
        Modes
        """
        A, _, x0, u0 = self.linearise(q, tau_d=tau_d, friction=friction)
        return _modes_of(np.linalg.eigvals(A), x0, u0)

    def state_matrix(
        self, x: ArrayLike, u: ArrayLike, tau_d: ArrayLike | None = None, *, friction: bool = True
    ) -> NDArray[np.float64]:
        """:math:`A = \\partial\\dot x/\\partial x` (n_states x n_states) at ``(x, u)``, by CasADi
        AD; ``friction=False`` holds the friction force at its value (see :meth:`modes`)."""
        return self._jacobians(x, u, tau_d, friction)[0]

    def linearise(
        self, q: ArrayLike, *, tau_d: ArrayLike | None = None, friction: bool = True
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Linearisation at rest at ``q``: ``(A, B, x0, u0)`` with
        :math:`\\dot{\\delta x} = A\\,\\delta x + B\\,\\delta u` about the equilibrium
        ``(x0, u0)`` (:meth:`equilibrium`); ``A`` (n_states x n_states), ``B`` (n_states x n).
        ``friction=False`` holds the friction force at its value (see :meth:`modes`)."""
        x0, u0 = self.equilibrium(q, tau_d=tau_d)
        A, B = self._jacobians(x0, u0, tau_d, friction)
        return A, B, x0, u0

    def _jacobians(
        self, x: ArrayLike, u: ArrayLike, tau_d: ArrayLike | None, friction: bool
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        xv = self._state(x)
        uv = self._vec("u", u)
        d = np.zeros(self.n_joints) if tau_d is None else self._vec("tau_d", tau_d)
        friction = bool(friction)
        fn = self.structure.linearisation(friction)
        n = self.n_joints
        f0 = np.asarray(
            self.actuators.friction_function(xv[:n], xv[n : 2 * n]), dtype=float
        ).ravel()
        A, B = fn(xv, uv, d, f0, self._theta)
        return np.asarray(A, dtype=float), np.asarray(B, dtype=float)

    # ------------------------------------------------------------------ helpers
    @property
    def stroke_limits(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint ranges (rad) in which the actuators can drive their joints.

        For a cylinder, ``[theta_min, theta_max]`` of its parameters: the stroke between its
        end stops, inside which :math:`J = dy/d\\theta` keeps one sign (checked when the
        actuator is built); for a motor, unbounded.
        """
        lo = np.full(self.n_joints, -np.inf)
        hi = np.full(self.n_joints, np.inf)
        for i, a in enumerate(self.actuators.actuators):
            if a.kind == "cylinder":
                lo[i], hi[i] = a.params.theta_min, a.params.theta_max
        return lo, hi

    def check_stroke(self, q: NDArray[np.float64], t: float) -> None:
        """Raise :class:`PhysicsLimitError` if a joint is outside its actuator's stroke.

        Outside the stroke the cylinder is at an end stop, which the model does not include
        (and Eq. 11's :math:`J` may vanish there), so the run cannot go on meaningfully.
        """
        lo, hi = self._stroke
        bad = (q < lo) | (q > hi)
        if np.any(bad):
            j = int(np.flatnonzero(bad)[0])
            value = float(q[j])
            raise PhysicsViolation(
                index=0,
                time=float(t),
                joint=j + 1,
                quantity="angle",
                value=value,
                limit=float(hi[j] if value > hi[j] else lo[j]),
                bounds=(float(lo[j]), float(hi[j])),
            ).error()

    def _vec(self, name: str, v: ArrayLike) -> NDArray[np.float64]:
        arr = np.asarray(v, dtype=float)
        if arr.shape != (self.n_joints,) or not np.all(np.isfinite(arr)):
            raise InputError(
                f"{name} must be a finite array of shape ({self.n_joints},), got {np.asarray(v)!r}"
            )
        return arr

    def _params(self, u: ArrayLike, tau_d: ArrayLike | None) -> NDArray[np.float64]:
        """The DAE parameter vector ``p = (u, tau_d)``, validated; ``tau_d`` defaults to 0."""
        d = np.zeros(self.n_joints) if tau_d is None else self._vec("tau_d", tau_d)
        return np.concatenate([self._vec("u", u), d])

    def _state(self, x: ArrayLike) -> NDArray[np.float64]:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self.n_states,) or not np.all(np.isfinite(arr)):
            layout = (
                "(q, qd, tau)" if self.actuators.n_hydraulic_states == 1 else "(q, qd, p1, p2)"
            )
            raise InputError(
                f"x must be a finite state of shape ({self.n_states},) = {layout}, "
                f"got shape {arr.shape}"
            )
        return arr

    @property
    def rated_voltage(self) -> NDArray[np.float64]:
        """The valves' rated voltages (V), shape (4,): the controllers' output limits."""
        return np.array([a.valve.params.rated_voltage for a in self.actuators.actuators])

    def __repr__(self) -> str:
        kinds = ", ".join(a.kind for a in self.actuators.actuators)
        return (
            f"{type(self).__name__}(n_joints={self.n_joints}, actuators=[{kinds}], "
            f"cylinder_model={self.cylinder_model!r})"
        )


def _modes_of(
    eig: NDArray[np.complex128], x: NDArray[np.float64], u: NDArray[np.float64]
) -> Modes:
    """Group eigenvalues into modes (one per complex pair), sorted by natural frequency."""
    eig = np.asarray(eig, dtype=complex)
    scale = max(1.0, float(np.max(np.abs(eig))))
    tiny = 1e-9 * scale
    freq, damp, osc = [], [], []
    for lam in eig:
        mag = abs(lam)
        if abs(lam.imag) > tiny:
            if lam.imag < 0:
                continue  # the conjugate of a pair counted once
            freq.append(mag / (2 * math.pi))
            damp.append(-lam.real / mag)
            osc.append(True)
        else:
            freq.append(mag / (2 * math.pi))
            damp.append(math.nan if mag <= tiny else (1.0 if lam.real < 0 else -1.0))
            osc.append(False)
    order = np.argsort(freq, kind="stable")
    return Modes(
        frequency=np.asarray(freq)[order],
        damping=np.asarray(damp)[order],
        oscillatory=np.asarray(osc, dtype=bool)[order],
        eigenvalues=eig[np.argsort(np.abs(eig), kind="stable")],
        x=x,
        u=u,
    )


def _hold_chamber(
    act: Actuator, theta: float, torque: float, q: NDArray[np.float64]
) -> tuple[float, float, float]:
    """Chamber pressures and voltage that hold ``torque`` (N m) at rest at ``theta``.

    Damped Newton on the scaled residuals (torque balance, both chambers' continuity at
    :math:`\\dot\\theta = 0`) with CasADi's Jacobian.
    """
    z = ca.SX.sym("z", 3)  # (p1, p2, u), pressures in units of P_s
    s = act.supply
    ps, pt = s.supply_pressure, s.tank_pressure
    fn = act.functions
    area, alpha = act.effective_area, act.area_ratio
    J = float(act.jacobian(theta))
    rates = fn["chamber_rates"](theta, 0.0, z[0] * ps, z[1] * ps, z[2])
    vols = np.asarray(fn["chamber_volumes"](theta), dtype=float).ravel()
    flow_scale = act.valve.max_flow
    res = ca.vertcat(
        (fn["chamber_torque"](theta, z[0] * ps, z[1] * ps) - torque) / (abs(J) * area * ps),
        rates[0] * vols[0] / (s.bulk_modulus * flow_scale),
        rates[1] * vols[1] / (s.bulk_modulus * flow_scale),
    )
    f = ca.Function("hold", [z], [res, ca.jacobian(res, z)])
    p_load = torque / (J * area)
    p2 = (ps + pt - p_load) / (1.0 + alpha)
    zk = np.array([(p_load + alpha * p2) / ps, p2 / ps, 0.0])
    umax = act.valve.params.rated_voltage
    for _ in range(60):
        r, jac = (np.asarray(v, dtype=float) for v in f(zk))
        r = r.ravel()
        norm = float(np.linalg.norm(r))
        if norm < 1e-13:
            break
        if abs(np.linalg.det(jac)) < 1e-300 or not np.all(np.isfinite(jac)):
            raise InputError(
                f"cannot hold the arm at q = {q.tolist()}: {act.name} would need more than the "
                f"valve's rated voltage (Newton iterate u = {zk[2]:.4g} V)"
            )
        step = np.linalg.solve(jac, -r)
        lam = 1.0
        while lam > 1e-6:
            trial = zk + lam * step
            rt = np.asarray(f(trial)[0], dtype=float).ravel()
            if np.all(np.isfinite(rt)) and np.linalg.norm(rt) < (1 - 0.5 * lam) * norm:
                break
            lam *= 0.5
        zk = trial
        if abs(zk[2]) > umax * (1 + 1e-9) and np.linalg.norm(rt) < 1e-10:
            break
    else:
        raise InputError(
            f"cannot hold the arm at q = {q.tolist()}: the holding state of {act.name} was not "
            f"found (residual {norm:.3g} after 60 Newton steps)"
        )
    return float(zk[0] * ps), float(zk[1] * ps), float(zk[2])
