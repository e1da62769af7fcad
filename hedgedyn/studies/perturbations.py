r"""Scenarios beyond the nominal run: disturbances, sensor faults, parameter uncertainty.

The seed paper tests its controllers in one nominal run (section 5) but claims "anti-interference
and adaptive abilities" (abstract). This module describes the off-nominal conditions under which
that claim can be tested, as one frozen :class:`Scenario` per run, and turns a scenario into the
pieces :func:`hedgedyn.simulate` takes (:func:`build_run`):

external disturbance torques :math:`\tau_d` of Eq. (8)
    :class:`StepDisturbance`, :class:`SinusoidDisturbance` and :class:`BandLimitedNoise`
    (seeded white noise through a Butterworth low-pass, generated once on the sampling grid),
    each a callable ``t -> tau_d`` (N m, shape (4,)). Their sizes are fractions of each joint's
    stall torque :func:`stall_torque` (:math:`P_s D_m` or :math:`P_s A |J(\theta)|`).
angle-sensor faults
    :class:`SensorModel`: additive white Gaussian noise and quantisation to an encoder's
    resolution, a callable ``(t, q) -> q_measured``.
parameter uncertainty
    :func:`perturbed_params` scales the effective bulk modulus, seal friction, leakage and valve
    flow gain of the :class:`~hedgedyn.params.HydraulicParams`; :func:`scaled_rigid_body` scales
    the link masses and inertias of the Pinocchio model; :func:`perturbed_arm` combines both.
    The controllers keep the gains tuned on the nominal arm: the plant changes, the design does
    not.
the "side" case (Eq. 7) and an initial offset
    the arm starts at rest at :math:`\theta_{ref}(0) + \Delta\theta_0` instead of on the
    reference.

Each perturbation *family* of :data:`FAMILIES` lists the scenario fields it varies and their
ranges (:class:`Range`, each with its source or the reason it was assumed);
:func:`sample_family` draws scenarios from a family by Latin hypercube sampling
(:class:`scipy.stats.qmc.LatinHypercube`), deterministically from a seed.

Units are SI: rad, s, Hz, N m; "level" fields are dimensionless fractions of the stall torque.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn import paper
from hedgedyn._checks import real_number
from hedgedyn.dynamics import RigidBodyModel
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.hydraulic import ActuatorSet
from hedgedyn.params import (
    CylinderParams,
    FrictionParams,
    HydraulicParams,
    MotorParams,
    load_params,
)
from hedgedyn.plant import HydraulicArm
from hedgedyn.simulation.signals import (
    BandLimitedNoise,
    SensorModel,
    SinusoidDisturbance,
    StepDisturbance,
    joint_vector,
)

__all__ = [
    "DISTURBANCES",
    "FAMILIES",
    "Family",
    "Range",
    "RunInputs",
    "Scenario",
    "build_run",
    "perturbed_arm",
    "perturbed_params",
    "sample_family",
    "scaled_rigid_body",
    "stall_torque",
]

#: Kinds of external disturbance torque.
DISTURBANCES: Final[tuple[str, ...]] = ("none", "step", "sinusoid", "noise")
_N_JOINTS: Final[int] = 4


@dataclass(frozen=True, slots=True)
class Scenario:
    """Everything that makes one run differ from the nominal Table 1 run.

    The defaults are the nominal run. All fields are plain numbers, so a scenario is hashable,
    picklable and stored in the sweep table column by column (:meth:`to_dict`).
    """

    case: str = "top"
    """Trimming case, "top" (Eq. 6) or "side" (Eq. 7)."""
    disturbance: str = "none"
    """Kind of :math:`\\tau_d`: one of :data:`DISTURBANCES`."""
    disturbance_level: float = 0.0
    """Step or sinusoid amplitude, or noise standard deviation, as a fraction of each joint's
    stall torque :func:`stall_torque` at the reference's start (dimensionless, signed)."""
    disturbance_time: float = 0.0
    """Step time (s)."""
    disturbance_frequency: float = 0.0
    """Sinusoid frequency or noise bandwidth (Hz)."""
    disturbance_phase: float = 0.0
    """Sinusoid phase (rad)."""
    sensor_noise: float = 0.0
    """Angle-sensor noise standard deviation (rad)."""
    sensor_resolution: float = 0.0
    """Angle-sensor resolution (rad); 0: not quantised."""
    bulk_modulus_scale: float = 1.0
    """Factor on the effective bulk modulus."""
    mass_scale: float = 1.0
    """Factor on every link's mass and rotational inertia."""
    friction_scale: float = 1.0
    """Factor on the seal friction (static, Coulomb) and viscous damping of every actuator."""
    leakage_scale: float = 1.0
    """Factor on the internal leakage coefficient of every actuator."""
    valve_gain_scale: float = 1.0
    """Factor on the valves' rated flow, hence on the flow gain :math:`k_q` of Eq. (9)."""
    offset: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    """Initial offset from the reference's start (rad), per joint."""
    seed: int = 0
    """Seed of the noise generators."""

    def __post_init__(self) -> None:
        if self.case not in ("top", "side"):
            raise InputError(f"Scenario.case must be 'top' or 'side', got {self.case!r}")
        if self.disturbance not in DISTURBANCES:
            raise InputError(
                f"Scenario.disturbance must be one of {DISTURBANCES}, got {self.disturbance!r}"
            )
        for f in fields(self):
            if f.name in ("case", "disturbance", "offset", "seed"):
                continue
            v = real_number(getattr(self, f.name), f"Scenario.{f.name}")
            object.__setattr__(self, f.name, v)
        for name in ("sensor_noise", "sensor_resolution", "disturbance_time"):
            if getattr(self, name) < 0:
                raise InputError(f"Scenario.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.disturbance_frequency < 0:
            raise InputError(
                f"Scenario.disturbance_frequency must be >= 0 Hz, got {self.disturbance_frequency}"
            )
        if self.disturbance == "noise" and self.disturbance_frequency <= 0:
            raise InputError("Scenario.disturbance='noise' needs a bandwidth > 0 Hz")
        for name in (
            "bulk_modulus_scale",
            "mass_scale",
            "friction_scale",
            "leakage_scale",
            "valve_gain_scale",
        ):
            if getattr(self, name) <= 0 and name in ("bulk_modulus_scale", "mass_scale"):
                raise InputError(f"Scenario.{name} must be > 0, got {getattr(self, name)!r}")
            if getattr(self, name) < 0:
                raise InputError(f"Scenario.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.valve_gain_scale <= 0:
            raise InputError(f"Scenario.valve_gain_scale must be > 0, got {self.valve_gain_scale}")
        off = tuple(float(v) for v in joint_vector("Scenario.offset", self.offset))
        object.__setattr__(self, "offset", off)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise InputTypeError(f"Scenario.seed must be an integer, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def plant_scales(self) -> tuple[float, float, float, float, float]:
        """``(bulk_modulus, mass, friction, leakage, valve_gain)`` factors."""
        return (
            self.bulk_modulus_scale,
            self.mass_scale,
            self.friction_scale,
            self.leakage_scale,
            self.valve_gain_scale,
        )

    @property
    def nominal_plant(self) -> bool:
        """Whether the plant is the nominal arm (all factors 1)."""
        return all(s == 1.0 for s in self.plant_scales)

    def to_dict(self) -> dict[str, Any]:
        """Flat dict of the fields; the offset becomes ``offset_1`` .. ``offset_4``."""
        d = asdict(self)
        off = d.pop("offset")
        d.update({f"offset_{j + 1}": float(v) for j, v in enumerate(off)})
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Scenario:
        """Inverse of :meth:`to_dict` (extra keys are rejected)."""
        data = dict(d)
        off = tuple(data.pop(f"offset_{j + 1}", 0.0) for j in range(_N_JOINTS))
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InputError(f"unknown Scenario field(s) {unknown}; expected {sorted(names)}")
        return cls(**data, offset=off)


# ---------------------------------------------------------------------------- families
@dataclass(frozen=True, slots=True)
class Range:
    """The range a scenario field is sampled from, with its source."""

    low: float
    """Lower bound (in the field's unit)."""
    high: float
    """Upper bound."""
    unit: str
    """Unit of the field."""
    source: str
    """Where the range comes from (datasheet, textbook) or why it was assumed."""
    log: bool = False
    """Sample uniformly in ``log`` (for frequencies)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise InputError(f"Range needs finite low <= high, got {self.low!r}, {self.high!r}")
        if self.log and self.low <= 0:
            raise InputError(f"a log Range needs low > 0, got {self.low!r}")

    def map(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map uniform samples ``u`` in [0, 1) onto the range."""
        if self.log:
            lo, hi = math.log(self.low), math.log(self.high)
            return np.exp(lo + (hi - lo) * u)
        return self.low + (self.high - self.low) * u


@dataclass(frozen=True, slots=True)
class Family:
    """A perturbation family: fixed scenario fields plus sampled ones."""

    name: str
    """Name, e.g. ``"step"``."""
    description: str
    """One line for reports."""
    fixed: Mapping[str, Any] = field(default_factory=dict)
    """Scenario fields set to a constant."""
    ranges: Mapping[str, Range] = field(default_factory=dict)
    """Scenario fields drawn from ranges. ``disturbance_time`` is a fraction of ``t_final``;
    ``sensor_bits`` (bits per turn, rounded) sets ``sensor_resolution = 2 pi / 2**bits``;
    ``offset_j`` sets joint j's offset."""

    @property
    def dimension(self) -> int:
        """Number of sampled fields (0: a single deterministic scenario)."""
        return len(self.ranges)


_STALL = (
    "fraction of each joint's stall torque P_s D_m or P_s A |J| (2546, 5363, 4230, 560 N m at "
    "the start of Eq. 6 with the default parameters)"
)

#: The perturbation families of a robustness sweep, by name.
FAMILIES: Final[dict[str, Family]] = {
    f.name: f
    for f in (
        Family("nominal", "the Table 1 run (top, Eq. 6), no perturbation"),
        Family("side", "the side-trimming case (Eq. 7), no perturbation", fixed={"case": "side"}),
        Family(
            "step",
            "step disturbance torque on every joint",
            fixed={"disturbance": "step"},
            ranges={
                "disturbance_level": Range(
                    -0.10,
                    0.10,
                    "1",
                    f"assumed: up to 10 % {_STALL}; at the 2.5 m reach 10 % of the boom's "
                    "5.4 kN m is a 210 N force at the blade, the order of a branch caught in "
                    "the cutter bar",
                ),
                "disturbance_time": Range(
                    0.1,
                    0.6,
                    "t_final",
                    "assumed: while the arm is moving (the quintic of Eq. 6 lasts the 10 s run)",
                ),
            },
        ),
        Family(
            "sinusoid",
            "sinusoidal disturbance torque on every joint",
            fixed={"disturbance": "sinusoid"},
            ranges={
                "disturbance_level": Range(
                    0.0, 0.05, "1", f"assumed: up to 5 % {_STALL}, half the step's largest size"
                ),
                "disturbance_frequency": Range(
                    0.5,
                    5.0,
                    "Hz",
                    "assumed: the band of tractor ride vibration (pitch and bounce on the "
                    "tyres, below 5 Hz) that reaches the arm through its base",
                    log=True,
                ),
                "disturbance_phase": Range(0.0, 2.0 * math.pi, "rad", "uniform phase"),
            },
        ),
        Family(
            "noise",
            "band-limited noise torque on every joint",
            fixed={"disturbance": "noise"},
            ranges={
                "disturbance_level": Range(
                    0.0, 0.05, "1", f"assumed: standard deviation up to 5 % {_STALL}"
                ),
                "disturbance_frequency": Range(
                    2.0,
                    20.0,
                    "Hz",
                    "assumed: cutting and contact forces of foliage, from below to above the "
                    "closed loops' bandwidths (a few Hz)",
                    log=True,
                ),
            },
        ),
        Family(
            "sensor",
            "angle-sensor noise and quantisation",
            ranges={
                "sensor_noise": Range(
                    0.0,
                    2.0e-3,
                    "rad",
                    "assumed: up to 0.11 deg, the accuracy class of MEMS inclinometers and "
                    "potentiometers on mobile machines",
                ),
                "sensor_bits": Range(
                    10.0,
                    16.0,
                    "bits/turn",
                    "assumed: 10-16 bit absolute encoders (6.1e-3 to 9.6e-5 rad resolution)",
                ),
            },
        ),
        Family(
            "parameters",
            "uncertain bulk modulus, link masses, friction, leakage and valve gain",
            ranges={
                "bulk_modulus_scale": Range(
                    0.5,
                    2.0,
                    "1",
                    "0.35-1.38 GPa about the default 0.69 GPa: Merritt 1967 ch. 2 (entrained "
                    "air and hoses lower the effective value) to Jelali & Kroll 2003 (pure "
                    "mineral oil 1.4-1.6 GPa)",
                ),
                "mass_scale": Range(
                    0.8,
                    1.3,
                    "1",
                    "assumed: -20 % (lighter tool) to +30 % (heavier tool, cuttings on the "
                    "cutter bar) on the URDF's masses, which the paper does not give",
                ),
                "friction_scale": Range(
                    0.5,
                    2.0,
                    "1",
                    "assumed: seal friction halves or doubles with oil temperature, pressure "
                    "and wear (the defaults are themselves assumed, params TOML)",
                ),
                "leakage_scale": Range(
                    0.5,
                    3.0,
                    "1",
                    "assumed: internal leakage grows severalfold as seals wear",
                ),
                "valve_gain_scale": Range(
                    0.8,
                    1.2,
                    "1",
                    "assumed: twice the +-10 % rated-flow tolerance usual in servo-valve "
                    "catalogues, for temperature and wear",
                ),
            },
        ),
        Family(
            "offset",
            "initial offset from the reference's start",
            ranges={
                f"offset_{j + 1}": Range(
                    -0.05,
                    0.05,
                    "rad",
                    "assumed: +-2.9 deg, an imperfect return to the start pose; inside the "
                    "0.1 rad margins of the cylinders' ranges (params TOML theta_min/max)",
                )
                for j in range(_N_JOINTS)
            },
        ),
    )
}


def _family(name: str) -> Family:
    try:
        return FAMILIES[name]
    except KeyError:
        raise InputError(
            f"unknown perturbation family {name!r}; expected one of {list(FAMILIES)}"
        ) from None


def sample_family(
    family: str, n: int, *, seed: int = 0, t_final: float = 10.0, case: str = "top"
) -> list[Scenario]:
    """Draw ``n`` scenarios of a family by Latin hypercube sampling.

    A family without ranges ("nominal", "side") is one deterministic scenario: the list has one
    element whatever ``n`` is. Each scenario gets its own noise seed, derived from ``seed`` and
    the family's name by :class:`numpy.random.SeedSequence`.

    Parameters
    ----------
    family : str
        A key of :data:`FAMILIES`.
    n : int
        Number of samples, >= 1.
    seed : int
        Seed of the Latin hypercube and of the noise seeds.
    t_final : float
        Run length (s); ``disturbance_time`` is drawn as a fraction of it.
    case : {"top", "side"}
        The case of families that do not fix one.

    Returns
    -------
    list of Scenario
    """
    from scipy.stats import qmc

    fam = _family(family)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"n must be a positive integer, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    t_final = real_number(t_final, "t_final")
    base: dict[str, Any] = {"case": case, **fam.fixed}
    key = [int(seed), *fam.name.encode()]
    if fam.dimension == 0:
        return [Scenario(**base, seed=int(np.random.SeedSequence(key).generate_state(1)[0]))]
    names = list(fam.ranges)
    lhs = qmc.LatinHypercube(d=len(names), seed=np.random.default_rng(key))
    u = lhs.random(int(n))
    seeds = np.random.SeedSequence([*key, 1]).generate_state(int(n))
    out = []
    for i in range(int(n)):
        values = {name: float(fam.ranges[name].map(u[i, k])) for k, name in enumerate(names)}
        fields_ = dict(base)
        offsets = [0.0] * _N_JOINTS
        for name, v in values.items():
            if name == "disturbance_time":
                fields_[name] = v * t_final
            elif name == "sensor_bits":
                fields_["sensor_resolution"] = 2.0 * math.pi / 2.0 ** round(v)
            elif name.startswith("offset_"):
                offsets[int(name[7:]) - 1] = v
            else:
                fields_[name] = v
        out.append(Scenario(**fields_, offset=tuple(offsets), seed=int(seeds[i])))
    return out


# ---------------------------------------------------------------------------- plant
def perturbed_params(
    params: HydraulicParams,
    *,
    bulk_modulus: float = 1.0,
    friction: float = 1.0,
    leakage: float = 1.0,
    valve_gain: float = 1.0,
) -> HydraulicParams:
    """Scale hydraulic parameters (factors, 1 = unchanged).

    ``bulk_modulus`` scales ``SupplyParams.bulk_modulus``; ``friction`` the static and
    Coulomb friction and the viscous damping of every actuator; ``leakage`` every actuator's
    internal leakage; ``valve_gain`` every valve's rated flow (so the flow gain :math:`k_q`,
    not :math:`k_c`).

    Raises
    ------
    ValueError
        If a factor is not finite, or makes a parameter invalid (e.g. a zero bulk modulus).
    """
    b = real_number(bulk_modulus, "bulk_modulus")
    fr = real_number(friction, "friction")
    lk = real_number(leakage, "leakage")
    vg = real_number(valve_gain, "valve_gain")
    if not isinstance(params, HydraulicParams):
        raise InputTypeError(f"params must be HydraulicParams, got {type(params).__name__}")
    supply = replace(params.supply, bulk_modulus=params.supply.bulk_modulus * b)
    acts: list[CylinderParams | MotorParams] = []
    for a in params.actuators:
        f: FrictionParams = a.friction
        friction_p = replace(f, static=f.static * fr, coulomb=f.coulomb * fr)
        valve = replace(a.valve, rated_flow=a.valve.rated_flow * vg)
        acts.append(
            replace(
                a,
                friction=friction_p,
                valve=valve,
                leakage=a.leakage * lk,
                viscous_damping=a.viscous_damping * fr,
            )
        )
    return HydraulicParams(supply=supply, actuators=tuple(acts))


def scaled_rigid_body(rigid_body: Any, mass_scale: float) -> Any:
    """A copy of a :class:`~hedgedyn.dynamics.RigidBodyModel` with every link's mass and
    rotational inertia multiplied by ``mass_scale`` (centres of mass unchanged).

    :math:`M(q)` and :math:`G(q)` scale by exactly the same factor (both are linear in the link
    inertias), which ``tests/test_perturbations.py`` checks with Pinocchio.
    """
    import pinocchio as pin

    s = real_number(mass_scale, "mass_scale")
    if s <= 0:
        raise InputError(f"mass_scale must be > 0, got {mass_scale!r}")
    model = pin.Model(rigid_body.pinocchio_model)
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        model.inertias[i] = pin.Inertia(
            inertia.mass * s, np.array(inertia.lever), np.array(inertia.inertia) * s
        )
    return RigidBodyModel(model, source=f"{rigid_body!r} with masses x {s:g}")


def perturbed_arm(
    scenario: Scenario,
    *,
    params: HydraulicParams | None = None,
    cylinder_model: str = "load-pressure",
    valve_model: str | None = None,
) -> Any:
    """The :class:`~hedgedyn.plant.HydraulicArm` with the scenario's parameter factors.

    Parameters
    ----------
    scenario : Scenario
    params : HydraulicParams, optional
        Nominal parameters (the shipped defaults if omitted).
    cylinder_model, valve_model : str, optional
        The actuator models, as in :meth:`hedgedyn.plant.HydraulicArm.default` (by default
        the load-pressure cylinder with the linear valve).
    """
    hp = load_params() if params is None else params
    hp = perturbed_params(
        hp,
        bulk_modulus=scenario.bulk_modulus_scale,
        friction=scenario.friction_scale,
        leakage=scenario.leakage_scale,
        valve_gain=scenario.valve_gain_scale,
    )
    rb = RigidBodyModel.from_urdf()
    if scenario.mass_scale != 1.0:
        rb = scaled_rigid_body(rb, scenario.mass_scale)
    if valve_model is None:
        valve_model = "orifice" if cylinder_model == "two-chamber" else "linear"
    acts = ActuatorSet.from_params(
        hp,
        cylinder_model=cylinder_model,  # type: ignore[arg-type]
        valve_model=valve_model,  # type: ignore[arg-type]
    )
    return HydraulicArm(rb, acts, params=hp)


def stall_torque(plant: Any, q: ArrayLike) -> NDArray[np.float64]:
    r"""Stall torque of each joint's actuator at ``q`` (N m, shape (4,)).

    :math:`P_s D_m` for a motor, :math:`P_s A |J(\theta)|` for a cylinder (Eq. 11's
    :math:`J = \mathrm{d}y/\mathrm{d}\theta`): the largest torque the supply pressure can
    hold. The scale of the disturbance levels.
    """
    qv = joint_vector("q", q)
    ps = plant.params.supply.supply_pressure
    out = np.empty(_N_JOINTS)
    for i, (a, p) in enumerate(
        zip(plant.actuators.actuators, plant.params.actuators, strict=True)
    ):
        if p.kind == "motor":
            out[i] = ps * p.displacement
        else:
            out[i] = ps * p.piston_area * abs(float(a.jacobian(qv[i])))
    return out


@dataclass(frozen=True, slots=True, eq=False)
class RunInputs:
    """What :func:`hedgedyn.simulate` needs for one scenario (:func:`build_run`)."""

    plant: Any
    """The (perturbed) :class:`~hedgedyn.plant.HydraulicArm`."""
    reference: Any
    """The case's reference :math:`q_{ref}(t)`."""
    x0: NDArray[np.float64]
    """Initial state: at rest at the reference's start plus the offset."""
    disturbance: Any
    """``t -> tau_d`` or None."""
    measurement: Any
    """``(t, q) -> q_measured`` or None."""


def build_run(
    scenario: Scenario,
    *,
    t_final: float,
    dt: float = 1e-3,
    plant: Any = None,
    nominal: Any = None,
) -> RunInputs:
    """Turn a scenario into the plant, reference, initial state, disturbance and sensor.

    Parameters
    ----------
    scenario : Scenario
    t_final, dt : float
        Run length and sampling period (s): the noise is generated on this grid.
    plant : HydraulicArm, optional
        The arm to simulate; :func:`perturbed_arm` of the scenario if omitted. Pass it to reuse
        a built arm (it must match the scenario's factors).
    nominal : HydraulicArm, optional
        The nominal arm, whose stall torques scale the disturbance; ``plant`` if omitted and
        the scenario's plant is nominal, else :meth:`HydraulicArm.default`.

    Raises
    ------
    ValueError
        If the arm cannot be held at the offset start (a holding voltage beyond the rating).
    """
    arm = perturbed_arm(scenario) if plant is None else plant
    if nominal is None:
        nominal = arm if scenario.nominal_plant else HydraulicArm.default()
    ref = paper.reference(scenario.case)
    x0, _ = arm.equilibrium(ref.q0 + np.asarray(scenario.offset))
    scale = stall_torque(nominal, ref.q0) * scenario.disturbance_level
    dist: Any = None
    if scenario.disturbance == "step":
        dist = StepDisturbance(scale, scenario.disturbance_time)
    elif scenario.disturbance == "sinusoid":
        dist = SinusoidDisturbance(
            scale, scenario.disturbance_frequency, scenario.disturbance_phase
        )
    elif scenario.disturbance == "noise":
        dist = BandLimitedNoise(
            np.abs(scale),
            scenario.disturbance_frequency,
            t_final=t_final,
            dt=dt,
            seed=scenario.seed,
        )
    meas: Any = None
    if scenario.sensor_noise > 0 or scenario.sensor_resolution > 0:
        meas = SensorModel(
            scenario.sensor_noise,
            scenario.sensor_resolution,
            t_final=t_final,
            dt=dt,
            seed=scenario.seed,
        )
    return RunInputs(plant=arm, reference=ref, x0=x0, disturbance=dist, measurement=meas)
