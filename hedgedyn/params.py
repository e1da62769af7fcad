"""Hydraulic parameters of the arm: frozen dataclasses and the shipped default set.

The seed paper (section 4.2, Eq. 9-16) names the hydraulic quantities but gives no value for
any of them. :func:`load_params` reads the default set shipped as
``hedgedyn/data/default_params.toml``, in which every value carries its unit and its source
(datasheet, textbook or "assumed" with the reason); :doc:`/theory/parameters` renders that
table.

Every class is a ``@dataclass(frozen=True, slots=True)``: make a variant with
:func:`dataclasses.replace`, e.g. ``replace(p.supply, bulk_modulus=1.4e9)``. The values are
checked in ``__post_init__``; a bad value raises :class:`ValueError` naming the field.

Every entry of the TOML file is ``{ value, unit, source, range = [low, high] }``: the range is
the plausible interval of an assumed value (catalogue and textbook values for servo-valve
controlled actuators of this size, :doc:`/theory/parameters`), kept with its source in
:attr:`HydraulicParams.ranges` and :attr:`HydraulicParams.sources` under dotted names
(``"joint2.leakage"``, ``"joint2.valve.rated_flow"``, ``"supply.bulk_modulus"``);
:meth:`HydraulicParams.with_values` makes a variant by those names (e.g. for a sensitivity
study that samples within the ranges).

All quantities are SI. Quantities "in actuator coordinates" are forces (N), speeds (m/s),
masses (kg) for a cylinder and torques (N m), angular speeds (rad/s), inertias (kg m^2) for a
motor.
"""

from __future__ import annotations

import hashlib
import math
import sys
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final, Literal

from hedgedyn.errors import DataNotFoundError, HedgedynWarning, InputError, InputTypeError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "DEFAULT_PARAMS",
    "ActuatorParams",
    "CylinderParams",
    "FrictionParams",
    "HydraulicParams",
    "MotorParams",
    "SupplyParams",
    "ValveParams",
    "default_params_path",
    "load_params",
    "symbolic_params",
]

#: File name of the default parameter set inside ``hedgedyn/data``.
DEFAULT_PARAMS: Final[str] = "default_params.toml"


def _unit(
    unit: str, symbol: str, *, sign: Literal["positive", "nonnegative", "any"] = "positive"
) -> Any:
    """A dataclass field carrying its unit, symbol and allowed sign as metadata."""
    return field(metadata={"unit": unit, "symbol": symbol, "sign": sign})


def _check_fields(obj: object) -> None:
    """Validate the numeric fields of a parameter dataclass (finite; positive where declared)."""
    cls = type(obj).__name__
    for f in fields(obj):  # type: ignore[arg-type]
        if "unit" not in f.metadata:
            continue
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputTypeError(f"{cls}.{f.name} must be a real number, got {value!r}")
        if not math.isfinite(value):
            raise InputError(f"{cls}.{f.name} must be finite, got {value!r}")
        sign = f.metadata["sign"]
        if (sign == "positive" and value <= 0.0) or (sign == "nonnegative" and value < 0.0):
            raise InputError(
                f"{cls}.{f.name} ({f.metadata['symbol']}) must be {sign}, got {value!r}"
            )
        object.__setattr__(obj, f.name, float(value))


@dataclass(frozen=True, slots=True)
class SupplyParams:
    """Hydraulic power unit and fluid, shared by all actuators."""

    supply_pressure: float = _unit("Pa", "P_s")
    """Supply pressure :math:`P_s` (Pa, gauge)."""
    bulk_modulus: float = _unit("Pa", "beta_e")
    r"""Effective bulk modulus :math:`\beta_e` of oil, entrained air and hoses (Pa), Eq. (10)."""
    density: float = _unit("kg/m^3", "rho")
    r"""Oil density :math:`\rho` (kg/m^3), used by the orifice flow of the valve."""
    tank_pressure: float = _unit("Pa", "P_t", sign="nonnegative")
    """Return (tank) pressure :math:`P_t` (Pa, gauge) at the valve's T port, below
    :attr:`supply_pressure`."""

    def __post_init__(self) -> None:
        _check_fields(self)
        if not self.tank_pressure < self.supply_pressure:
            raise InputError(
                f"SupplyParams.tank_pressure (P_t = {self.tank_pressure!r} Pa) must be below "
                f"supply_pressure (P_s = {self.supply_pressure!r} Pa)"
            )


@dataclass(frozen=True, slots=True)
class ValveParams:
    """A critical-centre four-way servo valve, described by its datasheet rating.

    The valve's Eq. (9) coefficients follow from these: :math:`k_v` is
    :attr:`spool_stroke` / :attr:`rated_voltage`; the area gradient :math:`w` and the null flow
    gain :math:`k_q` are computed by :class:`hedgedyn.hydraulic.Valve` from the rated flow.
    """

    rated_voltage: float = _unit("V", "u_max")
    r"""Rated input voltage :math:`u_{max}` (V); the input saturates at :math:`\pm u_{max}`."""
    spool_stroke: float = _unit("m", "x_v,max")
    """Spool displacement :math:`x_{v,max}` (m) at the rated voltage."""
    rated_flow: float = _unit("m^3/s", "Q_N")
    """Rated flow :math:`Q_N` (m^3/s) at full opening and the rated pressure drop."""
    rated_pressure_drop: float = _unit("Pa", "dp_N")
    r"""Total valve pressure drop :math:`\Delta p_N` (Pa, both metering lands) of the rating."""
    discharge_coefficient: float = _unit("1", "C_d")
    """Orifice discharge coefficient :math:`C_d` (dimensionless, in (0, 1])."""
    flow_pressure_coefficient: float = _unit("m^3/(s Pa)", "k_c", sign="nonnegative")
    """Flow-pressure coefficient :math:`k_c` (m^3/(s Pa)) of Eq. (9) at the valve's null."""
    pressure_regularisation: float = _unit("Pa", "dp_eps")
    r"""Pressure drop :math:`\Delta p_\varepsilon` (Pa) of one metering edge below which the
    orifice's square root turns laminar (linear), so that the flow is smooth at zero drop."""
    opening_regularisation: float = _unit("m", "x_eps")
    r"""Width :math:`x_\varepsilon` (m) of the smooth opening :math:`x_\varepsilon
    \operatorname{softplus}(x_v/x_\varepsilon)` of a metering edge (its exact value is
    :math:`\max(x_v, 0)`)."""
    null_leakage_width: float = _unit("m", "x_l")
    r"""Spool travel :math:`x_l` (m) over which the null leakage of the lands (the part of
    :math:`k_c` the sharp edges do not carry) decays as :math:`e^{-(x_v/x_l)^2}`."""

    def __post_init__(self) -> None:
        _check_fields(self)
        if self.discharge_coefficient > 1.0:
            raise InputError(
                "ValveParams.discharge_coefficient (C_d) must lie in (0, 1], got "
                f"{self.discharge_coefficient!r}"
            )
        for name in ("opening_regularisation", "null_leakage_width"):
            if getattr(self, name) >= 0.1 * self.spool_stroke:
                raise InputError(
                    f"ValveParams.{name} ({getattr(self, name)!r} m) must be below a tenth of "
                    f"the spool stroke ({self.spool_stroke!r} m): it is a smoothing width"
                )

    @property
    def gain(self) -> float:
        """Valve gain :math:`k_v = x_{v,max}/u_{max}` (m/V) of Eq. (9)."""
        return self.spool_stroke / self.rated_voltage


@dataclass(frozen=True, slots=True)
class FrictionParams:
    r"""Stribeck friction of the actuator's seals, in actuator coordinates (N or N m).

    The viscous part of the friction model is the :math:`B_c\dot y` term of Eq. (12)
    (``viscous_damping`` of the actuator), so it is not repeated here.
    """

    static: float = _unit("N | N m", "F_s", sign="nonnegative")
    """Static (breakaway) friction :math:`F_s` (N for a cylinder, N m for a motor)."""
    coulomb: float = _unit("N | N m", "F_c", sign="nonnegative")
    r"""Coulomb friction :math:`F_c \le F_s` (N for a cylinder, N m for a motor)."""
    stribeck_velocity: float = _unit("m/s | rad/s", "v_s")
    """Stribeck velocity :math:`v_s` (m/s or rad/s): the decay scale from static to Coulomb."""
    smoothing_velocity: float = _unit("m/s | rad/s", "v_eps")
    r"""Smoothing velocity :math:`v_\varepsilon` (m/s or rad/s) of :math:`\tanh(v/v_\varepsilon)`
    that replaces :math:`\operatorname{sign}(v)`, so that IDAS sees a smooth right-hand side."""

    def __post_init__(self) -> None:
        _check_fields(self)
        if self.coulomb > self.static:
            raise InputError(
                f"FrictionParams.coulomb (F_c = {self.coulomb!r}) must not exceed "
                f"FrictionParams.static (F_s = {self.static!r})"
            )


@dataclass(frozen=True, slots=True)
class CylinderParams:
    r"""A valve-controlled cylinder driving a revolute joint through the mounting of Eq. (11).

    The piston position is :math:`y = \sqrt{L_1^2 + L_2^2 - 2L_1L_2\cos(\pi - \theta - \delta)}`
    with the mounting distances :math:`L_1, L_2` of Figure 5 and an offset angle :math:`\delta`
    (0 in the paper). :math:`J = \mathrm{d}y/\mathrm{d}\theta` vanishes where
    :math:`\theta + \delta` is a multiple of :math:`\pi`; a mounting for which that happens in
    ``[theta_min, theta_max]`` is rejected.
    """

    valve: ValveParams
    """The servo valve feeding the cylinder."""
    friction: FrictionParams
    """Seal friction (N, m/s)."""
    piston_area: float = _unit("m^2", "A")
    """Effective piston area :math:`A` (m^2) of the equal-area cylinder of Eq. (10)."""
    volume: float = _unit("m^3", "V_t")
    """Total volume :math:`V_t` (m^3) of both chambers and the lines, Eq. (10)."""
    leakage: float = _unit("m^3/(s Pa)", "C_ip", sign="nonnegative")
    """Internal (cross-piston) leakage coefficient :math:`C_{ip}` (m^3/(s Pa)), Eq. (10)."""
    external_leakage: float = _unit("m^3/(s Pa)", "C_ep", sign="nonnegative")
    """External leakage coefficient :math:`C_{ep}` (m^3/(s Pa)) of each chamber to the drain
    (0 Pa gauge); the load-pressure model uses :math:`C_{ip} + C_{ep}/2` (Merritt 1967, ch. 5)."""
    dead_volume: float = _unit("m^3", "V_0")
    """Volume :math:`V_0` (m^3) of each chamber at its end of the stroke, with the line to the
    valve (two-chamber model): :math:`V_1 = V_0 + A_1(y - y_{lo})`,
    :math:`V_2 = V_0 + A_2(y_{hi} - y)`."""
    area_ratio: float = _unit("1", "alpha")
    r"""Annulus-to-piston area ratio :math:`\alpha = A_2/A_1` in (0, 1] (two-chamber model;
    1 for the equal-area cylinder of Eq. 10). :attr:`piston_area` is :math:`A_1`."""
    piston_mass: float = _unit("kg", "m")
    """Moving mass :math:`m` (kg) of piston and rod, Eq. (12)."""
    viscous_damping: float = _unit("N s/m", "B_c", sign="nonnegative")
    """Viscous damping coefficient :math:`B_c` (N s/m), Eq. (12)."""
    mount_distance_1: float = _unit("m", "L_1i")
    """Distance :math:`L_{1i}` (m) from the joint to the mount on the preceding link (Fig. 5)."""
    mount_distance_2: float = _unit("m", "L_2i")
    """Distance :math:`L_{2i}` (m) from the joint to the mount on the driven link (Fig. 5)."""
    mount_offset: float = _unit("rad", "delta", sign="any")
    r"""Offset angle :math:`\delta` (rad) added to :math:`\theta` in Eq. (11) (0 in the paper)."""
    theta_min: float = _unit("rad", "theta_min", sign="any")
    r"""Lower end (rad) of the joint range over which the mounting must give :math:`J \ne 0`."""
    theta_max: float = _unit("rad", "theta_max", sign="any")
    """Upper end (rad) of that range."""

    kind: Literal["cylinder"] = field(default="cylinder", init=False)
    """Actuator kind, always ``"cylinder"``."""

    def __post_init__(self) -> None:
        _check_fields(self)
        _check_nested(self)
        if self.area_ratio > 1.0:
            raise InputError(
                f"CylinderParams.area_ratio (alpha = A_2/A_1 = {self.area_ratio!r}) must lie in "
                "(0, 1]: chamber 2 is the annulus side"
            )
        if not self.theta_min < self.theta_max:
            raise InputError(
                f"CylinderParams.theta_min ({self.theta_min!r}) must be below "
                f"theta_max ({self.theta_max!r})"
            )
        # J = -L1 L2 sin(theta + delta) / y (Eq. 11 differentiated) vanishes, and y can reach 0,
        # exactly where theta + delta is a multiple of pi.
        lo, hi = self.theta_min + self.mount_offset, self.theta_max + self.mount_offset
        k = math.ceil(lo / math.pi)
        if k * math.pi <= hi:
            raise InputError(
                "CylinderParams mounting (mount_offset = "
                f"{self.mount_offset!r} rad) makes J = dy/dtheta vanish at theta = "
                f"{k * math.pi - self.mount_offset:.6g} rad, inside [theta_min, theta_max] = "
                f"[{self.theta_min!r}, {self.theta_max!r}]"
            )


@dataclass(frozen=True, slots=True)
class MotorParams:
    r"""A valve-controlled hydraulic motor driving its joint directly (joint 1, section 2.1).

    The same structure as :class:`CylinderParams` with the displacement :math:`D_m` in place of
    :math:`A J` (:math:`y = \theta`, :math:`J = 1`).
    """

    valve: ValveParams
    """The servo valve feeding the motor."""
    friction: FrictionParams
    """Friction of the motor and its drive (N m, rad/s)."""
    displacement: float = _unit("m^3/rad", "D_m")
    """Volumetric displacement :math:`D_m` (m^3/rad), referred to the joint."""
    volume: float = _unit("m^3", "V_t")
    """Total volume :math:`V_t` (m^3) of both motor chambers and the lines."""
    leakage: float = _unit("m^3/(s Pa)", "C_ip", sign="nonnegative")
    """Internal (cross-port) leakage coefficient :math:`C_{im}` (m^3/(s Pa))."""
    external_leakage: float = _unit("m^3/(s Pa)", "C_ep", sign="nonnegative")
    """External (case-drain) leakage coefficient :math:`C_{em}` (m^3/(s Pa)) of each chamber."""
    inertia: float = _unit("kg m^2", "J_m")
    """Rotor and drive inertia (kg m^2), referred to the joint (plays the piston mass)."""
    viscous_damping: float = _unit("N m s/rad", "B_m", sign="nonnegative")
    """Viscous damping coefficient :math:`B_m` (N m s/rad), referred to the joint."""

    kind: Literal["motor"] = field(default="motor", init=False)
    """Actuator kind, always ``"motor"``."""

    def __post_init__(self) -> None:
        _check_fields(self)
        _check_nested(self)


#: Either kind of actuator parameters.
ActuatorParams = CylinderParams | MotorParams


def _check_outside_range(rule: object) -> None:
    if rule not in ("error", "warn"):
        raise InputError(f"outside_range must be 'error' or 'warn', got {rule!r}")


def _check_in_range(name: str, value: float, rng: tuple[float, float], rule: str) -> None:
    """The one range rule of every route (:func:`load_params`, ``with_values``)."""
    lo, hi = rng
    # a relative slack of 1e-12 (a few ulps): an end computed through exp/log is inside
    if lo - 1e-12 * abs(lo) <= value <= hi + 1e-12 * abs(hi):
        return
    message = (
        f"parameter {name} = {value!r} lies outside its declared range [{lo!r}, {hi!r}] "
        "(the range of the parameter file)"
    )
    if rule == "error":
        raise InputError(message + "; pass outside_range='warn' to accept it with a warning")
    warnings.warn(message + "; accepted (outside_range='warn')", HedgedynWarning, stacklevel=4)


def _check_nested(obj: CylinderParams | MotorParams) -> None:
    cls = type(obj).__name__
    if not isinstance(obj.valve, ValveParams):
        raise InputTypeError(f"{cls}.valve must be a ValveParams, got {type(obj.valve).__name__}")
    if not isinstance(obj.friction, FrictionParams):
        raise InputTypeError(
            f"{cls}.friction must be a FrictionParams, got {type(obj.friction).__name__}"
        )


@dataclass(frozen=True, slots=True)
class HydraulicParams:
    """The hydraulic system of the arm: one supply and one actuator per joint.

    :attr:`ranges` and :attr:`sources` carry the provenance of the values read from a TOML
    file (empty for a hand-built set); they are metadata: two sets with the same values are
    equal whatever their ranges.
    """

    supply: SupplyParams
    """Power unit and fluid."""
    actuators: tuple[CylinderParams | MotorParams, ...]
    """Actuators of joints 1..n, in joint order."""
    ranges: Mapping[str, tuple[float, float]] = field(
        default_factory=dict, compare=False, repr=False
    )
    """Plausible range ``(low, high)`` of each parameter, by dotted name
    (``"joint2.leakage"``); read-only."""
    sources: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)
    """Source of each value, by dotted name; read-only."""

    def __post_init__(self) -> None:
        if not isinstance(self.supply, SupplyParams):
            raise InputTypeError(
                f"HydraulicParams.supply must be a SupplyParams, got {type(self.supply).__name__}"
            )
        acts = tuple(self.actuators)
        if not acts:
            raise InputError("HydraulicParams.actuators must hold at least one actuator")
        for i, a in enumerate(acts):
            if not isinstance(a, (CylinderParams, MotorParams)):
                raise InputTypeError(
                    f"HydraulicParams.actuators[{i}] must be CylinderParams or MotorParams, "
                    f"got {type(a).__name__}"
                )
        object.__setattr__(self, "actuators", acts)
        names = set(self.names())
        ranges: dict[str, tuple[float, float]] = {}
        for key, rng in dict(self.ranges).items():
            if key not in names:
                raise InputError(f"HydraulicParams.ranges: unknown parameter {key!r}")
            lo, hi = (float(v) for v in rng)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise InputError(
                    f"HydraulicParams.ranges[{key!r}] must be finite with low <= high, got {rng!r}"
                )
            ranges[key] = (lo, hi)
        for key in dict(self.sources):
            if key not in names:
                raise InputError(f"HydraulicParams.sources: unknown parameter {key!r}")
        object.__setattr__(self, "ranges", MappingProxyType(ranges))
        object.__setattr__(self, "sources", MappingProxyType(dict(self.sources)))

    def _owner(self, name: str) -> tuple[Any, str]:
        """The dataclass holding the parameter ``name`` (dotted) and its field name."""
        head, *path = str(name).split(".")
        if head == "supply":
            obj: Any = self.supply
        elif head.startswith("joint") and head[5:].isdigit():
            j = int(head[5:]) - 1
            if not 0 <= j < len(self.actuators):
                raise InputError(f"no actuator {head!r} in a set of {len(self.actuators)}")
            obj = self.actuators[j]
        else:
            raise InputError(f"unknown parameter {name!r}; expected 'supply.*' or 'jointN.*'")
        if not path:
            raise InputError(f"unknown parameter {name!r}: no field named")
        for part in path[:-1]:
            if part not in ("valve", "friction") or head == "supply":
                raise InputError(f"unknown parameter {name!r}")
            obj = getattr(obj, part)
        if path[-1] not in _numeric_fields(type(obj)):
            raise InputError(
                f"unknown parameter {name!r}; {type(obj).__name__} has "
                f"{sorted(_numeric_fields(type(obj)))}"
            )
        return obj, path[-1]

    def names(self) -> list[str]:
        """Dotted names of every numeric parameter, in file order (``"supply.bulk_modulus"``,
        ``"joint1.displacement"``, ``"joint1.valve.rated_voltage"``, ...)."""
        out = [f"supply.{k}" for k in _numeric_fields(SupplyParams)]
        for i, a in enumerate(self.actuators):
            head = f"joint{i + 1}"
            out += [f"{head}.{k}" for k in _numeric_fields(type(a))]
            out += [f"{head}.valve.{k}" for k in _numeric_fields(ValveParams)]
            out += [f"{head}.friction.{k}" for k in _numeric_fields(FrictionParams)]
        return out

    def value(self, name: str) -> float:
        """The value of the parameter ``name`` (dotted, e.g. ``"joint2.valve.rated_flow"``)."""
        obj, key = self._owner(name)
        return float(getattr(obj, key))

    def values(self) -> dict[str, float]:
        """Every numeric parameter by dotted name."""
        return {name: self.value(name) for name in self.names()}

    def with_values(
        self, changes: Mapping[str, float], *, outside_range: Literal["error", "warn"] = "error"
    ) -> HydraulicParams:
        """A validated variant with the parameters ``changes`` (dotted names) replaced.

        Each value is validated as :func:`load_params` validates the same value in a file:
        the field's own check (positive, finite, ...) and, for a parameter with a declared
        range in :attr:`ranges`, the range (a hand-built set has none).

        Parameters
        ----------
        changes : mapping of str to float
            New values by dotted name (:meth:`names`).
        outside_range : {"error", "warn"}
            A value outside its declared range: refused (default), or accepted with a
            :class:`~hedgedyn.errors.HedgedynWarning` naming it (an explicit request, the
            same as ``load_params(path, outside_range="warn")``).

        Ranges and sources are kept (the sources of changed values are marked as such).

        Raises
        ------
        hedgedyn.errors.InputError
            On an unknown name, an invalid value, or a value outside its declared range
            (naming it, its range and where the range comes from).
        """
        _check_outside_range(outside_range)
        if not isinstance(changes, Mapping):
            raise InputTypeError(
                f"changes must be a mapping of parameter names to values, got "
                f"{type(changes).__name__}"
            )
        supply, acts = self.supply, list(self.actuators)
        # the changes of one object are applied together, so that constraints between its
        # fields (F_c <= F_s) are checked on the final values, not on an intermediate mix
        tree: dict[str, dict[str, Any]] = {}
        for name, val in dict(changes).items():
            self._owner(name)  # validates the name
            head, *path = str(name).split(".")
            node = tree.setdefault(head, {})
            for part in path[:-1]:
                node = node.setdefault(part, {})
            node[path[-1]] = val
        for head, sub in tree.items():
            if head == "supply":
                supply = _replace_tree(supply, sub)
            else:
                j = int(head[5:]) - 1
                acts[j] = _replace_tree(acts[j], sub)
        sources = dict(self.sources)
        for name in changes:
            sources[name] = f"changed from {self.value(name)!r} by with_values"
        out = HydraulicParams(
            supply=supply, actuators=tuple(acts), ranges=dict(self.ranges), sources=sources
        )
        for name in changes:
            if name in self.ranges:
                _check_in_range(name, out.value(name), self.ranges[name], outside_range)
        return out


def symbolic_params(template: HydraulicParams, values: Mapping[str, Any]) -> HydraulicParams:
    """A copy of ``template`` whose numeric fields are ``values[name]`` (dotted names of
    :meth:`HydraulicParams.names`), **not validated**: for building CasADi expressions in
    which the parameters are symbols (the parametric plant of :mod:`hedgedyn.plant`).

    The values may be CasADi ``SX`` scalars; a name missing from ``values`` keeps the
    template's number. Never simulate such a set directly: numeric sets come from
    :func:`load_params` or :meth:`HydraulicParams.with_values`, which validate.
    """

    def build(obj: Any, prefix: str) -> Any:
        out = object.__new__(type(obj))
        for f in fields(obj):
            value = getattr(obj, f.name)
            if "unit" in f.metadata:
                value = values.get(f"{prefix}{f.name}", value)
            elif f.name in ("valve", "friction"):
                value = build(value, f"{prefix}{f.name}.")
            object.__setattr__(out, f.name, value)
        return out

    supply = build(template.supply, "supply.")
    acts = tuple(build(a, f"joint{i + 1}.") for i, a in enumerate(template.actuators))
    out = object.__new__(HydraulicParams)
    object.__setattr__(out, "supply", supply)
    object.__setattr__(out, "actuators", acts)
    object.__setattr__(out, "ranges", template.ranges)
    object.__setattr__(out, "sources", template.sources)
    return out


def _replace_tree(obj: Any, changes: Mapping[str, Any]) -> Any:
    """``dataclasses.replace`` of nested fields, each object once with all its changes
    (``{"valve": {"rated_flow": 1e-4}, "leakage": 1e-14}``)."""
    direct = {
        k: (_replace_tree(getattr(obj, k), v) if isinstance(v, Mapping) else v)
        for k, v in changes.items()
    }
    return replace(obj, **direct)


def _numeric_fields(cls: type) -> list[str]:
    return [f.name for f in fields(cls) if "unit" in f.metadata]


def default_params_path() -> Path:
    """Path of the default parameter TOML shipped in ``hedgedyn/data``.

    Returns
    -------
    pathlib.Path
        Absolute path of ``default_params.toml``.
    """
    return Path(str(resources.files("hedgedyn").joinpath("data", DEFAULT_PARAMS)))


_ENTRY_KEYS: Final = frozenset({"value", "unit", "source"})
_RANGE_KEY: Final = "range"


def _values(
    table: dict[str, Any],
    cls: type,
    where: str,
    meta: dict[str, Any],
) -> dict[str, float]:
    """Read the ``{value, unit, source[, range]}`` entries of ``table`` for the fields of
    ``cls``; put each source and range into ``meta`` under its dotted name."""
    spec = {f.name: f for f in fields(cls) if "unit" in f.metadata}
    out: dict[str, float] = {}
    for key, entry in table.items():
        if key not in spec:
            raise InputError(f"unknown parameter {where}.{key!r}; expected one of {sorted(spec)}")
        if not isinstance(entry, dict) or not (
            _ENTRY_KEYS <= set(entry) <= _ENTRY_KEYS | {_RANGE_KEY}
        ):
            raise InputError(
                f"parameter {where}.{key} must be a table with keys value, unit, source "
                f"(and optionally range); got {entry!r}"
            )
        unit = spec[key].metadata["unit"]
        if entry["unit"] not in unit.split(" | "):
            raise InputError(
                f"parameter {where}.{key} has unit {entry['unit']!r}; expected {unit!r}"
            )
        if not isinstance(entry["source"], str) or not entry["source"].strip():
            raise InputError(f"parameter {where}.{key} has no source")
        value = entry["value"]
        name = f"{where}.{key}"
        meta["sources"][name] = entry["source"]
        if _RANGE_KEY in entry:
            rng = entry[_RANGE_KEY]
            if (
                not isinstance(rng, list)
                or len(rng) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)
            ):
                raise InputError(
                    f"parameter {name} has range {rng!r}; expected [low, high] (two numbers)"
                )
            lo, hi = float(rng[0]), float(rng[1])
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                _check_in_range(name, value, (lo, hi), meta["outside_range"])
            meta["ranges"][name] = (lo, hi)
        out[key] = value
    missing = sorted(set(spec) - set(out))
    if missing:
        raise InputError(f"missing parameter(s) in {where}: {missing}")
    return out


def _only(table: dict[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise InputError(f"unknown key(s) {unknown} in {where}; expected {sorted(allowed)}")


def _actuator(
    table: dict[str, Any], where: str, meta: dict[str, Any]
) -> CylinderParams | MotorParams:
    kind = table.get("kind")
    cls: type[CylinderParams] | type[MotorParams]
    if kind == "cylinder":
        cls = CylinderParams
    elif kind == "motor":
        cls = MotorParams
    else:
        raise InputError(f"{where}.kind must be 'cylinder' or 'motor', got {kind!r}")
    sub = {"kind", "valve", "friction"}
    for key in ("valve", "friction"):
        if not isinstance(table.get(key), dict):
            raise InputError(f"{where} needs a [{where}.{key}] table")
    numbers = {k: v for k, v in table.items() if k not in sub}
    return cls(
        valve=ValveParams(**_values(table["valve"], ValveParams, f"{where}.valve", meta)),
        friction=FrictionParams(
            **_values(table["friction"], FrictionParams, f"{where}.friction", meta)
        ),
        **_values(numbers, cls, where, meta),
    )


def load_params(
    path: str | Path | None = None, *, outside_range: Literal["error", "warn"] = "error"
) -> HydraulicParams:
    """Load a hydraulic parameter set from a TOML file.

    Every numeric parameter is a table ``{ value = ..., unit = "...", source = "...",
    range = [low, high] }``; the unit must be the field's SI unit, the source must not be empty
    and the range (optional; every entry of the shipped file has one) must contain the value.
    Tables are ``[supply]`` and ``[joint1]``, ``[joint2]``, ... each with
    ``kind = "cylinder" | "motor"`` and the sub-tables ``[jointN.valve]`` and
    ``[jointN.friction]``.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        The TOML file; by default the set shipped with hedgedyn (:func:`default_params_path`).
    outside_range : {"error", "warn"}
        A value outside its own range: refused (default), or accepted with a
        :class:`~hedgedyn.errors.HedgedynWarning` naming it, the same rule as
        :meth:`HydraulicParams.with_values`.

    Returns
    -------
    HydraulicParams
        The validated parameters.

    Raises
    ------
    ValueError
        On an unknown or missing key (the message names it), a wrong unit, an empty source,
        an invalid value or a file that is not TOML.
    TypeError
        On a non-numeric value.
    hedgedyn.errors.DataNotFoundError
        If the file does not exist.
    """
    _check_outside_range(outside_range)
    file = default_params_path() if path is None else Path(path)
    try:
        raw = file.read_bytes()
        stamp = (*_loaded_key(file, raw), outside_range)
        data = tomllib.loads(raw.decode("utf-8")) if stamp not in _LOADED else {}
    except FileNotFoundError:
        raise DataNotFoundError(f"no parameter file {str(file)!r}") from None
    except IsADirectoryError:
        raise InputError(f"{str(file)!r} is a directory, not a parameter file") from None
    except PermissionError:
        raise InputError(f"parameter file {str(file)!r} cannot be read (permission)") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"parameter file {str(file)!r} is not a valid TOML file: {exc}") from None
    # a study loads the defaults once per plant: the parsed set is kept for the same bytes
    # (the sets are frozen, so sharing one is safe)
    if stamp in _LOADED:
        return _LOADED[stamp]
    joints = sorted(
        (k for k in data if k.startswith("joint")),
        key=lambda k: int(k[5:]) if k[5:].isdigit() else -1,
    )
    expected = [f"joint{i + 1}" for i in range(len(joints))]
    _only(data, {"supply", *expected}, file.name)
    if "supply" not in data:
        raise InputError(f"missing [supply] table in {file.name}")
    meta: dict[str, Any] = {"sources": {}, "ranges": {}, "outside_range": outside_range}
    supply = SupplyParams(**_values(data["supply"], SupplyParams, "supply", meta))
    acts = tuple(_actuator(data[name], name, meta) for name in expected)
    out = HydraulicParams(
        supply=supply, actuators=acts, ranges=meta["ranges"], sources=meta["sources"]
    )
    if outside_range == "error":  # a lenient load warns each time, so it is not kept
        _LOADED[stamp] = out
    return out


#: Parameter sets read by :func:`load_params`, by (path, SHA-256 of the file's bytes, rule).
_LOADED: dict[tuple[str, str, str], HydraulicParams] = {}


def _loaded_key(file: Path, raw: bytes) -> tuple[str, str]:
    return (str(file.resolve()), hashlib.sha256(raw).hexdigest())
