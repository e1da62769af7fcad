r"""Valve-controlled cylinder and motor of one joint: Eq. (10)-(16) in CasADi.

One class, :class:`Actuator`, serves both kinds of the seed paper's section 2.1:

* a **cylinder** (joints 2-3): piston position :math:`y(\theta)` of Eq. (11) with an optional
  mounting offset, effective area :math:`A`, piston mass :math:`m`, damping :math:`B_c`;
* a **motor** (joint 1, and joint 4 in the default set, see the errata): :math:`y = \theta`,
  :math:`J = 1`, displacement :math:`D_m` in place of :math:`A`, rotor inertia in place of
  :math:`m`.

:math:`J(\theta) = \mathrm{d}y/\mathrm{d}\theta` (Eq. 15) is derived from :math:`y(\theta)`
by ``casadi.jacobian`` and :math:`\dot J = (\mathrm{d}J/\mathrm{d}\theta)\,\dot\theta` likewise.

Sign convention. :math:`P_L > 0` pushes the piston towards larger :math:`y` (the force
:math:`F = P_L A` of Eq. 12 is positive), so the torque on the joint is
:math:`\tau = J A P_L` (Eq. 14). The valve ports are connected so that a positive voltage
gives a positive joint torque: :math:`x_v = s\,k_v u` with the orientation
:math:`s = \operatorname{sign} J` over the joint's range (``Actuator.orientation``), which
is why a mounting with :math:`J = 0` inside the range is rejected.

Two equivalent state choices for the hydraulics (the docs page derives one from the other):

* load-pressure form, state :math:`P_L` (Eq. 10 with Eq. 9):
  :math:`\dot P_L = \frac{4\beta_e}{V_t}\left(Q_L(u, P_L) - C_{ip}P_L - AJ\dot\theta\right)`;
* torque form, state :math:`\tau = JAP_L` (Eq. 16 with the :math:`\dot J/J` term):
  :math:`\dot\tau = \frac{\dot J}{J}\tau + JA\,\dot P_L\big|_{P_L = \tau/(JA)}`.

Eq. (12)'s piston mass, damping and friction act between the pressure torque :math:`\tau` and
the link. With :math:`\dot y = J\dot\theta`, :math:`\ddot y = J\ddot\theta + \dot J\dot\theta`
the torque delivered to the link is (:meth:`Actuator.joint_torque`)

.. math:: \tau_{link} = \tau - mJ^2\ddot\theta
          - \left(mJ\dot J + B_cJ^2\right)\dot\theta - J F_f(J\dot\theta).

Two cylinder models (``cylinder_model``):

* ``"load-pressure"`` (default, the paper's Eq. 10): one state :math:`P_L` (or :math:`\tau`)
  with the constant volume :math:`V_t` of a centred piston and total leakage
  :math:`C_{tp} = C_{ip} + C_{ep}/2`;
* ``"two-chamber"``: the chamber pressures :math:`P_1, P_2` as states, the volumes
  :math:`V_1 = V_0 + A_1(y - y_{lo})`, :math:`V_2 = V_0 + A_2(y_{hi} - y)` from the piston
  position (:math:`y_{lo}, y_{hi}` the stroke ends at the ends of the joint range, :math:`V_0`
  the dead volume), the four valve edges of :meth:`Valve.edge_flows`, internal leakage
  :math:`C_{ip}(P_1 - P_2)` and external leakage :math:`C_{ep}P_i`:

  .. math:: \dot P_1 = \frac{\beta_e}{V_1}\left(Q_1 - C_{ip}(P_1 - P_2) - C_{ep}P_1
            - A_1J\dot\theta\right),\quad
            \dot P_2 = \frac{\beta_e}{V_2}\left(Q_2 + C_{ip}(P_1 - P_2) - C_{ep}P_2
            + A_2J\dot\theta\right),

  and the pressure torque :math:`\tau = J(A_1P_1 - A_2P_2)`, :math:`A_2 = \alpha A_1`. A motor
  has two chambers of constant volume :math:`V_t/2` and :math:`A_1 = A_2 = D_m`, :math:`J = 1`.

Every public method accepts floats or NumPy arrays (broadcast; returns floats / arrays) and
CasADi ``SX``/``MX`` (returns the expression). The CasADi Functions are built once, in the
constructor; :attr:`Actuator.functions` exposes them by name.
"""

from __future__ import annotations

import math
from typing import Any, Final, Literal

import casadi as ca
import numpy as np

from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.hydraulic._math import has_symbols, is_symbolic
from hedgedyn.hydraulic.friction import stribeck_from_params
from hedgedyn.hydraulic.valve import Valve, ValveModel
from hedgedyn.params import CylinderParams, MotorParams, SupplyParams

__all__ = ["Actuator", "CylinderModel"]

#: Names of the cylinder (actuator chamber) models.
CylinderModel = Literal["load-pressure", "two-chamber"]

#: Grid points on which the constructor checks that J keeps one sign over the joint's range.
_RANGE_GRID: Final[int] = 2001


def _mount_length(th: Any, l1: Any, l2: Any, offset: Any) -> Any:
    """Eq. (11): the cylinder's length at joint angle ``th``, the mounting offset added."""
    return ca.sqrt(l1**2 + l2**2 - 2.0 * l1 * l2 * ca.cos(ca.pi - (th + offset)))


_MOUNT_GRID: list[ca.Function] = []


def _mount_on_grid() -> ca.Function:
    """``(theta (1, N), l1, l2, offset) -> (y, J)`` of Eq. (11) and its AD derivative on
    :data:`_RANGE_GRID` angles, the geometry an input: built once per process, so a new
    plant's range check is one call instead of a Function of its own mapped over the grid."""
    if not _MOUNT_GRID:
        th, l1, l2, off = (ca.SX.sym(s) for s in ("theta", "l1", "l2", "offset"))
        y = _mount_length(th, l1, l2, off)
        f = ca.Function("mount_geometry", [th, l1, l2, off], [y, ca.jacobian(y, th)])
        _MOUNT_GRID.append(f.map(_RANGE_GRID))
    return _MOUNT_GRID[0]


class _Functions(dict):  # type: ignore[type-arg]
    """An actuator's Functions by name, the hydraulic ones built on first use."""

    def __init__(self, owner: Any) -> None:
        super().__init__()
        self.owner = owner
        self.pending = False

    def complete(self) -> None:
        if self.pending:
            self.pending = False
            self.owner._build_rest()

    def __missing__(self, key: str) -> ca.Function:
        if self.pending:
            self.complete()
            return dict.__getitem__(self, key)
        raise KeyError(key)

    def __contains__(self, key: object) -> bool:
        self.complete()
        return dict.__contains__(self, key)


class Actuator:
    """A valve-controlled hydraulic actuator driving one revolute joint.

    Parameters
    ----------
    params : CylinderParams or MotorParams
        The actuator and its valve and friction.
    supply : SupplyParams
        Supply pressure, bulk modulus and density.
    valve_model : {"linear", "orifice"}
        Load-flow model of the valve (default ``"linear"``: Eq. 9).
    saturation : {"hard", "smooth"}
        Voltage limit of the valve (default ``"hard"``; see :mod:`hedgedyn.hydraulic.valve`).
    piston_dynamics : bool
        If True (default), :meth:`reflected_inertia` and :meth:`loss_torque` carry Eq. (12)'s
        piston mass, damping and friction; if False they are zero, as in Eq. (16)-(17) as printed.
    cylinder_model : {"load-pressure", "two-chamber"}
        Chamber model (module notes; default ``"load-pressure"``, Eq. 10). ``"two-chamber"``
        needs ``valve_model="orifice"`` (the four metering edges).
    name : str
        Prefix of the CasADi Function names.
    orientation : {1.0, -1.0}, optional
        The sign of :math:`J` over the range. Computed from the parameters (and the range
        checked) when they are numbers; required when they are CasADi symbols
        (:func:`hedgedyn.params.symbolic_params`: the expressions of a parametric plant, whose
        numeric plant of the same structure gave it).

    Raises
    ------
    ValueError
        If :math:`J` vanishes or changes sign in the cylinder's range (it cannot drive the joint
        there), or an option is unknown.
    """

    __slots__ = (
        "_fn",
        "cylinder_model",
        "effective_area",
        "kind",
        "moving_mass",
        "name",
        "orientation",
        "params",
        "piston_dynamics",
        "stroke_ends",
        "supply",
        "symbolic",
        "valve",
        "viscous_damping",
    )

    def __init__(
        self,
        params: CylinderParams | MotorParams,
        supply: SupplyParams,
        *,
        valve_model: ValveModel = "linear",
        saturation: Literal["hard", "smooth"] = "hard",
        piston_dynamics: bool = True,
        cylinder_model: CylinderModel = "load-pressure",
        name: str = "actuator",
        orientation: float | None = None,
    ) -> None:
        if not isinstance(params, (CylinderParams, MotorParams)):
            raise InputTypeError(
                f"params must be CylinderParams or MotorParams, got {type(params).__name__}"
            )
        if cylinder_model not in ("load-pressure", "two-chamber"):
            raise InputError(
                f"cylinder_model must be 'load-pressure' or 'two-chamber', got {cylinder_model!r}"
            )
        if cylinder_model == "two-chamber" and valve_model != "orifice":
            raise InputError(
                "cylinder_model='two-chamber' needs valve_model='orifice' (the four metering "
                f"edges with supply and tank pressure), got valve_model={valve_model!r}"
            )
        self.cylinder_model: CylinderModel = cylinder_model
        self.params = params
        self.supply = supply
        self.name = str(name)
        self.kind: Literal["cylinder", "motor"] = params.kind
        self.valve = Valve(params.valve, supply, model=valve_model, saturation=saturation)
        self.piston_dynamics = bool(piston_dynamics)
        if isinstance(params, CylinderParams):
            self.effective_area = params.piston_area
            self.moving_mass = params.piston_mass
        else:
            self.effective_area = params.displacement
            self.moving_mass = params.inertia
        self.viscous_damping = params.viscous_damping
        self.symbolic = has_symbols(params) or has_symbols(supply)
        if self.symbolic and orientation not in (1.0, -1.0):
            raise InputError(
                f"{self.name}: an actuator of symbolic parameters needs its orientation (+1 or "
                f"-1, the sign of J over the range, from the numeric plant), got {orientation!r}"
            )
        self.orientation = 1.0 if orientation is None else float(orientation)
        self.stroke_ends: tuple[Any, Any] = (-math.inf, math.inf)
        self._fn: dict[str, ca.Function] = _Functions(self)
        self._build()

    # ------------------------------------------------------------------ construction
    def _length_expr(self, th: ca.SX) -> ca.SX:
        p = self.params
        if isinstance(p, MotorParams):
            return th
        # Eq. (11), with the mounting offset delta added to the joint angle.
        return _mount_length(th, p.mount_distance_1, p.mount_distance_2, p.mount_offset)

    def _build(self) -> None:
        """The mounting geometry (length, J, dJ/dt), the range check and the stroke ends; the
        hydraulic Functions at once for symbolic parameters, else on first use."""
        th, thd = ca.SX.sym("theta"), ca.SX.sym("theta_dot")
        y = self._length_expr(th)
        J = ca.jacobian(y, th)  # Eq. (15), by CasADi's algorithmic differentiation
        dJ = ca.jacobian(J, th)
        Jd = dJ * thd
        n = self.name

        def fn(key: str, ins: list[ca.SX], names: list[str], out: ca.SX) -> None:
            # a parametric plant's parameters are free symbols of these expressions
            opts = {"allow_free": True} if self.symbolic else {}
            self._fn[key] = ca.Function(f"{n}_{key}", ins, [out], names, [key], opts)

        fn("length", [th], ["theta"], y)
        fn("jacobian", [th], ["theta"], J)
        fn("jacobian_dot", [th, thd], ["theta", "theta_dot"], Jd)
        p = self.params
        if self.symbolic:
            # parametric plant: the numeric plant of the same structure checked the range and
            # gave the orientation; the stroke ends are expressions of the parameters
            if isinstance(p, CylinderParams):
                y_lo, y_hi = self._length_expr(p.theta_min), self._length_expr(p.theta_max)
                self.stroke_ends = (ca.fmin(y_lo, y_hi), ca.fmax(y_lo, y_hi))
        else:
            self._check_range()  # the orientation and, for a cylinder, the stroke ends
            # the rest on first use: a plant of a parametric structure simulates through the
            # structure's functions, and a study builds one actuator set per plant
            self._fn.pending = True
            return
        self._build_rest()

    def _build_rest(self) -> None:
        """The hydraulic Functions (everything but the mounting geometry of :meth:`_build`)."""
        th, thd, thdd = ca.SX.sym("theta"), ca.SX.sym("theta_dot"), ca.SX.sym("theta_ddot")
        tau, pl, u = ca.SX.sym("tau"), ca.SX.sym("p_load"), ca.SX.sym("u")
        y = self._length_expr(th)
        J = ca.jacobian(y, th)
        Jd = ca.jacobian(J, th) * thd
        n = self.name

        def fn(key: str, ins: list[ca.SX], names: list[str], out: ca.SX) -> None:
            opts = {"allow_free": True} if self.symbolic else {}
            dict.__setitem__(
                self._fn, key, ca.Function(f"{n}_{key}", ins, [out], names, [key], opts)
            )

        A, s = self.effective_area, self.orientation
        beta = self.supply.bulk_modulus
        gain = 4.0 * beta / self.params.volume
        C_tp = self.total_leakage

        def p_rate(p_load: ca.SX) -> ca.SX:
            # Eq. (10) solved for dP_L/dt, with Q_L of Eq. (9) (or the orifice).
            q = self.valve.flow(s * u, p_load)
            return gain * (q - C_tp * p_load - A * J * thd)

        fn("pressure_rate", [th, thd, pl, u], ["theta", "theta_dot", "p_load", "u"], p_rate(pl))
        p_of_tau = tau / (J * A)
        tau_rate = (Jd / J) * tau + J * A * p_rate(p_of_tau)
        fn("torque_rate", [th, thd, tau, u], ["theta", "theta_dot", "tau", "u"], tau_rate)
        fn("pressure_torque", [th, pl], ["theta", "p_load"], J * A * pl)
        fn("load_pressure", [th, tau], ["theta", "tau"], p_of_tau)
        fn("load_flow", [pl, u], ["p_load", "u"], self.valve.flow(s * u, pl))

        # Two-chamber form (module notes); built for that model only (its edges need the
        # orifice's null leakage, which the linear valve does not define).
        A1, A2 = A, A * self.area_ratio
        V1, V2 = self._chamber_volume_exprs(y)
        fn("chamber_volumes", [th], ["theta"], ca.vertcat(V1, V2))
        if self.cylinder_model == "two-chamber":
            p1, p2 = ca.SX.sym("p1"), ca.SX.sym("p2")
            C_ip, C_ep = self.params.leakage, self.params.external_leakage
            x_v = s * self.valve.spool_position(u)
            q1, q2 = self.valve.edge_flows(x_v, p1, p2)
            leak = C_ip * (p1 - p2)
            p1_dot = beta / V1 * (q1 - leak - C_ep * p1 - A1 * J * thd)
            p2_dot = beta / V2 * (q2 + leak - C_ep * p2 + A2 * J * thd)
            fn(
                "chamber_rates",
                [th, thd, p1, p2, u],
                ["theta", "theta_dot", "p1", "p2", "u"],
                ca.vertcat(p1_dot, p2_dot),
            )
            fn("chamber_flows", [p1, p2, u], ["p1", "p2", "u"], ca.vertcat(q1, q2))
            fn("chamber_torque", [th, p1, p2], ["theta", "p1", "p2"], J * (A1 * p1 - A2 * p2))
            stiffness = beta * (A1**2 / V1 + A2**2 / V2)
        else:
            stiffness = gain * A**2 + 0.0 * th
        fn("hydraulic_stiffness", [th], ["theta"], stiffness)

        if self.piston_dynamics:
            m, B = self.moving_mass, self.viscous_damping
            friction = J * stribeck_from_params(J * thd, self.params.friction)
            inertia = m * J**2
            loss = m * J * Jd * thd + B * J**2 * thd + friction
        else:
            inertia = ca.SX.zeros(1, 1)
            loss = ca.SX.zeros(1, 1)
            friction = ca.SX.zeros(1, 1)
        fn("reflected_inertia", [th], ["theta"], inertia)
        fn("loss_torque", [th, thd], ["theta", "theta_dot"], loss)
        fn("friction_torque", [th, thd], ["theta", "theta_dot"], friction)
        fn(
            "joint_torque",
            [th, thd, thdd, tau],
            ["theta", "theta_dot", "theta_ddot", "tau"],
            tau - inertia * thdd - loss,
        )

    def _chamber_volume_exprs(self, y: ca.SX) -> tuple[ca.SX, ca.SX]:
        p = self.params
        if isinstance(p, MotorParams):
            half = 0.5 * p.volume + 0.0 * y
            return half, half
        lo, hi = self.stroke_ends
        A1 = self.effective_area
        return p.dead_volume + A1 * (y - lo), p.dead_volume + A1 * self.area_ratio * (hi - y)

    @property
    def area_ratio(self) -> float:
        r""":math:`\alpha = A_2/A_1` (1 for a motor and for the equal-area cylinder)."""
        p = self.params
        return p.area_ratio if isinstance(p, CylinderParams) else 1.0

    @property
    def total_leakage(self) -> float:
        r""":math:`C_{tp} = C_{ip} + C_{ep}/2` (m^3/(s Pa)) of the load-pressure model (Merritt
        1967, ch. 5)."""
        return self.params.leakage + 0.5 * self.params.external_leakage

    @property
    def n_hydraulic_states(self) -> int:
        """Hydraulic states of the actuator: 1 (:math:`\tau`) or 2 (:math:`P_1, P_2`)."""
        return 2 if self.cylinder_model == "two-chamber" else 1

    def _check_range(self) -> None:
        """J keeps one sign over the joint's range (its sign is the orientation); the stroke
        ends are y at theta_min and theta_max, the grid's ends."""
        p = self.params
        if not isinstance(p, CylinderParams):
            return
        grid = np.linspace(p.theta_min, p.theta_max, _RANGE_GRID)
        geometry = (p.mount_distance_1, p.mount_distance_2, p.mount_offset)
        y, J = _mount_on_grid()(grid.reshape(1, -1), *geometry)
        J = np.asarray(J, dtype=float).ravel()
        ends = (float(np.asarray(y)[0, 0]), float(np.asarray(y)[0, -1]))
        self.stroke_ends = (min(ends), max(ends))
        sign = np.sign(J)
        if np.any(sign == 0) or np.any(sign != sign[0]):
            i = int(np.argmin(np.abs(J)))
            raise InputError(
                f"{self.name}: J = dy/dtheta vanishes or changes sign near theta = "
                f"{grid[i]:.6g} rad inside [theta_min, theta_max] = "
                f"[{p.theta_min}, {p.theta_max}]; change the mounting (mount_offset, "
                "mount_distance_1/2) or the range"
            )
        self.orientation = float(sign[0])

    # ------------------------------------------------------------------ evaluation
    @property
    def functions(self) -> dict[str, ca.Function]:
        """The CasADi Functions (SX, built once) by name, with named inputs and outputs.

        ``length(theta)``, ``jacobian(theta)``, ``jacobian_dot(theta, theta_dot)``,
        ``pressure_rate(theta, theta_dot, p_load, u)``, ``torque_rate(theta, theta_dot, tau,
        u)``, ``pressure_torque(theta, p_load)``, ``load_pressure(theta, tau)``,
        ``reflected_inertia(theta)``, ``loss_torque(theta, theta_dot)``,
        ``friction_torque(theta, theta_dot)``, ``joint_torque(theta, theta_dot, theta_ddot,
        tau)``, ``load_flow(p_load, u)``, ``chamber_volumes(theta)``,
        ``hydraulic_stiffness(theta)`` of the selected model; for the two-chamber model also
        ``chamber_rates(theta, theta_dot, p1, p2, u)``, ``chamber_flows(p1, p2, u)`` and
        ``chamber_torque(theta, p1, p2)``.
        """
        self._fn.complete()
        return dict(self._fn)

    def _call(self, key: str, *args: Any, leading: tuple[int, ...] = ()) -> Any:
        """``self._fn[key]`` of broadcast numeric arguments, shaped ``(*leading, *shape)``
        (a float for scalars and one output), or of symbolic ones as CasADi returns it."""
        f = self._fn[key]
        if is_symbolic(*args):
            return f(*args)
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in args))
        shape = arrays[0].shape
        if arrays[0].size == 0:
            return np.empty((*leading, *shape))
        out = np.asarray(f(*(a.reshape(1, -1) for a in arrays)), dtype=np.float64)
        if shape == () and not leading:
            return float(out.reshape(()))
        return out.reshape((*leading, *shape))

    def length(self, theta: Any) -> Any:
        r"""Piston position :math:`y(\theta)` (m), Eq. (11); for a motor :math:`\theta` (rad)."""
        return self._call("length", theta)

    def jacobian(self, theta: Any) -> Any:
        r""":math:`J(\theta) = \mathrm{d}y/\mathrm{d}\theta` (m/rad; 1 for a motor), Eq. (15)."""
        return self._call("jacobian", theta)

    def jacobian_dot(self, theta: Any, theta_dot: Any) -> Any:
        r""":math:`\dot J = (\mathrm{d}J/\mathrm{d}\theta)\,\dot\theta` (m/(rad s))."""
        return self._call("jacobian_dot", theta, theta_dot)

    def pressure_rate(self, theta: Any, theta_dot: Any, p_load: Any, u: Any) -> Any:
        r""":math:`\dot P_L` (Pa/s) of the load-pressure form (Eq. 9-10).

        Parameters
        ----------
        theta, theta_dot : float, array_like or casadi.SX / casadi.MX
            Joint angle (rad) and velocity (rad/s).
        p_load : same kinds
            Load pressure :math:`P_L` (Pa).
        u : same kinds
            Valve voltage (V), saturated at the rated voltage.
        """
        return self._call("pressure_rate", theta, theta_dot, p_load, u)

    def torque_rate(self, theta: Any, theta_dot: Any, tau: Any, u: Any) -> Any:
        r""":math:`\dot\tau` (N m/s) of the torque form, Eq. (16) with the :math:`\dot J/J` term.

        ``tau`` is the pressure torque :math:`JAP_L` (N m). With the linear valve this is

        .. math:: \dot\tau = -\left(\frac{4\beta_e(k_c + C_{ip})}{V_t}
                  - \frac{\dot J}{J}\right)\tau - \frac{4\beta_e A^2J^2}{V_t}\dot\theta
                  + \frac{4\beta_e |J| A k_q k_v}{V_t}\,\mathrm{sat}(u).
        """
        return self._call("torque_rate", theta, theta_dot, tau, u)

    def pressure_torque(self, theta: Any, p_load: Any) -> Any:
        r"""Torque :math:`\tau = JAP_L` (N m) of the load pressure, Eq. (12)-(14)."""
        return self._call("pressure_torque", theta, p_load)

    def load_pressure(self, theta: Any, tau: Any) -> Any:
        r"""Load pressure :math:`P_L = \tau/(JA)` (Pa) that makes the pressure torque ``tau``."""
        return self._call("load_pressure", theta, tau)

    def reflected_inertia(self, theta: Any) -> Any:
        """Piston mass (rotor inertia) seen at the joint, :math:`mJ^2` (kg m^2)."""
        return self._call("reflected_inertia", theta)

    def loss_torque(self, theta: Any, theta_dot: Any) -> Any:
        r""":math:`mJ\dot J\dot\theta + B_cJ^2\dot\theta + JF_f(J\dot\theta)` (N m), Eq. (12)."""
        return self._call("loss_torque", theta, theta_dot)

    def friction_torque(self, theta: Any, theta_dot: Any) -> Any:
        r"""The Stribeck part :math:`JF_f(J\dot\theta)` (N m) of :meth:`loss_torque`."""
        return self._call("friction_torque", theta, theta_dot)

    def joint_torque(self, theta: Any, theta_dot: Any, theta_ddot: Any, tau: Any) -> Any:
        """Torque on the link (N m): ``tau`` less the reflected inertia and losses of Eq. (12)."""
        return self._call("joint_torque", theta, theta_dot, theta_ddot, tau)

    def load_flow(self, p_load: Any, u: Any) -> Any:
        """Valve load flow :math:`Q_L` (m^3/s) of the load-pressure model at voltage ``u`` (V)."""
        return self._call("load_flow", p_load, u)

    def chamber_volumes(self, theta: Any) -> Any:
        """Chamber volumes ``(V_1, V_2)`` (m^3) of the two-chamber model, stacked on a new
        first axis (shape ``(2, ...)``)."""
        return self._call2("chamber_volumes", theta)

    def chamber_rates(self, theta: Any, theta_dot: Any, p_1: Any, p_2: Any, u: Any) -> Any:
        r"""Chamber pressure rates :math:`(\dot P_1, \dot P_2)` (Pa/s), module notes.

        Parameters
        ----------
        theta, theta_dot : float, array_like or casadi.SX / casadi.MX
            Joint angle (rad) and velocity (rad/s).
        p_1, p_2 : same kinds
            Chamber pressures (Pa, gauge); chamber 1 pushes towards larger :math:`y`.
        u : same kinds
            Valve voltage (V), saturated at the rated voltage.

        Returns
        -------
        array or casadi expression
            Shape ``(2, ...)`` for numbers, a ``(2, 1)`` expression for symbols.
        """
        return self._call2("chamber_rates", theta, theta_dot, p_1, p_2, u)

    def chamber_flows(self, p_1: Any, p_2: Any, u: Any) -> Any:
        """Valve flows ``(Q_1, Q_2)`` (m^3/s) into the chambers at voltage ``u`` (V)."""
        return self._call2("chamber_flows", p_1, p_2, u)

    def chamber_torque(self, theta: Any, p_1: Any, p_2: Any) -> Any:
        r"""Pressure torque :math:`\tau = J(A_1P_1 - A_2P_2)` (N m) of the chamber pressures."""
        self._need("chamber_torque")
        return self._call("chamber_torque", theta, p_1, p_2)

    def _need(self, key: str) -> None:
        if key not in self._fn:
            raise InputError(
                f"{self.name}: {key} needs cylinder_model='two-chamber', this actuator is "
                f"{self.cylinder_model!r}"
            )

    def hydraulic_stiffness(self, theta: Any) -> Any:
        r"""Oil-spring stiffness (N/m; N m/rad for a motor) of the blocked actuator.

        :math:`4\beta_eA^2/V_t` for the load-pressure model; for the two-chamber model
        :math:`\beta_e(A_1^2/V_1 + A_2^2/V_2)` at the piston position of ``theta`` (Merritt
        1967, ch. 5), lowest near mid-stroke and :math:`4\beta_eA^2/V_t` there for an
        equal-area cylinder with :math:`V_t = V_1 + V_2`.
        """
        return self._call("hydraulic_stiffness", theta)

    def _call2(self, key: str, *args: Any) -> Any:
        """A two-chamber Function (two outputs per point: chambers 1 and 2)."""
        self._need(key)
        return self._call(key, *args, leading=(2,))

    def natural_frequency(self, theta: Any, link_inertia: Any) -> Any:
        r"""Hydraulic natural frequency :math:`\omega_h` (rad/s) of the joint on its own.

        .. math:: \omega_h = \sqrt{\frac{K_h}{m_{eff}}},\qquad m_{eff} = m + I/J^2

        with the oil-spring stiffness :math:`K_h` of :meth:`hydraulic_stiffness`
        (:math:`4\beta_eA^2/V_t` for the load-pressure model: Merritt 1967, ch. 5), where
        :math:`I` (kg m^2) is the link inertia about the joint, e.g. the diagonal entry of
        :math:`M(\theta)`. A per-joint estimate: the coupled modes of the arm are
        :meth:`hedgedyn.plant.HydraulicArm.modes`.
        """
        inertia = np.asarray(link_inertia, dtype=np.float64)
        if not (np.all(np.isfinite(inertia)) and np.all(inertia >= 0)):
            raise InputError(
                f"link_inertia must be finite and non-negative (kg m^2), got {link_inertia!r}"
            )
        J = self.jacobian(theta)
        m_eff = self.moving_mass + inertia / J**2
        w = np.sqrt(self.hydraulic_stiffness(theta) / m_eff)
        return float(w) if np.ndim(w) == 0 else w

    def pressure_time_constant(self) -> float:
        r"""Time constant :math:`V_t/(4\beta_e(k_c + C_{tp}))` (s) of a blocked load-pressure
        actuator at u = 0 (:math:`C_{tp} = C_{ip} + C_{ep}/2`).

        ``inf`` without leakage and flow-pressure coefficient (the pressure then never decays).
        """
        kce = self.valve.flow_pressure_coefficient + self.total_leakage
        if kce == 0.0:
            return float("inf")
        return self.params.volume / (4.0 * self.supply.bulk_modulus * kce)

    def __repr__(self) -> str:
        return (
            f"Actuator({self.name!r}, kind={self.kind!r}, valve_model={self.valve.model!r}, "
            f"cylinder_model={self.cylinder_model!r}, "
            f"orientation={self.orientation:+.0f})"
        )
