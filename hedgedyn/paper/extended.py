r"""Table 1 extended with model-based controllers, and the same controllers under model error.

The seed paper compares three PID variants. :func:`run_extended` adds the two model-based
controllers of :mod:`hedgedyn.control` -- the flatness-based feedforward with the base PID as
feedback (``"FF+PID"``, :mod:`hedgedyn.control.feedforward`) and the nonlinear MPC
(``"NMPC"``, :mod:`hedgedyn.control.mpc`) -- on the same case, plant, initial state and
sampling, which says how close each PID variant comes to the best tracking this arm allows.

:func:`run_model_error` runs the same controllers, *designed on the nominal model*, on plants
and signals that differ from it (:data:`MODEL_ERRORS`): link masses :math:`\pm 20\,\%`,
leakage and bulk modulus at the ends of their documented ranges
(:data:`hedgedyn.studies.perturbations.FAMILIES` ``["parameters"]``), angle-sensor noise and
a torque step. The perturbed plants are built by the caller (``plant_for``), e.g. with
:func:`hedgedyn.studies.perturbations.perturbed_arm`: the paper layer does not import the
studies layer (the package's layers import only those above them); ``hedgedyn table1
--extended`` does exactly that.

What a user can do by hand::

    arm = hd.HydraulicArm.default()
    ctrl = hd.paper.extended_controller("FF+PID", arm, case="top")
    res = hd.simulate(arm, ctrl, hd.paper.reference("top"), x0=hd.paper.initial_state("top", arm))
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from hedgedyn._io import fit_lines
from hedgedyn.control import PID
from hedgedyn.control.feedforward import FeedforwardPID
from hedgedyn.control.mpc import MPCSettings, NonlinearMPC
from hedgedyn.control.tuning import Tuned
from hedgedyn.errors import InputError, InputTypeError, SimulationError
from hedgedyn.paper.anfis import DEFAULT_SOURCE
from hedgedyn.paper.cases import base_gains, check_case, initial_state, reference
from hedgedyn.paper.controllers import controller
from hedgedyn.paper.data import CONTROLLERS, DT, T_FINAL
from hedgedyn.paper.table1 import accuracy_lines, accuracy_to_json
from hedgedyn.plant import HydraulicArm
from hedgedyn.simulation import ENGINES, SimulationResult, simulate
from hedgedyn.simulation.accuracy import RTOL, format_metric, resolve
from hedgedyn.simulation.metrics import MetricError
from hedgedyn.simulation.signals import SensorModel, StepDisturbance

__all__ = [
    "EXTENDED_CONTROLLERS",
    "MODEL_BASED",
    "MODEL_ERRORS",
    "ExtendedTable",
    "ModelError",
    "ModelErrorTable",
    "extended_controller",
    "extended_to_json",
    "format_extended",
    "format_model_error",
    "model_error_to_json",
    "run_extended",
    "run_model_error",
]

#: The model-based controllers this module adds to Table 1.
MODEL_BASED: Final[tuple[str, ...]] = ("FF+PID", "NMPC")
#: Table 1's controllers, then the model-based ones: the columns of the extended table.
EXTENDED_CONTROLLERS: Final[tuple[str, ...]] = (*CONTROLLERS, *MODEL_BASED)


def extended_controller(
    name: str,
    model: HydraulicArm,
    *,
    case: str = "top",
    tuned: Tuned | None = None,
    anfis_source: str = DEFAULT_SOURCE,
    anfis_data_dir: Any = None,
    mpc_settings: MPCSettings | None = None,
) -> Any:
    """A controller of the extended table, designed on ``model``.

    Parameters
    ----------
    name : {"PID", "FPID", "ANFIS-PID", "FF+PID", "NMPC"}
    model : HydraulicArm
        The design model: the nominal arm (its rated voltages, base gains, inverse, DAE).
    case : {"top", "side"}
        The reference the controller is designed for (FF+PID and NMPC need it; the PIDs take
        their base gains from it).
    tuned : Tuned, optional
        Precomputed :func:`~hedgedyn.paper.base_gains` of ``model`` and ``case``.
    anfis_source, anfis_data_dir
        As for :func:`hedgedyn.paper.controller`.
    mpc_settings : MPCSettings, optional
        The NMPC's settings (:class:`~hedgedyn.control.mpc.MPCSettings` defaults).

    Returns
    -------
    Controller
        ``"FF+PID"``: :class:`~hedgedyn.control.feedforward.FeedforwardPID` with the case's
        tuned PID as feedback; ``"NMPC"``: :class:`~hedgedyn.control.mpc.NonlinearMPC`
        sampled at :data:`~hedgedyn.paper.data.DT`; the others as
        :func:`hedgedyn.paper.controller`.
    """
    if name not in EXTENDED_CONTROLLERS:
        raise InputError(f"controller must be one of {EXTENDED_CONTROLLERS}, got {name!r}")
    case = check_case(case)
    tuned = base_gains(case, model) if tuned is None else tuned  # type: ignore[arg-type]
    if name in CONTROLLERS:
        return controller(
            name,
            model,
            case=case,  # type: ignore[arg-type]
            tuned=tuned,
            anfis_source=anfis_source,
            anfis_data_dir=anfis_data_dir,
        )
    ref = reference(case)  # type: ignore[arg-type]
    if name == "FF+PID":
        pid = PID(gains=tuned.gains, dt=DT, u_max=model.rated_voltage, name="PID")
        return FeedforwardPID(model, ref, pid, name="FF+PID")
    return NonlinearMPC(model, ref, dt=DT, settings=mpc_settings, name="NMPC")


def _check_names(names: Sequence[str]) -> tuple[str, ...]:
    out = tuple(names)
    unknown = [n for n in out if n not in EXTENDED_CONTROLLERS]
    if unknown:
        raise InputError(f"unknown controller(s) {unknown}; expected {EXTENDED_CONTROLLERS}")
    return out


def _engine_for(name: str, engine: str) -> str:
    # the NMPC is a Python step calling IPOPT: the sampled engine only
    return "sampled" if name == "NMPC" else engine


# ---------------------------------------------------------------------------- Table 1
@dataclass(frozen=True, slots=True)
class ExtendedTable:
    """The runs behind the extended Table 1 of one case."""

    case: str
    """Trimming case."""
    runs: dict[str, SimulationResult]
    """Finished runs by controller name."""
    wall_times: dict[str, float]
    """Wall-clock time of each run (s); not deterministic (the machine's load)."""
    engines: dict[str, str]
    """The engine each controller ran on."""
    nmpc_timing: Mapping[str, float] | None = None
    """:meth:`NonlinearMPC.timing` of the NMPC's run, if it ran."""
    failed: dict[str, str] = field(default_factory=dict)
    """Controllers whose run failed, with the message."""
    parameters: dict[str, Any] = field(default_factory=dict)
    """Case, run and design settings."""


def run_extended(
    case: str = "top",
    controllers: Sequence[str] = EXTENDED_CONTROLLERS,
    *,
    plant: HydraulicArm | None = None,
    engine: str = "sampled",
    t_final: float = T_FINAL,
    anfis_source: str = DEFAULT_SOURCE,
    anfis_data_dir: Any = None,
    mpc_settings: MPCSettings | None = None,
    on_run: Callable[[str, float], None] | None = None,
    accuracy: float | None = RTOL,
) -> ExtendedTable:
    """Run the extended Table 1 on the nominal arm.

    Parameters
    ----------
    case : {"top", "side"}
    controllers : sequence of str
        Names from :data:`EXTENDED_CONTROLLERS` (the NMPC costs about a minute or two per
        10 s run on a 2-core machine; leave it out for a quick table).
    plant : HydraulicArm, optional
        The nominal arm (also the design model); :meth:`HydraulicArm.default` if omitted.
    engine : {"sampled", "rk4", "continuous"}
        The engine of the PIDs and FF+PID (default ``"sampled"``, Table 1's); the NMPC always
        runs on ``"sampled"``.
    t_final : float
        Simulated time (s).
    on_run : callable, optional
        Called as ``on_run(name, seconds)`` after each run (progress reports).
    accuracy : float or None
        Target relative integration error of every MAE and RMSE (1 % by default), as for
        :func:`hedgedyn.paper.run_table1`: each run is checked and tightened by
        :func:`hedgedyn.simulation.accuracy.resolve` (the reported wall time includes the
        check runs); None: unchecked.
    """
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, got {engine!r}")
    names = _check_names(controllers)
    arm = HydraulicArm.default() if plant is None else plant
    case = check_case(case)
    tuned = base_gains(case, arm)  # type: ignore[arg-type]
    ref = reference(case)  # type: ignore[arg-type]
    x0 = initial_state(case, arm)  # type: ignore[arg-type]
    runs: dict[str, SimulationResult] = {}
    walls: dict[str, float] = {}
    engines: dict[str, str] = {}
    failed: dict[str, str] = {}
    timing = None
    for name in names:
        ctrl = extended_controller(
            name,
            arm,
            case=case,
            tuned=tuned,
            anfis_source=anfis_source,
            anfis_data_dir=anfis_data_dir,
            mpc_settings=mpc_settings,
        )
        eng = engines[name] = _engine_for(name, engine)
        start = time.perf_counter()
        run = functools.partial(
            simulate, arm, ctrl, ref, t_final=t_final, dt=DT, x0=x0, engine=eng
        )
        try:
            runs[name] = run() if accuracy is None else resolve(run, engine=eng, rtol=accuracy)
        except SimulationError as exc:
            failed[name] = str(exc)
        walls[name] = time.perf_counter() - start
        if name == "NMPC" and name in runs:
            timing = dict(ctrl.timing())
        if on_run is not None:
            on_run(name, walls[name])
    settings = mpc_settings or MPCSettings()
    return ExtendedTable(
        case=case,
        runs=runs,
        wall_times=walls,
        engines=engines,
        nmpc_timing=timing,
        failed=failed,
        parameters={
            "dt": DT,
            "t_final": float(t_final),
            "engine": engine,
            "accuracy": accuracy,
            "gains": tuned.gains.as_array().tolist(),
            "nmpc": {
                "period": settings.period,
                "horizon": settings.horizon,
                "degree": settings.degree,
                "solver": "ipopt",
            },
        },
    )


_BARS = "; +-: estimated integration error; '<=': a bound (error not below 1 % of the value)"


def _cell(res: SimulationResult | None, key: str, j: int, rtol: float) -> str:
    if res is None:
        return "failed"
    value = float(getattr(res.metrics(), key)[j])
    if res.metric_error is None:
        return f"{value:.3e}"
    return format_metric(value, float(getattr(res.metric_error, key)[j]), rtol=rtol)


def _upper(
    runs: Mapping[str, SimulationResult], rtol: float
) -> tuple[dict[str, NDArray[np.float64]], dict[str, NDArray[np.bool_]]]:
    """Each run's MAE, its bound (value + error) where the error is not below ``rtol`` of
    it, and where that is so."""
    value, bound = {}, {}
    for n, r in runs.items():
        m, e = r.metrics(), r.metric_error
        unresolved = (
            np.zeros(m.mae.shape, bool) if e is None else ~e.resolved(m, rtol=rtol, names=("mae",))
        )
        value[n] = np.where(unresolved, m.mae + (0.0 if e is None else e.mae), m.mae)
        bound[n] = unresolved
    return value, bound


def format_extended(result: ExtendedTable) -> str:
    """The extended Table 1: MAE and RMSE per joint, each controller's MAE as a multiple of
    the best one, run times and the NMPC's solve times."""
    names = [n for n in EXTENDED_CONTROLLERS if n in result.runs or n in result.failed]
    p = result.parameters
    lines = [
        f"Table 1 extended -- case {result.case!r}, {p['t_final']:g} s at {DT * 1e3:g} ms, "
        "from rest on the reference; every controller designed and run on the nominal model",
        "",
    ]
    rtol = p.get("accuracy") or RTOL
    head = f"{'joint':>5} | " + " | ".join(f"{n:>16}" for n in names)
    ratio_head = f"{'joint':>5} | " + " | ".join(f"{n:>10}" for n in names)
    for key, label in (("mae", "MAE (rad)"), ("rmse", "RMSE (rad)")):
        lines += [label + _BARS, head, "-" * len(head)]
        for j in range(4):
            cells = [f"{_cell(result.runs.get(n), key, j, rtol):>16}" for n in names]
            lines.append(f"{j + 1:>5} | " + " | ".join(cells))
        lines.append("")
    if result.runs:
        value, bound = _upper(result.runs, rtol)
        best_of = {j: min(value, key=lambda n, j=j: value[n][j]) for j in range(4)}
        lines += [
            "MAE / best MAE of the joint (1 = the best tracking found on this arm; a bound "
            "'<=' counts as its value: '>=' marks a ratio to a bound)",
            ratio_head,
            "-" * len(ratio_head),
        ]
        for j in range(4):
            b = best_of[j]
            cells = []
            for n in names:
                if n not in value:
                    cells.append(f"{'-':>10}")
                    continue
                ratio = f"{value[n][j] / value[b][j]:.3g}"
                if n != b and bound[b][j] and not bound[n][j]:
                    ratio = ">=" + ratio
                cells.append(f"{ratio:>10}")
            lines.append(f"{j + 1:>5} | " + " | ".join(cells))
        lines.append("")
    lines += accuracy_lines(result.runs, rtol=rtol)
    lines.append(
        "run time (s, this machine, not deterministic; with the check runs): "
        + ", ".join(
            f"{n} {result.wall_times[n]:.2f} ({result.engines[n]})"
            for n in names
            if n in result.wall_times
        )
    )
    t = result.nmpc_timing
    if t:
        lines.append(
            f"NMPC solve time per step: median {t['median'] * 1e3:.1f} ms, worst "
            f"{t['worst'] * 1e3:.1f} ms, against a control period of {t['period'] * 1e3:g} ms "
            f"({100 * t['real_time_fraction']:.0f} % of {int(t['solves'])} solves within it; "
            f"{int(t['failed'])} not converged); median {t['iterations_median']:g} IPOPT "
            "iterations"
        )
    for n, reason in result.failed.items():
        lines.append(f"{n}: FAILED -- {reason}")
    return "\n".join(fit_lines(lines))


def extended_to_json(result: ExtendedTable) -> dict[str, Any]:
    """The extended table as a JSON-ready dict (timings under ``"timing"``)."""
    out: dict[str, Any] = {"case": result.case, "parameters": dict(result.parameters)}
    for n, r in result.runs.items():
        m = r.metrics()
        out[n] = {
            "mae": m.mae.tolist(),
            "rmse": m.rmse.tolist(),
            "max_error": m.max_error.tolist(),
            "engine": result.engines[n],
            **accuracy_to_json(r, rtol=result.parameters.get("accuracy") or RTOL),
        }
    for n, reason in result.failed.items():
        out[n] = {"status": "failed", "reason": reason, "engine": result.engines[n]}
    out["timing"] = {
        "wall_time": dict(result.wall_times),
        "nmpc": dict(result.nmpc_timing) if result.nmpc_timing else None,
    }
    return out


# ---------------------------------------------------------------------------- model error
@dataclass(frozen=True, slots=True)
class ModelError:
    """One way the plant or its signals differ from the design model."""

    name: str
    """Short label."""
    description: str
    """What differs, with the source of the value."""
    mass_scale: float = 1.0
    """Factor on every link's mass and inertia
    (:func:`hedgedyn.studies.perturbations.scaled_rigid_body`)."""
    leakage_scale: float = 1.0
    """Factor on every actuator's internal leakage."""
    bulk_modulus_scale: float = 1.0
    """Factor on the effective bulk modulus."""
    sensor_noise: float = 0.0
    """Standard deviation (rad) of white noise on the measured angles."""
    step_level: float = 0.0
    """Torque step on every joint, as a fraction of its stall torque at the reference's
    start (:math:`P_s A |J|` or :math:`P_s D_m`)."""
    step_time: float = 3.0
    """Time of the torque step (s)."""

    def __post_init__(self) -> None:
        for name in ("mass_scale", "leakage_scale", "bulk_modulus_scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"ModelError.{name} must be positive, got {v!r}")
        if not (math.isfinite(self.sensor_noise) and self.sensor_noise >= 0):
            raise InputError(f"ModelError.sensor_noise must be >= 0, got {self.sensor_noise!r}")
        if not (math.isfinite(self.step_level) and self.step_time >= 0):
            raise InputError("ModelError.step_level must be finite and step_time >= 0")

    @property
    def plant_scales(self) -> dict[str, float]:
        """The factors as keyword arguments of
        :class:`hedgedyn.studies.perturbations.Scenario`."""
        return {
            "mass_scale": self.mass_scale,
            "leakage_scale": self.leakage_scale,
            "bulk_modulus_scale": self.bulk_modulus_scale,
        }

    @property
    def nominal_plant(self) -> bool:
        """Whether the plant is the design model itself."""
        return all(v == 1.0 for v in self.plant_scales.values())


_PARAMS = "hedgedyn.studies.perturbations.FAMILIES['parameters']"
#: The scenarios of the model-error table.
MODEL_ERRORS: Final[tuple[ModelError, ...]] = (
    ModelError("nominal", "the design model itself"),
    ModelError("mass -20%", "link masses and inertias x 0.8", mass_scale=0.8),
    ModelError("mass +20%", "link masses and inertias x 1.2", mass_scale=1.2),
    ModelError("leakage x0.5", f"internal leakage x 0.5, low end of {_PARAMS}", leakage_scale=0.5),
    ModelError(
        "leakage x3",
        f"internal leakage x 3, high end of {_PARAMS} (worn seals)",
        leakage_scale=3.0,
    ),
    ModelError(
        "bulk x0.5",
        f"effective bulk modulus x 0.5 (0.35 GPa, entrained air), low end of {_PARAMS}",
        bulk_modulus_scale=0.5,
    ),
    ModelError(
        "bulk x2",
        f"effective bulk modulus x 2 (1.38 GPa, pure oil), high end of {_PARAMS}",
        bulk_modulus_scale=2.0,
    ),
    ModelError(
        "sensor noise",
        "white noise of 2e-3 rad on the angles, the high end of "
        "hedgedyn.studies.perturbations.FAMILIES['sensor'] (seed 0)",
        sensor_noise=2e-3,
    ),
    ModelError(
        "torque step",
        "+10 % of each joint's stall torque from t = 3 s, the high end of "
        "hedgedyn.studies.perturbations.FAMILIES['step']",
        step_level=0.10,
        step_time=3.0,
    ),
)


def _stall_torque(arm: HydraulicArm, q: NDArray[np.float64]) -> NDArray[np.float64]:
    # P_s A |J(q)| (a motor: A = D_m, J = 1), the torque the supply pressure can hold
    return np.array(
        [
            a.supply.supply_pressure * a.effective_area * abs(float(a.jacobian(q[i])))
            for i, a in enumerate(arm.actuators.actuators)
        ]
    )


@dataclass(frozen=True, slots=True)
class ModelErrorTable:
    """The runs of the model-error table of one case: MAE per scenario and controller."""

    case: str
    """Trimming case."""
    errors: tuple[ModelError, ...]
    """The scenarios, in order."""
    controllers: tuple[str, ...]
    """The controllers, in order."""
    mae: dict[tuple[str, str], NDArray[np.float64]]
    """MAE per joint (rad) by (scenario name, controller name)."""
    rmse: dict[tuple[str, str], NDArray[np.float64]]
    """RMSE per joint (rad), same keys."""
    failed: dict[tuple[str, str], str] = field(default_factory=dict)
    """Runs that failed, with the message."""
    wall_times: dict[tuple[str, str], float] = field(default_factory=dict)
    """Wall-clock time of each run (s)."""
    nmpc_timing: dict[str, Mapping[str, float]] = field(default_factory=dict)
    """The NMPC's solve-time statistics by scenario."""
    parameters: dict[str, Any] = field(default_factory=dict)
    """Run settings."""
    errors_of: dict[tuple[str, str], MetricError] = field(default_factory=dict)
    """The estimated integration error of each run's metrics, same keys (runs checked by
    :func:`hedgedyn.simulation.accuracy.resolve`)."""


def run_model_error(
    case: str = "top",
    *,
    plant_for: Callable[[ModelError], HydraulicArm],
    controllers: Sequence[str] = ("PID", "FPID", "ANFIS-PID", "FF+PID"),
    errors: Sequence[ModelError] = MODEL_ERRORS,
    nominal: HydraulicArm | None = None,
    engine: str = "rk4",
    t_final: float = T_FINAL,
    anfis_source: str = DEFAULT_SOURCE,
    anfis_data_dir: Any = None,
    mpc_settings: MPCSettings | None = None,
    seed: int = 0,
    on_run: Callable[[str, str, float], None] | None = None,
    accuracy: float | None = RTOL,
) -> ModelErrorTable:
    """Run the controllers, designed on the nominal model, under each model error.

    Parameters
    ----------
    case : {"top", "side"}
    plant_for : callable
        ``plant_for(error) -> HydraulicArm``: the perturbed plant of a scenario with
        ``error.nominal_plant`` false, e.g.
        ``lambda e: perturbed_arm(Scenario(**e.plant_scales))`` with
        :mod:`hedgedyn.studies.perturbations` (module docstring).
    controllers : sequence of str
        From :data:`EXTENDED_CONTROLLERS`; the NMPC is left out by default (a 10 s run costs
        about a minute or two per scenario).
    errors : sequence of ModelError
        Default :data:`MODEL_ERRORS`.
    nominal : HydraulicArm, optional
        The design model; :meth:`HydraulicArm.default` if omitted.
    engine : str
        Engine of every controller but the NMPC (default ``"rk4"``: it has the sensor
        models; the NMPC runs on ``"sampled"``).
    seed : int
        Seed of the sensor noise.
    on_run : callable, optional
        ``on_run(scenario, controller, seconds)`` after each run.
    accuracy : float or None
        Target relative integration error of every MAE and RMSE (:func:`run_extended`).

    Notes
    -----
    Every run starts at rest on the reference's start *of the plant it runs on* (its own
    holding pressures), so the table measures tracking, not an initial mismatch.
    """
    if not callable(plant_for):
        raise InputTypeError(f"plant_for must be callable, got {type(plant_for).__name__}")
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, got {engine!r}")
    names = _check_names(controllers)
    errs = tuple(errors)
    if not all(isinstance(e, ModelError) for e in errs):
        raise InputTypeError("errors must be ModelError instances")
    case = check_case(case)
    model = HydraulicArm.default() if nominal is None else nominal
    tuned = base_gains(case, model)  # type: ignore[arg-type]
    ref = reference(case)  # type: ignore[arg-type]
    stall = _stall_torque(model, ref.q0)
    designs = {
        n: extended_controller(
            n,
            model,
            case=case,
            tuned=tuned,
            anfis_source=anfis_source,
            anfis_data_dir=anfis_data_dir,
            mpc_settings=mpc_settings,
        )
        for n in names
    }
    mae: dict[tuple[str, str], NDArray[np.float64]] = {}
    rmse: dict[tuple[str, str], NDArray[np.float64]] = {}
    failed: dict[tuple[str, str], str] = {}
    walls: dict[tuple[str, str], float] = {}
    timing: dict[str, Mapping[str, float]] = {}
    errors_of: dict[tuple[str, str], MetricError] = {}
    for err in errs:
        plant = model if err.nominal_plant else plant_for(err)
        if not isinstance(plant, HydraulicArm):
            raise InputTypeError(
                f"plant_for({err.name!r}) must return a HydraulicArm, got {type(plant).__name__}"
            )
        x0, _ = plant.equilibrium(ref.q0)
        sensor = (
            SensorModel(err.sensor_noise, 0.0, t_final=t_final, dt=DT, seed=seed)
            if err.sensor_noise > 0
            else None
        )
        dist = StepDisturbance(err.step_level * stall, err.step_time) if err.step_level else None
        for n in names:
            ctrl = designs[n]
            start = time.perf_counter()
            eng = _engine_for(n, engine)
            run = functools.partial(
                simulate,
                plant,
                ctrl,
                ref,
                t_final=t_final,
                dt=DT,
                x0=x0,
                disturbance=dist,
                measurement=sensor,
                engine=eng,
            )
            try:
                res = run() if accuracy is None else resolve(run, engine=eng, rtol=accuracy)
                m = res.metrics()
                mae[err.name, n], rmse[err.name, n] = m.mae, m.rmse
                if res.metric_error is not None:
                    errors_of[err.name, n] = res.metric_error
                if n == "NMPC":
                    timing[err.name] = dict(ctrl.timing())
            except SimulationError as exc:
                failed[err.name, n] = str(exc)
            walls[err.name, n] = time.perf_counter() - start
            if on_run is not None:
                on_run(err.name, n, walls[err.name, n])
    return ModelErrorTable(
        case=case,
        errors=errs,
        controllers=names,
        mae=mae,
        rmse=rmse,
        failed=failed,
        wall_times=walls,
        nmpc_timing=timing,
        parameters={
            "dt": DT,
            "t_final": float(t_final),
            "engine": engine,
            "seed": int(seed),
            "accuracy": accuracy,
        },
        errors_of=errors_of,
    )


def format_model_error(result: ModelErrorTable) -> str:
    """The model-error table: MAE per joint, and the ratio to the PID's in the same
    scenario (when the PID ran)."""
    p = result.parameters
    lines = [
        f"Model-error table -- case {result.case!r}, {p['t_final']:g} s at {DT * 1e3:g} ms; "
        "controllers designed on the nominal model, run on the perturbed plant",
        "MAE (rad) per joint; [x]: the ratio to the PID's MAE in the same scenario",
        "",
    ]
    rtol = p.get("accuracy") or RTOL
    bounds = 0
    # two blocks of two joints each, so that a row fits a terminal's 100 columns
    for block in ((0, 1), (2, 3)):
        head = f"{'scenario':<14} {'controller':<10} | " + " | ".join(
            f"{'joint ' + str(j + 1):^19}" for j in block
        )
        lines += [head, "-" * len(head)]
        for err in result.errors:
            pid = result.mae.get((err.name, "PID"))
            for i, n in enumerate(result.controllers):
                label = err.name if i == 0 else ""
                key = (err.name, n)
                if key in result.mae:
                    cells = []
                    e = result.errors_of.get(key)
                    for j in block:
                        v = result.mae[key][j]
                        ratio = f"[{v / pid[j]:.2g}]" if pid is not None and n != "PID" else ""
                        if e is None or e.mae[j] < rtol * v:
                            cells.append(f"{v:9.2e} {ratio:>9}")
                        else:
                            bounds += 1  # each joint is in one block: counted once
                            cells.append(f"<={v + e.mae[j]:.2e}{ratio:>9}")
                    lines.append(f"{label:<14} {n:<10} | " + " | ".join(cells))
                else:
                    failed = result.failed.get(key, "?")
                    lines.append(f"{label:<14} {n:<10} | failed: {failed}")
            lines.append("")
    lines.append(_model_error_check(result, rtol, bounds))
    for err in result.errors:
        lines.append(f"  {err.name}: {err.description}")
    for name, t in result.nmpc_timing.items():
        lines.append(
            f"NMPC in {name!r}: solve median {t['median'] * 1e3:.1f} ms, worst "
            f"{t['worst'] * 1e3:.1f} ms (period {t['period'] * 1e3:g} ms), {int(t['failed'])} "
            "not converged"
        )
    return "\n".join(fit_lines(lines))


def _model_error_check(result: ModelErrorTable, rtol: float, bounds: int) -> str:
    if not result.errors_of:
        return "Integration error: not estimated."
    with np.errstate(divide="ignore", invalid="ignore"):
        worst = max(
            float(np.max(np.where(e.mae == 0, 0.0, e.mae / result.mae[k])))
            for k, e in result.errors_of.items()
        )
    methods = sorted({e.method.split(",")[0] for e in result.errors_of.values()})
    unchecked = len(result.mae) - len(result.errors_of)
    verdict = (
        "check passed"
        if bounds == 0 and unchecked == 0
        else f"check NOT passed: {bounds} MAE(s) marked '<=' are bounds"
        + (f", {unchecked} run(s) not estimated" if unchecked else "")
    )
    return (
        f"Integration error of every MAE (estimated: {', '.join(methods)}): largest "
        f"{worst:.1e} of the MAE, target below {100 * rtol:g} %: {verdict}"
    )


def model_error_to_json(result: ModelErrorTable) -> dict[str, Any]:
    """The model-error table as a JSON-ready dict."""
    rows = []
    for err in result.errors:
        for n in result.controllers:
            key = (err.name, n)
            row: dict[str, Any] = {"scenario": err.name, "controller": n}
            if key in result.mae:
                row.update(mae=result.mae[key].tolist(), rmse=result.rmse[key].tolist())
                e = result.errors_of.get(key)
                row["integration_error"] = e.as_dict() if e is not None else None
            else:
                row.update(status="failed", reason=result.failed.get(key))
            rows.append(row)
    return {
        "case": result.case,
        "parameters": dict(result.parameters),
        "scenarios": [
            {
                "name": e.name,
                "description": e.description,
                **e.plant_scales,
                "sensor_noise": e.sensor_noise,
                "step_level": e.step_level,
                "step_time": e.step_time,
            }
            for e in result.errors
        ],
        "runs": rows,
        "timing": {
            "wall_time": {f"{s}|{c}": v for (s, c), v in result.wall_times.items()},
            "nmpc": {k: dict(v) for k, v in result.nmpc_timing.items()},
        },
    }
