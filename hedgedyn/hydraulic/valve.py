r"""Servo valve: the linearised flow of Eq. (9) and the four metering edges it comes from.

Two load-flow models for the load-pressure actuator, selected by ``model``:

``"linear"`` (Eq. 9 of the seed paper)
    :math:`Q_L = k_q x_v - k_c P_L`, :math:`x_v = k_v u`.

``"orifice"`` (critical-centre four-way valve, Merritt 1967, ch. 2)
    the load flow :math:`Q_L = (Q_1 - Q_2)/2` of the four metering edges below with the
    chambers of a symmetric actuator at :math:`P_{1,2} = (P_s + P_t \pm P_L)/2`, which is
    :math:`C_d w x_v\sqrt{(P_s - P_t - \operatorname{sign}(x_v)P_L)/\rho}` up to the smoothing.

The four edges (:meth:`Valve.edge_flows`, used directly by the two-chamber actuator): with the
edge coefficient :math:`c = C_d w\sqrt{2/\rho}`, the openings :math:`a(x_v)` of the P->1 and
2->T edges and :math:`a(-x_v)` of the P->2 and 1->T edges, and the signed root
:math:`r(\Delta p)`,

.. math::

   Q_1 &= c\left[a(x_v)\,r(P_s - P_1) - a(-x_v)\,r(P_1 - P_t)\right]
          + k_\ell\lambda(x_v)\left[(P_s - P_1) - (P_1 - P_t)\right], \\
   Q_2 &= c\left[a(-x_v)\,r(P_s - P_2) - a(x_v)\,r(P_2 - P_t)\right]
          + k_\ell\lambda(x_v)\left[(P_s - P_2) - (P_2 - P_t)\right],

positive into the chamber. Each edge is sign-correct for either flow direction (a reversed
drop reverses the flow through the signed root).

Smoothing, with a continuous derivative everywhere (all three are infinitely differentiable):

* opening :math:`a(x) = x_\varepsilon\operatorname{softplus}(x/x_\varepsilon)`
  (exact: :math:`\max(x, 0)`), so :math:`a(x) - a(-x) = x` exactly and the error
  :math:`x_\varepsilon\ln(1 + e^{-|x|/x_\varepsilon})` is below :math:`5\times10^{-6}` of the
  opening for :math:`|x| > 10\,x_\varepsilon`;
* root :math:`r(\Delta p) = \Delta p\,(\Delta p^2 + \Delta p_\varepsilon^2)^{-1/4}` (exact:
  :math:`\operatorname{sign}(\Delta p)\sqrt{|\Delta p|}`), relative error
  :math:`\le\tfrac14(\Delta p_\varepsilon/\Delta p)^2`;
* null leakage :math:`k_\ell\lambda(x_v)`, :math:`\lambda = e^{-(x_v/x_l)^2}`: the laminar
  leakage of a real critical-centre valve through its radial clearance, which the sharp edges do
  not carry. :math:`k_\ell` is set so that the valve's flow-pressure coefficient at null is
  exactly the :math:`k_c` of Eq. (9); it decays within a few :math:`x_l` of null.

With the shipped widths (:math:`x_\varepsilon` = 0.1 %, :math:`x_l` = 0.25 % of the spool
stroke, :math:`\Delta p_\varepsilon` = 0.02 MPa) the smoothed flow is within 0.2 % of the
square-root law wherever the opening exceeds 1 % of the stroke and the pressure drop 0.5 MPa
(measured on a dense grid in ``tests/test_hydraulic_valve.py``); :doc:`/theory/hydraulics`.

Consistency of the two models. Eq. (9) in absolute variables is the linearisation of the
orifice flow about the valve's null (:math:`x_v = 0`, :math:`P_L = 0`; Merritt's "null
coefficients"): :math:`k_q` is the orifice's slope :math:`\partial Q_L/\partial x_v` there
and the null leakage makes :math:`-\partial Q_L/\partial P_L = k_c`. An ideal sharp-edged
valve would have :math:`k_c = 0` at null.

Input saturation. The voltage is limited to :math:`\pm u_{max}` (``saturation="hard"``,
:math:`\min(\max(u, -u_{max}), u_{max})`). IDAS only needs smoothness in the states within
one integration interval; the valve voltage is a zero-order-hold input, constant over each
sample, so the hard limit does not disturb it. ``saturation="smooth"`` (softplus corners of
width :math:`w_u`, error :math:`\le w_u\ln 2` at the corners and below
:math:`w_u e^{-(u_{max}-|u|)/w_u}` inside) is for a voltage that is itself a function of the
states, e.g. a controller written into the DAE or a gradient-based optimiser.

All methods accept floats, NumPy arrays and CasADi ``SX``/``MX``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np

from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.hydraulic._math import backend, has_symbols, softplus, sqrt
from hedgedyn.params import SupplyParams, ValveParams

__all__ = ["Valve", "ValveModel"]

#: Names of the valve load-flow models.
ValveModel = Literal["linear", "orifice"]


def _root(dp: Any, eps: float) -> Any:
    """Regularised signed square root r(dp) = dp (dp^2 + eps^2)^(-1/4)."""
    return dp * (dp * dp + eps * eps) ** (-0.25)


def _root_slope(dp: float, eps: float) -> float:
    """dr/d(dp) of :func:`_root` (float)."""
    return (0.5 * dp * dp + eps * eps) * (dp * dp + eps * eps) ** (-1.25)


@dataclass(frozen=True, slots=True)
class Valve:
    """A servo valve with its supply, exposing Eq. (9) and the orifice flow.

    Parameters
    ----------
    params : ValveParams
        Datasheet rating and Eq. (9) null coefficient :math:`k_c`.
    supply : SupplyParams
        Supply pressure and oil density.
    model : {"linear", "orifice"}
        Load-flow model used by :meth:`flow` (default ``"linear"``, Eq. 9).
    saturation : {"hard", "smooth"}
        Voltage limit of :meth:`spool_position` (default ``"hard"``; see the module notes).
    saturation_width : float
        Corner width :math:`w_u` (V) of the smooth limit; by default 1 % of the rated voltage.
    """

    params: ValveParams
    supply: SupplyParams
    model: ValveModel = "linear"
    saturation: Literal["hard", "smooth"] = "hard"
    saturation_width: float | None = None
    _cw: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.params, ValveParams):
            raise InputTypeError(f"Valve.params must be a ValveParams, got {type(self.params)}")
        if not isinstance(self.supply, SupplyParams):
            raise InputTypeError(f"Valve.supply must be a SupplyParams, got {type(self.supply)}")
        if self.model not in ("linear", "orifice"):
            raise InputError(f"Valve.model must be 'linear' or 'orifice', got {self.model!r}")
        if self.saturation not in ("hard", "smooth"):
            raise InputError(
                f"Valve.saturation must be 'hard' or 'smooth', got {self.saturation!r}"
            )
        if self.saturation_width is None:
            width = 0.01 * self.params.rated_voltage
        else:
            width = float(self.saturation_width)
            if not (math.isfinite(width) and width > 0.0):
                raise InputError(
                    f"Valve.saturation_width must be positive and finite, got {width!r}"
                )
        object.__setattr__(self, "saturation_width", width)
        p = self.params
        # Rating (datasheet convention): Q_N = C_d w x_v,max sqrt(dp_N / rho).
        rho = self.supply.density
        cw = p.rated_flow / (p.spool_stroke * sqrt(p.rated_pressure_drop / rho))
        object.__setattr__(self, "_cw", cw)
        if self.symbolic:
            return  # a parametric plant's expressions: the numeric plant was checked
        if self.model == "orifice" and self.null_leakage_coefficient < 0.0:
            raise InputError(
                "ValveParams.flow_pressure_coefficient (k_c = "
                f"{p.flow_pressure_coefficient!r} m^3/(s Pa)) is below what the smoothed edges "
                f"alone carry at null ({self.edge_null_coefficient:.3g} m^3/(s Pa)); lower "
                "opening_regularisation or raise k_c"
            )

    # ------------------------------------------------------------------ coefficients
    @property
    def symbolic(self) -> bool:
        """True if the parameters are CasADi symbols (a parametric plant's expressions)."""
        return has_symbols(self.params) or has_symbols(self.supply)

    @property
    def gain(self) -> float:
        """Valve gain :math:`k_v` (m/V), Eq. (9)."""
        return self.params.gain

    @property
    def area_gradient(self) -> float:
        """Orifice area gradient :math:`w` (m): metering area per unit spool travel."""
        return self._cw / self.params.discharge_coefficient

    @property
    def edge_coefficient(self) -> float:
        r"""Coefficient :math:`c = C_d w\sqrt{2/\rho}` (m^2/(s Pa^0.5)) of one metering edge."""
        return self._cw * sqrt(2.0 / self.supply.density)

    @property
    def flow_gain(self) -> float:
        r"""Null flow gain :math:`k_q = \partial Q_L/\partial x_v` (m^2/s) of the orifice, Eq. (9).

        :math:`c\,r((P_s - P_t)/2)`, which is :math:`C_d w\sqrt{(P_s - P_t)/\rho}` to a
        relative :math:`(\Delta p_\varepsilon/(P_s - P_t))^2`.
        """
        s = self.supply
        half = 0.5 * (s.supply_pressure - s.tank_pressure)
        return self.edge_coefficient * _root(half, self.params.pressure_regularisation)

    @property
    def flow_pressure_coefficient(self) -> float:
        """Null flow-pressure coefficient :math:`k_c` (m^3/(s Pa)), Eq. (9)."""
        return self.params.flow_pressure_coefficient

    @property
    def edge_null_coefficient(self) -> float:
        r"""The part of :math:`k_c` (m^3/(s Pa)) that the smoothed edges carry at null:
        :math:`c\,a(0)\,r'((P_s - P_t)/2)`, :math:`a(0) = x_\varepsilon\ln 2`."""
        s = self.supply
        half = 0.5 * (s.supply_pressure - s.tank_pressure)
        a0 = self.params.opening_regularisation * math.log(2.0)
        return self.edge_coefficient * a0 * _root_slope(half, self.params.pressure_regularisation)

    @property
    def null_leakage_coefficient(self) -> float:
        r"""Laminar null-leakage coefficient :math:`k_\ell` (m^3/(s Pa)) of each land:
        :math:`k_c` less what the smoothed edges carry at null."""
        return self.params.flow_pressure_coefficient - self.edge_null_coefficient

    @property
    def max_flow(self) -> float:
        """No-load flow (m^3/s) at the rated voltage: :math:`k_q k_v u_{max}`."""
        return self.flow_gain * self.params.spool_stroke

    # ------------------------------------------------------------------ maps
    def saturate(self, u: Any) -> Any:
        r"""Valve voltage limited to :math:`\pm u_{max}` (V), hard or smooth."""
        lib = backend(u)
        umax = self.params.rated_voltage
        if self.saturation == "hard":
            return lib.fmin(lib.fmax(u, -umax), umax)
        w = self.saturation_width
        return u - w * softplus((u - umax) / w, lib=lib) + w * softplus((-umax - u) / w, lib=lib)

    def spool_position(self, u: Any) -> Any:
        r"""Spool displacement :math:`x_v = k_v\,\mathrm{sat}(u)` (m), Eq. (9)."""
        return self.params.gain * self.saturate(u)

    def flow_linear(self, x_v: Any, p_load: Any) -> Any:
        """Eq. (9): :math:`Q_L = k_q x_v - k_c P_L` (m^3/s)."""
        return self.flow_gain * x_v - self.params.flow_pressure_coefficient * p_load

    def opening(self, x: Any) -> Any:
        r"""Smoothed opening :math:`a(x) = x_\varepsilon\operatorname{softplus}(x/x_\varepsilon)`
        (m) of an edge that opens for positive ``x`` (exact: :math:`\max(x, 0)`)."""
        lib = backend(x)
        w = self.params.opening_regularisation
        return w * softplus(x / w, lib=lib)

    def null_leakage_shape(self, x_v: Any) -> Any:
        r""":math:`\lambda(x_v) = e^{-(x_v/x_l)^2}`: 1 at null, negligible a few :math:`x_l`
        away."""
        lib = backend(x_v)
        return lib.exp(-((x_v / self.params.null_leakage_width) ** 2))

    def edge_flows(self, x_v: Any, p_1: Any, p_2: Any) -> tuple[Any, Any]:
        """Flows (m^3/s) into chambers 1 and 2 through the four metering edges (module notes).

        Parameters
        ----------
        x_v : float, array_like or casadi.SX / casadi.MX
            Spool position (m); positive connects P to chamber 1 and chamber 2 to T.
        p_1, p_2 : same kinds
            Chamber pressures (Pa, gauge).

        Returns
        -------
        tuple
            ``(Q_1, Q_2)``, positive into the chamber.
        """
        lib = backend(x_v, p_1, p_2)
        s = self.supply
        ps, pt = s.supply_pressure, s.tank_pressure
        eps = self.params.pressure_regularisation
        c = self.edge_coefficient
        if not self.symbolic and self.null_leakage_coefficient < 0.0:
            raise InputError(
                f"Valve.edge_flows: k_c = {self.params.flow_pressure_coefficient!r} m^3/(s Pa) "
                f"is below what the smoothed edges carry at null "
                f"({self.edge_null_coefficient:.3g})"
            )
        a_pos, a_neg = self.opening(x_v), self.opening(-x_v)
        leak = self.null_leakage_coefficient * self.null_leakage_shape(x_v)
        if lib is not ca:
            p_1, p_2 = np.asarray(p_1, dtype=np.float64), np.asarray(p_2, dtype=np.float64)
        q_1 = c * (a_pos * _root(ps - p_1, eps) - a_neg * _root(p_1 - pt, eps)) + leak * (
            ps + pt - 2.0 * p_1
        )
        q_2 = c * (a_neg * _root(ps - p_2, eps) - a_pos * _root(p_2 - pt, eps)) + leak * (
            ps + pt - 2.0 * p_2
        )
        return q_1, q_2

    def flow_orifice(self, x_v: Any, p_load: Any) -> Any:
        r"""Smoothed critical-centre load flow :math:`Q_L(x_v, P_L)` (m^3/s) of a symmetric
        actuator: :math:`(Q_1 - Q_2)/2` at :math:`P_{1,2} = (P_s + P_t \pm P_L)/2`."""
        s = self.supply
        mid = 0.5 * (s.supply_pressure + s.tank_pressure)
        q_1, q_2 = self.edge_flows(x_v, mid + 0.5 * p_load, mid - 0.5 * p_load)
        return 0.5 * (q_1 - q_2)

    def flow_from_spool(self, x_v: Any, p_load: Any) -> Any:
        """Load flow (m^3/s) of the selected model at spool position ``x_v`` (m)."""
        if self.model == "linear":
            return self.flow_linear(x_v, p_load)
        return self.flow_orifice(x_v, p_load)

    def flow(self, u: Any, p_load: Any) -> Any:
        """Load flow :math:`Q_L` (m^3/s) for voltage ``u`` (V) and load pressure ``p_load`` (Pa).

        Parameters
        ----------
        u : float, array_like or casadi.SX / casadi.MX
            Valve voltage (V), saturated at the rated voltage.
        p_load : same kinds
            Load pressure :math:`P_L` (Pa).

        Returns
        -------
        Same kind as the inputs
            Load flow (m^3/s), positive into the chamber that :math:`P_L > 0` pressurises.
        """
        return self.flow_from_spool(self.spool_position(u), p_load)

    def linearise(self, x_v0: float, p_load0: float) -> tuple[float, float, float]:
        r"""Linearise the orifice load flow about an operating point, by CasADi differentiation.

        Parameters
        ----------
        x_v0 : float
            Spool position (m).
        p_load0 : float
            Load pressure (Pa).

        Returns
        -------
        tuple of float
            ``(Q0, k_q, k_c)``: the flow (m^3/s), :math:`\partial Q_L/\partial x_v` (m^2/s)
            and :math:`-\partial Q_L/\partial P_L` (m^3/(s Pa)) there, so that
            :math:`Q_L \approx Q_0 + k_q(x_v - x_{v0}) - k_c(P_L - P_{L0})`.
        """
        x, p = ca.SX.sym("x_v"), ca.SX.sym("P_L")
        q = self.flow_orifice(x, p)
        f = ca.Function("lin", [x, p], [q, ca.jacobian(q, ca.vertcat(x, p))])
        q0, jac = f(float(x_v0), float(p_load0))
        return float(q0), float(jac[0]), -float(jac[1])
