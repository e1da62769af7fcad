r"""Torque dynamics of Eq. (16) and the set of joint actuators the plant assembles.

Eq. (16) of the seed paper, written per joint in the form

.. math:: \dot\tau + a(\theta, \dot\theta)\,\tau + b(\theta)\,\dot\theta
          = c(\theta)\,\mathrm{sat}(u),

has, derived from Eq. (9)-(14) (see :doc:`/theory/hydraulics`),

.. math:: a = \frac{4\beta_e(k_c + C_{ip})}{V_t} - \frac{\dot J}{J},\qquad
          b = \frac{4\beta_e A^2 J^2}{V_t},\qquad
          c = \frac{4\beta_e |J| A k_q k_v}{V_t}.

:func:`eq16_coefficients` returns these; :func:`paper_eq16_coefficients` returns the ones as
printed (:math:`\dot J/J^{\T}`, and :math:`4\beta_e J A^2/V_t` multiplying an undefined
:math:`\dot x`), which agree only if :math:`\dot x` is read as the piston speed
:math:`\dot y = J\dot\theta` (see :doc:`/errata/hydraulics`).

:class:`ActuatorSet` stacks one :class:`~hedgedyn.hydraulic.Actuator` per joint into vector
expressions for the plant's DAE (Eq. 17): the pressure-torque rates
:math:`\dot\tau = f(\theta, \dot\theta, \tau, u)`, the reflected inertias
:math:`mJ^2` (to add to the diagonal of :math:`M(\theta)`) and the loss torques of Eq. (12).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.hydraulic._math import is_symbolic
from hedgedyn.hydraulic.actuator import Actuator, CylinderModel
from hedgedyn.hydraulic.valve import ValveModel
from hedgedyn.params import HydraulicParams, load_params

__all__ = ["ActuatorSet", "Eq16Coefficients", "eq16_coefficients", "paper_eq16_coefficients"]


@dataclass(frozen=True, slots=True)
class Eq16Coefficients:
    r"""Coefficients of :math:`\dot\tau + a\tau + b\,v = c\,\mathrm{sat}(u)` (Eq. 16)."""

    a: Any
    r"""Pressure-torque decay rate (1/s), including :math:`-\dot J/J`."""
    b: Any
    r"""Gain on the velocity ``v`` (N m/rad for :math:`v = \dot\theta`; N for the paper's
    :math:`\dot x` read as a piston speed)."""
    c: Any
    """Input gain (N m/(V s))."""


def _linear_only(act: Actuator) -> None:
    if act.valve.model != "linear" or act.cylinder_model != "load-pressure":
        raise InputError(
            f"Eq. (16) coefficients need the linear valve of Eq. (9) and the load-pressure "
            f"model; {act.name} uses valve_model={act.valve.model!r}, cylinder_model="
            f"{act.cylinder_model!r}"
        )


def eq16_coefficients(act: Actuator, theta: Any, theta_dot: Any) -> Eq16Coefficients:
    r"""Coefficients of Eq. (16), derived from Eq. (9)-(14) (velocity :math:`v = \dot\theta`).

    Parameters
    ----------
    act : Actuator
        An actuator with the linear valve (Eq. 9).
    theta, theta_dot : float, array_like or casadi.SX / casadi.MX
        Joint angle (rad) and velocity (rad/s).

    Returns
    -------
    Eq16Coefficients
        ``a`` (1/s), ``b`` (N m/rad), ``c`` (N m/(V s)).
    """
    _linear_only(act)
    J, Jd = act.jacobian(theta), act.jacobian_dot(theta, theta_dot)
    g = 4.0 * act.supply.bulk_modulus / act.params.volume
    v = act.valve
    A = act.effective_area
    a = g * (v.flow_pressure_coefficient + act.total_leakage) - Jd / J
    b = g * A**2 * J**2
    c = g * act.orientation * J * A * v.flow_gain * v.gain
    return Eq16Coefficients(a=a, b=b, c=c)


def paper_eq16_coefficients(act: Actuator, theta: Any, theta_dot: Any) -> Eq16Coefficients:
    r"""Coefficients of Eq. (16) exactly as printed, with :math:`J^{\T} = J` for a scalar joint.

    ``b`` is :math:`4\beta_eJA^2/V_t` (N, not N m/rad): it multiplies the paper's
    :math:`\dot x`, which is dimensionally a piston speed (m/s), and ``c`` has :math:`J`
    where the derivation has :math:`|J|` (no valve orientation). For the errata tests.
    """
    _linear_only(act)
    J, Jd = act.jacobian(theta), act.jacobian_dot(theta, theta_dot)
    g = 4.0 * act.supply.bulk_modulus / act.params.volume
    v = act.valve
    A = act.effective_area
    a = g * (v.flow_pressure_coefficient + act.total_leakage) - Jd / J
    return Eq16Coefficients(a=a, b=g * J * A**2, c=g * J * A * v.flow_gain * v.gain)


class ActuatorSet:
    r"""The actuators of all joints, stacked for the plant's DAE.

    Parameters
    ----------
    actuators : sequence of Actuator
        One per joint, in joint order, all with the same ``cylinder_model``.

    Notes
    -----
    Each joint has ``k`` hydraulic states (:attr:`n_hydraulic_states`): ``k = 1``, the
    pressure torque :math:`\tau`, for the load-pressure model; ``k = 2``, the chamber
    pressures, for the two-chamber model, stacked as ``h = (P_1 of joints 1..n, P_2 of joints
    1..n)``. The plant builds its DAE from SX vectors ``theta, theta_dot, h, u``::

        hyd = ActuatorSet.default()
        h_dot, refl, loss = hyd.function(theta, theta_dot, h, u)     # Eq. (16) or the chambers
        tau = hyd.torque_function(theta, h)                         # pressure torques
        M_hyd = M + ca.diag(refl)                                   # piston mass, Eq. (12)
        tau_link = tau - loss                                       # damping, friction, mJJdot

    so that :math:`(M + \operatorname{diag}(mJ^2))\ddot\theta + C\dot\theta + G + F + \tau_d
    = \tau - \tau_{loss}`. For the load-pressure model ``h`` is ``tau`` and
    :attr:`function` is ``hydraulics(theta, theta_dot, tau, u) -> (tau_dot, reflected_inertia,
    loss_torque)``.
    """

    __slots__ = ("_fns", "_function", "actuators", "cylinder_model")

    def __init__(self, actuators: Sequence[Actuator]) -> None:
        acts = tuple(actuators)
        if not acts or not all(isinstance(a, Actuator) for a in acts):
            raise InputTypeError("ActuatorSet needs a non-empty sequence of Actuator")
        models = {a.cylinder_model for a in acts}
        if len(models) != 1:
            raise InputError(
                f"ActuatorSet needs one cylinder_model for all joints, got {sorted(models)}"
            )
        self.actuators = acts
        self.cylinder_model: CylinderModel = acts[0].cylinder_model
        self._function: ca.Function | None = None
        self._fns: dict[str, ca.Function] = {}
        if any(a.symbolic for a in acts):
            self._compose()  # a parametric structure's expressions: at once

    def _compose(self) -> None:
        """The stacked Functions, built on first use (a plant of a parametric structure
        simulates through the structure's functions: a study's plants need not build them)."""
        acts = self.actuators
        n = len(acts)
        k = self.n_hydraulic_states
        th, thd = ca.SX.sym("theta", n), ca.SX.sym("theta_dot", n)
        h, u = ca.SX.sym("tau" if k == 1 else "p", k * n), ca.SX.sym("u", n)
        if k == 1:
            h_dot, tau = self._stack("torque_rate", th, thd, h, u), h
            flows = ca.vertcat(
                *(
                    a.functions["load_flow"](a.functions["load_pressure"](th[i], h[i]), u[i])
                    for i, a in enumerate(acts)
                )
            )
            names = ["theta", "theta_dot", "tau", "u"]
            out_names = ["tau_dot", "reflected_inertia", "loss_torque"]
        else:
            p1, p2 = h[:n], h[n:]
            rates = [
                a.functions["chamber_rates"](th[i], thd[i], p1[i], p2[i], u[i])
                for i, a in enumerate(acts)
            ]
            h_dot = ca.vertcat(*(r[0] for r in rates), *(r[1] for r in rates))
            tau = ca.vertcat(
                *(a.functions["chamber_torque"](th[i], p1[i], p2[i]) for i, a in enumerate(acts))
            )
            fl = [a.functions["chamber_flows"](p1[i], p2[i], u[i]) for i, a in enumerate(acts)]
            flows = ca.vertcat(*(f[0] for f in fl), *(f[1] for f in fl))
            names = ["theta", "theta_dot", "p", "u"]
            out_names = ["p_dot", "reflected_inertia", "loss_torque"]
        refl = self._stack("reflected_inertia", th)
        loss = self._stack("loss_torque", th, thd)
        # a parametric plant's parameters are free symbols of these expressions
        opts = {"allow_free": True} if any(a.symbolic for a in acts) else {}
        self._function = ca.Function(
            "hydraulics", [th, thd, h, u], [h_dot, refl, loss], names, out_names, opts
        )
        self._fns = {
            "torque": ca.Function(
                "pressure_torque", [th, h], [tau], ["theta", "h"], ["tau"], opts
            ),
            "flows": ca.Function(
                "valve_flows", [th, h, u], [flows], ["theta", "h", "u"], ["flows"], opts
            ),
            "friction": ca.Function(
                "friction_torque",
                [th, thd],
                [self._stack("friction_torque", th, thd)],
                ["theta", "theta_dot"],
                ["friction"],
                opts,
            ),
        }

    @classmethod
    def from_params(
        cls,
        params: HydraulicParams,
        *,
        valve_model: ValveModel = "linear",
        saturation: Literal["hard", "smooth"] = "hard",
        piston_dynamics: bool = True,
        cylinder_model: CylinderModel = "load-pressure",
        orientations: Sequence[float] | None = None,
    ) -> ActuatorSet:
        """Build one :class:`Actuator` per entry of ``params.actuators`` (names ``joint1``...).

        ``orientations`` (one sign per actuator) is needed only for parameters that are CasADi
        symbols (see :class:`Actuator`)."""
        signs = [None] * len(params.actuators) if orientations is None else list(orientations)
        return cls(
            Actuator(
                p,
                params.supply,
                valve_model=valve_model,
                saturation=saturation,
                piston_dynamics=piston_dynamics,
                cylinder_model=cylinder_model,
                name=f"joint{i + 1}",
                orientation=signs[i],
            )
            for i, p in enumerate(params.actuators)
        )

    @classmethod
    def default(
        cls,
        *,
        valve_model: ValveModel = "linear",
        saturation: Literal["hard", "smooth"] = "hard",
        piston_dynamics: bool = True,
        cylinder_model: CylinderModel = "load-pressure",
    ) -> ActuatorSet:
        """The four actuators of the shipped defaults (:func:`~hedgedyn.params.load_params`)."""
        return cls.from_params(
            load_params(),
            valve_model=valve_model,
            saturation=saturation,
            piston_dynamics=piston_dynamics,
            cylinder_model=cylinder_model,
        )

    def __len__(self) -> int:
        return len(self.actuators)

    def __getitem__(self, i: int) -> Actuator:
        return self.actuators[i]

    @property
    def n_hydraulic_states(self) -> int:
        """Hydraulic states per joint: 1 (load-pressure) or 2 (two-chamber)."""
        return self.actuators[0].n_hydraulic_states

    @property
    def function(self) -> ca.Function:
        """CasADi ``hydraulics(theta, theta_dot, h, u)`` -> ``h_dot, reflected_inertia,
        loss_torque``: the three stacked expressions as one Function (``h`` is ``tau`` for the
        load-pressure model, ``(P_1, P_2)`` stacked for the two-chamber model)."""
        if self._function is None:
            self._compose()
        return self._function

    @property
    def torque_function(self) -> ca.Function:
        """CasADi ``pressure_torque(theta, h) -> tau`` (N m) of the hydraulic states."""
        if self._function is None:
            self._compose()
        return self._fns["torque"]

    @property
    def flow_function(self) -> ca.Function:
        """CasADi ``valve_flows(theta, h, u) -> flows`` (m^3/s): the load flows :math:`Q_L`
        (load-pressure, ``n``) or :math:`(Q_1, Q_2)` stacked (two-chamber, ``2n``)."""
        if self._function is None:
            self._compose()
        return self._fns["flows"]

    @property
    def friction_function(self) -> ca.Function:
        """CasADi ``friction_torque(theta, theta_dot) -> friction`` (N m): the Stribeck part of
        the loss torques."""
        if self._function is None:
            self._compose()
        return self._fns["friction"]

    def _stack(self, key: str, *args: Any) -> Any:
        return ca.vertcat(
            *(getattr(a, key)(*(x[i] for x in args)) for i, a in enumerate(self.actuators))
        )

    def _eval(self, key: str, out: int, *args: Any) -> Any:
        if is_symbolic(*args):
            return self._stack(key, *args)
        vals = []
        for i, x in enumerate(args):
            arr = np.asarray(x, dtype=np.float64)
            size = self.function.size1_in(i)
            if arr.shape != (size,):
                raise InputError(f"ActuatorSet.{key}: expected shape ({size},), got {arr.shape}")
            vals.append(arr)
        full = vals + [np.zeros(self.function.size1_in(i)) for i in range(len(vals), 4)]
        return np.asarray(self.function(*full)[out], dtype=np.float64).ravel()

    def torque_rate(self, theta: Any, theta_dot: Any, tau: Any, u: Any) -> Any:
        r"""Pressure-torque rates :math:`\dot\tau` (N m/s), shape ``(n,)`` or SX ``(n, 1)``
        (load-pressure model)."""
        if self.n_hydraulic_states != 1:
            raise InputError(
                "ActuatorSet.torque_rate needs the load-pressure model; this set is "
                f"{self.cylinder_model!r}: use hydraulic_rates(theta, theta_dot, p, u)"
            )
        return self._eval("torque_rate", 0, theta, theta_dot, tau, u)

    def hydraulic_rates(self, theta: Any, theta_dot: Any, h: Any, u: Any) -> Any:
        """Rates of the hydraulic states ``h`` (:attr:`function`'s first output): N m/s or Pa/s,
        shape ``(k n,)``."""
        if is_symbolic(theta, theta_dot, h, u):
            return self.function(theta, theta_dot, h, u)[0]
        return self._eval("hydraulic_rates", 0, theta, theta_dot, h, u)

    def pressure_torque(self, theta: ArrayLike, h: ArrayLike) -> NDArray[np.float64]:
        """Pressure torques (N m), shape ``(n,)``, of the hydraulic states ``h``."""
        return np.asarray(
            self.torque_function(np.asarray(theta, float), np.asarray(h, float)), dtype=float
        ).ravel()

    def reflected_inertia(self, theta: Any) -> Any:
        """Reflected piston masses :math:`mJ^2` (kg m^2), shape ``(n,)`` or SX ``(n, 1)``."""
        return self._eval("reflected_inertia", 1, theta)

    def loss_torque(self, theta: Any, theta_dot: Any) -> Any:
        """Loss torques of Eq. (12) (N m), shape ``(n,)`` or SX ``(n, 1)``."""
        return self._eval("loss_torque", 2, theta, theta_dot)

    def holding_pressure(self, theta: ArrayLike, torque: ArrayLike) -> NDArray[np.float64]:
        """Load pressures (Pa) whose pressure torques equal ``torque`` (N m) at ``theta``."""
        th = np.asarray(theta, dtype=np.float64)
        tq = np.asarray(torque, dtype=np.float64)
        return np.array([a.load_pressure(th[i], tq[i]) for i, a in enumerate(self.actuators)])
