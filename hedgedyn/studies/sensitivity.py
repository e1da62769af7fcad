r"""Which assumption decides Table 1: a global sensitivity study of its outcome.

The seed paper gives no hydraulic value, so every number of our Table 1 rests on assumed
parameters (each with its source and plausible range in ``hedgedyn/data/default_params.toml``).
This study asks which of them move the outcome -- each controller's MAE per joint and the
ratios ANFIS-PID/PID and FPID/PID -- and whether any of them could change the controllers'
ranking.

Design
------
*Factors* (:data:`FACTORS`) are the assumed parameters grouped by kind: one factor moves the
parameter of every joint that has it to the same quantile :math:`u \in [0, 1]` of that joint's
own range (log-uniform where the range spans more than a decade and excludes zero, otherwise
uniform), plus the link masses (one scale in [0.8, 1.2] of the URDF's point masses, assumed
by the project). Coulomb friction is capped at the static friction it may not exceed.

*One evaluation* is Table 1 on that plant, with the controllers designed one of two ways
(:data:`TUNINGS`, argument ``tuning`` of :func:`evaluate`):

``"plant"`` (the paper's procedure applied to each plant)
    the base gains re-tuned on it (:func:`hedgedyn.paper.base_gains`, the same M_s-bounded
    IAE design), the fuzzy universes sized from its PID run, then PID, FPID and ANFIS-PID on
    the ``"continuous"`` engine without JIT (the fuzzy universes' quantisation factors are
    constants of the FPID's and ANFIS-PID's CasADi schedules, so a compiled loop would be
    compiled again for every plant). Measured on the project's 2-core machine: 1.6-3.9
    core-seconds per plant (mean 3.1), of which the tuning alone is 0.5-1.0 s (1,300-2,900
    evaluations of the tuning cost, Nelder-Mead to its iteration limit on each joint).
``"nominal"`` (the design fixed, the plant uncertain)
    the base gains and the fuzzy universes of the nominal arm (:meth:`HydraulicArm.default`),
    built once per process, and the three controllers run on the perturbed plant with the
    compiled ``"rk4"`` engine (the 1 kHz sampled loop; its loops are compiled once per
    plant *structure* when the plant's parameters are inputs of the compiled loops). The
    question is then which assumption moves the outcome of the controllers as designed,
    rather than of a design redone on every plant; it is the convention of the robustness
    sweeps (:mod:`hedgedyn.studies.perturbations`) and the one that fits the budget of a
    Sobol stage at N = 512 (see ``docs/theory/sensitivity.rst``).

The re-tuning of ``"plant"`` also carries the optimiser's own scatter: Nelder-Mead on the
tuning cost ends in different local optima for nearby plants (the tuned joint IAEs of two
plants drawn close together can differ by a factor of 2-3), which the study would report as
parameter sensitivity. The ANFIS-PID networks are the shipped ones, trained for the nominal
plant (retraining them per sample would cost a minute each): its ratio measures how far the
nominal networks carry over, which is stated with the results.

*Method*: Morris elementary effects (SALib ``morris``, ``r`` trajectories on 4 levels) on all
factors to screen, then Sobol indices (Saltelli's sampling, SALib ``sobol``) on the ``top``
factors by normalised :math:`\mu^*`, the others held at their nominal values. Each Sobol
index comes with a bootstrap confidence interval (SALib's ``num_resamples`` resamples of the
``N (k + 2)`` evaluations, normal interval at ``conf_level``: index :math:`\pm` the half-width
``S1_conf``/``ST_conf``); an index is *resolved* when its interval excludes 0.

*Runs*: the plants are evaluated in batches on every core
(:func:`hedgedyn.studies.batch.run_batch`; :class:`Runs` says where), and each worker keeps the
nominal design and the compiled loops for all its plants.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hedgedyn import paper
from hedgedyn._io import atomic_write, fit_lines, make_output_dir, write_json, write_text
from hedgedyn._native import check_interrupt, interrupts_as_themselves
from hedgedyn.dynamics import RigidBodyModel
from hedgedyn.errors import HedgedynWarning, InputError, MissingDependencyError
from hedgedyn.hydraulic import ActuatorSet
from hedgedyn.params import HydraulicParams, load_params
from hedgedyn.plant import HydraulicArm
from hedgedyn.simulation import ENGINES, simulate
from hedgedyn.studies.batch import BACKENDS, run_batch
from hedgedyn.studies.perturbations import scaled_rigid_body

__all__ = [
    "DEFAULT_ENGINES",
    "FACTORS",
    "OUTPUTS",
    "TUNINGS",
    "Factor",
    "Runs",
    "SensitivityResult",
    "check_bootstrap",
    "check_options",
    "evaluate",
    "morris_screening",
    "plant_at",
    "sobol_indices",
    "summary",
    "tornado_figure",
    "write_report",
]


@dataclass(frozen=True)
class Factor:
    """One factor of the study: parameters moved together to one quantile of their ranges."""

    name: str
    """Label in tables and figures."""
    parameters: tuple[str, ...]
    """Dotted parameter names (:meth:`hedgedyn.params.HydraulicParams.names`); empty for the
    link-mass scale."""
    description: str
    """What it is, with its unit."""


def _per_joint(
    name: str, field: str, description: str, joints: Sequence[int] = (1, 2, 3, 4)
) -> Factor:
    """The factor moving parameter ``field`` of every joint in ``joints`` together."""
    return Factor(name, tuple(f"joint{j}.{field}" for j in joints), description)


#: The assumed parameters, by kind (docs/theory/parameters.rst gives each range's source).
FACTORS: tuple[Factor, ...] = (
    Factor("bulk_modulus", ("supply.bulk_modulus",), "effective oil bulk modulus (Pa)"),
    _per_joint("volume", "volume", "total oil volume per actuator, V_t (m^3)"),
    _per_joint("internal_leakage", "leakage", "internal leakage coefficient C_ip (m^3/(s Pa))"),
    _per_joint(
        "external_leakage",
        "external_leakage",
        "external leakage coefficient C_ep (m^3/(s Pa))",
    ),
    _per_joint(
        "viscous_damping",
        "viscous_damping",
        "actuator viscous damping B_c (N s/m; N m s/rad for a motor)",
    ),
    _per_joint(
        "valve_kc",
        "valve.flow_pressure_coefficient",
        "valve flow-pressure coefficient k_c (m^3/(s Pa))",
    ),
    _per_joint("valve_flow", "valve.rated_flow", "valve rated flow (sets k_q, m^3/s)"),
    _per_joint(
        "coulomb_friction", "friction.coulomb", "Coulomb friction F_c (N; N m for a motor)"
    ),
    _per_joint(
        "static_friction",
        "friction.static",
        "static (breakaway) friction F_s (N; N m for a motor)",
    ),
    _per_joint(
        "friction_smoothing",
        "friction.smoothing_velocity",
        "friction smoothing speed v_eps (m/s or rad/s)",
    ),
    _per_joint("piston_mass", "piston_mass", "piston and rod mass (kg)", joints=(2, 3)),
    Factor("link_masses", (), "link point masses, scale in [0.8, 1.2] of the URDF's"),
)

#: The link-mass scale range (assumed: +-20 %, the uncertainty of an unstated design).
MASS_RANGE: tuple[float, float] = (0.8, 1.2)

#: How :func:`evaluate` designs the controllers for a plant (module docstring).
TUNINGS: tuple[str, ...] = ("plant", "nominal")

#: Engine of :func:`evaluate` per design when none is given.
DEFAULT_ENGINES: Mapping[str, str] = {"plant": "continuous", "nominal": "rk4"}

#: Outputs, in the order of :func:`evaluate`'s columns.
OUTPUTS: tuple[str, ...] = (
    *(f"MAE {c} j{j}" for c in paper.CONTROLLERS for j in range(1, 5)),
    *(f"ANFIS-PID/PID j{j}" for j in range(1, 5)),
    *(f"FPID/PID j{j}" for j in range(1, 5)),
)


def _factor_value(lo: float, hi: float, u: float) -> float:
    if lo > 0 and hi / lo > 10.0:
        return float(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))))
    return float(lo + u * (hi - lo))


def plant_at(
    u: Sequence[float],
    factors: Sequence[Factor] = FACTORS,
    *,
    params: HydraulicParams | None = None,
) -> HydraulicArm:
    """The arm with each factor at quantile ``u[i]`` of its ranges.

    Parameters
    ----------
    u : sequence of float in [0, 1]
        One quantile per factor.
    factors : sequence of Factor
    params : HydraulicParams, optional
        The nominal parameters (the shipped ones by default), which give the ranges.

    Raises
    ------
    hedgedyn.errors.InputError
        If a quantile is outside [0, 1] or a factor names an unknown parameter.
    """
    hp = load_params() if params is None else params
    uu = np.asarray(u, dtype=float)
    if uu.shape != (len(factors),) or np.any(~np.isfinite(uu)) or np.any((uu < 0) | (uu > 1)):
        raise InputError(f"u must be {len(factors)} quantiles in [0, 1], got {u!r}")
    values: dict[str, float] = {}
    mass_scale = 1.0
    for f, q in zip(factors, uu, strict=True):
        if not f.parameters:
            mass_scale = _factor_value(*MASS_RANGE, float(q))
            continue
        for name in f.parameters:
            if name not in hp.ranges:
                raise InputError(f"factor {f.name!r}: no parameter {name!r} with a range")
            values[name] = _factor_value(*hp.ranges[name], float(q))
    for j in range(1, 5):  # F_c <= F_s: a Coulomb level above the static one is capped
        c, s = f"joint{j}.friction.coulomb", f"joint{j}.friction.static"
        cv = values.get(c, hp.value(c))
        sv = values.get(s, hp.value(s))
        if cv > sv:
            values[c] = sv
    return _arm(hp.with_values(values), mass_scale)


def _arm(params: HydraulicParams, mass_scale: float) -> HydraulicArm:
    """The arm with hydraulic parameters ``params`` and link masses x ``mass_scale``.

    The one place a study's plant is built. It is a new :class:`HydraulicArm` of the nominal
    arm's structure, so it shares every compiled loop of the study (its parameters are inputs
    of them: :class:`hedgedyn.plant.PlantStructure`).
    """
    rb = _urdf_body()
    if mass_scale != 1.0:
        rb = scaled_rigid_body(rb, mass_scale)
    return HydraulicArm(rb, ActuatorSet.from_params(params), params=params)


_BODY: list[RigidBodyModel] = []


def _urdf_body() -> RigidBodyModel:
    """The URDF's rigid body, parsed once per process (a RigidBodyModel is not changed by
    the plants built on it: a scaled one is a copy)."""
    if not _BODY:
        _BODY.append(RigidBodyModel.from_urdf())
    return _BODY[0]


_DESIGNS: dict[str, Any] = {}


def _nominal_design(case: str) -> Mapping[str, Any]:
    """The nominal arm's controllers for ``case``, built once per process."""
    if case not in _DESIGNS:
        arm = HydraulicArm.default()
        tuned = paper.base_gains(case, arm)  # type: ignore[arg-type]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HedgedynWarning)
            _DESIGNS[case] = {
                name: paper.controller(name, arm, case=case, tuned=tuned)  # type: ignore[arg-type]
                for name in paper.CONTROLLERS
            }
    return _DESIGNS[case]


def _check_design(tuning: str, engine: str | None) -> str:
    if tuning not in TUNINGS:
        raise InputError(f"tuning must be one of {TUNINGS}, got {tuning!r}")
    engine = DEFAULT_ENGINES[tuning] if engine is None else engine
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, got {engine!r}")
    return engine


@interrupts_as_themselves
def evaluate(
    u: Sequence[float],
    factors: Sequence[Factor] = FACTORS,
    *,
    case: str = "top",
    t_final: float = paper.T_FINAL,
    tuning: str = "plant",
    engine: str | None = None,
) -> NDArray[np.float64]:
    """Table 1's outcome on the plant at quantiles ``u``: the values of :data:`OUTPUTS`.

    Parameters
    ----------
    u : sequence of float in [0, 1]
        One quantile per factor (:func:`plant_at`).
    factors : sequence of Factor
    case : {"top", "side"}
    t_final : float
        Simulated time per run (s).
    tuning : {"plant", "nominal"}
        How the controllers are designed (module docstring): re-tuned on this plant
        (``"plant"``, the paper's procedure) or those of the nominal arm (``"nominal"``).
    engine : {"continuous", "sampled", "rk4"}, optional
        Engine of the three runs; :data:`DEFAULT_ENGINES` of the design by default
        (``"continuous"`` without JIT for ``"plant"``, ``"rk4"`` compiled for
        ``"nominal"``).

    Returns
    -------
    ndarray, shape (len(OUTPUTS),)
        MAE per controller and joint (rad), then the ratios ANFIS-PID/PID and FPID/PID.

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown ``tuning`` or ``engine`` (before any run).

    Notes
    -----
    A failed run (the plant cannot be held, a run leaves physics) gives NaN for its outputs,
    and the analysis drops that sample with a warning naming it. The design of
    ``"nominal"`` is kept in a per-process cache, so a batch of plants in one worker builds
    it once.
    """
    engine = _check_design(tuning, engine)
    out = np.full(len(OUTPUTS), np.nan)
    try:
        arm = plant_at(u, factors)
        ref, x0 = paper.reference(case), paper.initial_state(case, arm)  # type: ignore[arg-type]
        mae = {}
        with warnings.catch_warnings():
            # the shipped ANFIS-PID networks were trained for the nominal plant (documented)
            warnings.simplefilter("ignore", HedgedynWarning)
            if tuning == "plant":
                tuned = paper.base_gains(case, arm, cache=False)  # type: ignore[arg-type]
                ctrls = {
                    n: paper.controller(n, arm, case=case, tuned=tuned)  # type: ignore[arg-type]
                    for n in paper.CONTROLLERS
                }
            else:
                ctrls = dict(_nominal_design(case))
            # every plant of the study shares the compiled loops of its structure (its
            # parameters are inputs of them): the engines' defaults, JIT included
            for name in paper.CONTROLLERS:
                res = simulate(arm, ctrls[name], ref, t_final=t_final, x0=x0, engine=engine)
                mae[name] = res.metrics().mae
    except Exception as exc:  # a failed evaluation is a result (NaN), not the end of the study
        check_interrupt()  # a Ctrl-C that native code made an exception of
        sample = "[" + ", ".join(f"{float(v):.4g}" for v in u) + "]"  # no np.float64 reprs
        warnings.warn(f"sensitivity sample {sample} failed: {exc}", HedgedynWarning, stacklevel=2)
        return out
    vals = [mae[c] for c in paper.CONTROLLERS]
    vals += [mae["ANFIS-PID"] / mae["PID"], mae["FPID"] / mae["PID"]]
    return np.concatenate(vals)


def _salib() -> Any:
    try:
        # SALib is an optional dependency of this study only (pip install 'hedgedyn[studies]')
        from SALib.analyze import morris as morris_analyze
        from SALib.analyze import sobol as sobol_analyze
        from SALib.sample import morris as morris_sample
        from SALib.sample import sobol as sobol_sample
    except ImportError as exc:
        raise MissingDependencyError(
            "the sensitivity study needs SALib: pip install 'hedgedyn[studies]' (or SALib)"
        ) from exc
    return morris_sample, morris_analyze, sobol_sample, sobol_analyze


def _problem(factors: Sequence[Factor]) -> dict[str, Any]:
    return {
        "num_vars": len(factors),
        "names": [f.name for f in factors],
        "bounds": [[0.0, 1.0]] * len(factors),
    }


@dataclass(frozen=True)
class Runs:
    """How the plants of a stage are evaluated: where, and with which design.

    Parameters
    ----------
    backend : {"inprocess", "process", "dask"}
        :func:`hedgedyn.studies.batch.run_batch`'s backend (``"inprocess"`` by default).
    workers : int, optional
        Processes (default: the CPU count for ``"process"``).
    batch_size : int, optional
        Plants per task (default: about four batches per worker, at most 32).
    scheduler : str, optional
        A Dask scheduler's address (``backend="dask"``).
    tuning : {"plant", "nominal"}
        The design of :func:`evaluate`.
    engine : str, optional
        The engine of :func:`evaluate`.
    progress : bool
        A progress bar per stage.
    """

    backend: str = "inprocess"
    workers: int | None = None
    batch_size: int | None = None
    scheduler: str | None = None
    tuning: str = "plant"
    engine: str | None = None
    progress: bool = False

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise InputError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        for name in ("workers", "batch_size"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise InputError(f"{name} must be a positive integer or None, got {v!r}")
        if self.scheduler is not None and self.backend != "dask":
            raise InputError(f"scheduler={self.scheduler!r} needs backend='dask'")
        _check_design(self.tuning, self.engine)


def _run_all(
    X: NDArray[np.float64],
    run: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None,
    runs: Runs,
    label: str,
    factors: Sequence[Factor],
    case: str,
    t_final: float,
) -> NDArray[np.float64]:
    function = run or partial(
        evaluate,
        factors=tuple(factors),
        case=case,
        t_final=t_final,
        tuning=runs.tuning,
        engine=runs.engine,
    )
    Y = run_batch(
        function,
        list(X),
        backend=runs.backend,
        workers=runs.workers,
        batch_size=runs.batch_size,
        scheduler=runs.scheduler,
        progress=runs.progress,
        label=label,
    )
    return np.array(Y, dtype=float).reshape(len(X), -1)


@dataclass(frozen=True)
class SensitivityResult:
    """Morris screening and Sobol indices of the Table 1 outcome."""

    factors: tuple[str, ...]
    """Factor names (Morris)."""
    outputs: tuple[str, ...]
    """Output names."""
    mu_star: NDArray[np.float64]
    """Morris :math:`\\mu^*` (factors x outputs), in the outputs' units."""
    sigma: NDArray[np.float64]
    """Morris :math:`\\sigma` (factors x outputs)."""
    output_std: NDArray[np.float64]
    """Standard deviation of each output over the Morris samples (normalises :math:`\\mu^*`)."""
    ranking_kept: float
    """Fraction of all evaluated plants on which ANFIS-PID <= FPID <= PID holds on every
    joint's MAE (the paper's ordering)."""
    anfis_beats_pid: float
    """Fraction on which ANFIS-PID's MAE is below PID's on every joint."""
    sobol_factors: tuple[str, ...] = ()
    """The factors of the Sobol stage."""
    s1: NDArray[np.float64] | None = None
    """First-order Sobol indices (sobol factors x outputs)."""
    st: NDArray[np.float64] | None = None
    """Total Sobol indices (sobol factors x outputs)."""
    n_evaluations: int = 0
    """Plants evaluated (both stages)."""
    n_failed: int = 0
    """Evaluations that failed (NaN, dropped)."""
    output_mean: NDArray[np.float64] | None = None
    """Mean of each output over the Morris samples (makes :math:`\\mu^*` relative)."""
    ranking_flips: NDArray[np.float64] | None = None
    """Per factor: the fraction of its Morris steps across which "ANFIS-PID < PID on every
    joint" changes truth value (0: moving this factor alone never changes that ranking)."""
    s1_conf: NDArray[np.float64] | None = None
    """Half-width of the bootstrap confidence interval of each first-order index (SALib's
    ``S1_conf``: the interval is ``s1 -+ s1_conf`` at :attr:`conf_level`)."""
    st_conf: NDArray[np.float64] | None = None
    """Half-width of the interval of each total index (``ST_conf``)."""
    conf_level: float = 0.95
    """Confidence level of the intervals."""
    num_resamples: int = 0
    """Bootstrap resamples behind the intervals (0: no Sobol stage)."""
    sobol_n: int = 0
    """Saltelli's base sample N of the Sobol stage (``N (k + 2)`` evaluations)."""
    tuning: str = "plant"
    """The design of :func:`evaluate` (:data:`TUNINGS`)."""

    @property
    def s1_resolved(self) -> NDArray[np.bool_] | None:
        """Whether each first-order index's interval excludes 0 (``s1 - s1_conf > 0``)."""
        if self.s1 is None or self.s1_conf is None:
            return None
        return self.s1 - self.s1_conf > 0

    @property
    def st_resolved(self) -> NDArray[np.bool_] | None:
        """Whether each total index's interval excludes 0 (``st - st_conf > 0``)."""
        if self.st is None or self.st_conf is None:
            return None
        return self.st - self.st_conf > 0

    @property
    def importance(self) -> NDArray[np.float64]:
        """Relative Morris importance per factor: the largest, over the outputs, of
        :math:`\\mu^*` divided by the output's mean magnitude (the typical relative change of an
        output when the factor moves across a quarter of its range, 4 Morris levels)."""
        scale = self.output_mean if self.output_mean is not None else self.output_std
        with np.errstate(invalid="ignore", divide="ignore"):
            norm = self.mu_star / np.where(np.abs(scale) > 0, np.abs(scale), np.inf)
        return np.nanmax(norm, axis=1)


def _ranking(Y: NDArray[np.float64]) -> tuple[float, float]:
    ok = np.all(np.isfinite(Y), axis=1)
    Y = Y[ok]
    if Y.shape[0] == 0:
        return math.nan, math.nan
    pid, fpid, anfis = Y[:, 0:4], Y[:, 4:8], Y[:, 8:12]
    kept = np.all((anfis <= fpid) & (fpid <= pid), axis=1)
    beats = np.all(anfis < pid, axis=1)
    return float(np.mean(kept)), float(np.mean(beats))


@interrupts_as_themselves
def morris_screening(
    r: int = 6,
    *,
    factors: Sequence[Factor] = FACTORS,
    case: str = "top",
    t_final: float = paper.T_FINAL,
    seed: int = 0,
    progress: bool = False,
    run: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
    runs: Runs | None = None,
) -> tuple[SensitivityResult, NDArray[np.float64], NDArray[np.float64]]:
    """Morris elementary effects of every factor on every output.

    Returns the result and the samples ``(X, Y)`` (``r (k + 1)`` plants). ``run`` replaces
    :func:`evaluate` (tests use an analytic function with known effects; it must be picklable
    by reference for the ``process`` and ``dask`` backends). ``runs`` says where the plants
    run and with which design (:class:`Runs`; default in this process, ``tuning="plant"``);
    ``progress`` shows a bar.
    """
    if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or r < 2:
        raise InputError(f"r must be an integer >= 2 (Morris trajectories), got {r!r}")
    runs = Runs(progress=progress) if runs is None else runs
    morris_sample, morris_analyze, _, _ = _salib()
    problem = _problem(factors)
    X = morris_sample.sample(problem, int(r), num_levels=4, seed=int(seed))
    if progress and not runs.progress:
        runs = replace(runs, progress=True)
    Y = _run_all(X, run, runs, "Morris", factors, case, t_final)
    keep = np.all(np.isfinite(Y), axis=1)
    k = len(factors)
    # Morris needs whole trajectories: drop a trajectory with any failed point
    traj_ok = keep.reshape(-1, k + 1).all(axis=1)
    Xk = X.reshape(-1, k + 1, k)[traj_ok].reshape(-1, k)
    Yk = Y.reshape(-1, k + 1, Y.shape[1])[traj_ok].reshape(-1, Y.shape[1])
    if Xk.shape[0] == 0:
        raise InputError("every Morris trajectory had a failed evaluation: nothing to analyse")
    mu_star = np.empty((k, Y.shape[1]))
    sigma = np.empty((k, Y.shape[1]))
    for o in range(Y.shape[1]):
        res = morris_analyze.analyze(problem, Xk, Yk[:, o], num_levels=4, seed=int(seed))
        mu_star[:, o] = res["mu_star"]
        sigma[:, o] = res["sigma"]
    kept, beats = _ranking(Y)
    flips = _ranking_flips(X, Y, k)
    names = (
        tuple(OUTPUTS) if Y.shape[1] == len(OUTPUTS) else tuple(f"y{i}" for i in range(Y.shape[1]))
    )
    result = SensitivityResult(
        factors=tuple(f.name for f in factors),
        outputs=names,
        mu_star=mu_star,
        sigma=sigma,
        output_std=np.nanstd(Y, axis=0),
        ranking_kept=kept,
        anfis_beats_pid=beats,
        n_evaluations=int(X.shape[0]),
        n_failed=int(np.sum(~keep)),
        output_mean=np.nanmean(np.abs(Y), axis=0),
        ranking_flips=flips,
        tuning=runs.tuning,
    )
    return result, X, Y


def _ranking_flips(X: NDArray[np.float64], Y: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    """Per factor, the fraction of Morris steps along it that change "ANFIS < PID, all joints"."""
    flips = np.zeros(k)
    steps = np.zeros(k)
    if Y.shape[1] != len(OUTPUTS):
        return np.full(k, np.nan)
    wins = np.all(Y[:, 8:12] < Y[:, 0:4], axis=1)
    ok = np.all(np.isfinite(Y), axis=1)
    for start in range(0, X.shape[0], k + 1):
        for i in range(start, start + k):
            if not (ok[i] and ok[i + 1]):
                continue
            f = int(np.argmax(np.abs(X[i + 1] - X[i])))
            steps[f] += 1
            flips[f] += wins[i] != wins[i + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        return flips / steps


@interrupts_as_themselves
def sobol_indices(
    screening: SensitivityResult,
    n: int = 32,
    *,
    top: int = 4,
    factors: Sequence[Factor] = FACTORS,
    case: str = "top",
    t_final: float = paper.T_FINAL,
    seed: int = 0,
    progress: bool = False,
    run: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
    runs: Runs | None = None,
    num_resamples: int = 100,
    conf_level: float = 0.95,
) -> SensitivityResult:
    """Sobol first-order and total indices of the ``top`` factors of a Morris screening.

    The other factors are held at quantile 0.5 of their ranges (in the middle of what the
    sources support). ``n`` is Saltelli's base sample (``n (top + 2)`` evaluations; a power of
    2). ``run``, ``runs`` and ``progress`` as in :func:`morris_screening`.

    Each index carries a bootstrap confidence interval (SALib ``sobol.analyze``: the
    ``n (top + 2)`` outputs resampled ``num_resamples`` times, the interval index
    :math:`\\pm z_{(1 + c)/2}` times the resamples' standard deviation at confidence level
    ``conf_level`` = c); :attr:`SensitivityResult.s1_resolved` and ``st_resolved`` say which
    intervals exclude 0.

    Raises
    ------
    hedgedyn.errors.InputError
        If ``n`` is not a power of 2 >= 2, ``top`` is not in 1..len(factors),
        ``num_resamples`` is not an integer >= 2 or ``conf_level`` is not in (0, 1).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2 or n & (n - 1):
        raise InputError(f"n must be a power of 2 >= 2 (Saltelli base sample), got {n!r}")
    if (
        isinstance(top, bool)
        or not isinstance(top, (int, np.integer))
        or not 1 <= top <= len(factors)
    ):
        raise InputError(f"top must be an integer in 1..{len(factors)}, got {top!r}")
    check_bootstrap(num_resamples, conf_level)
    runs = Runs(progress=progress) if runs is None else runs
    if progress and not runs.progress:
        runs = replace(runs, progress=True)
    _, _, sobol_sample, sobol_analyze = _salib()
    order = np.argsort(-screening.importance)[: int(top)]
    chosen = [factors[i] for i in sorted(order)]
    problem = _problem(chosen)
    Xs = sobol_sample.sample(problem, int(n), calc_second_order=False, seed=int(seed))
    idx = [factors.index(f) for f in chosen]

    def full(x: NDArray[np.float64]) -> NDArray[np.float64]:
        u = np.full(len(factors), 0.5)
        u[idx] = x
        return u

    Y = _run_all(np.array([full(x) for x in Xs]), run, runs, "Sobol", factors, case, t_final)
    ok = np.all(np.isfinite(Y), axis=1)
    if not np.all(ok):
        # Saltelli's estimators need every row: fill a failed one by the column median
        Y = np.where(ok[:, None], Y, np.nanmedian(Y, axis=0))
    s1, st, s1c, stc = (np.empty((len(chosen), Y.shape[1])) for _ in range(4))
    for o in range(Y.shape[1]):
        res = sobol_analyze.analyze(
            problem,
            Y[:, o],
            calc_second_order=False,
            num_resamples=int(num_resamples),
            conf_level=float(conf_level),
            seed=int(seed),
        )
        s1[:, o], st[:, o] = res["S1"], res["ST"]
        s1c[:, o], stc[:, o] = res["S1_conf"], res["ST_conf"]
    kept, beats = _ranking(Y)
    total = screening.n_evaluations + Y.shape[0]
    return SensitivityResult(
        factors=screening.factors,
        output_mean=screening.output_mean,
        ranking_flips=screening.ranking_flips,
        outputs=screening.outputs,
        mu_star=screening.mu_star,
        sigma=screening.sigma,
        output_std=screening.output_std,
        ranking_kept=(screening.ranking_kept * screening.n_evaluations + kept * Y.shape[0])
        / total,
        anfis_beats_pid=(screening.anfis_beats_pid * screening.n_evaluations + beats * Y.shape[0])
        / total,
        sobol_factors=tuple(f.name for f in chosen),
        s1=s1,
        st=st,
        s1_conf=s1c,
        st_conf=stc,
        conf_level=float(conf_level),
        num_resamples=int(num_resamples),
        sobol_n=int(n),
        tuning=runs.tuning,
        n_evaluations=total,
        n_failed=screening.n_failed + int(np.sum(~ok)),
    )


def check_bootstrap(num_resamples: object, conf_level: object) -> None:
    """Check the bootstrap's settings of :func:`sobol_indices` (before any run).

    Raises
    ------
    hedgedyn.errors.InputError
        If ``num_resamples`` is not an integer >= 2 or ``conf_level`` not a number in (0, 1).
    """
    if (
        isinstance(num_resamples, bool)
        or not isinstance(num_resamples, (int, np.integer))
        or num_resamples < 2
    ):
        raise InputError(
            f"num_resamples must be an integer >= 2 (bootstrap resamples), got {num_resamples!r}"
        )
    if (
        isinstance(conf_level, bool)
        or not isinstance(conf_level, (int, float, np.floating))
        or not 0.0 < float(conf_level) < 1.0
    ):
        raise InputError(f"conf_level must be a number in (0, 1), got {conf_level!r}")


def check_options(
    morris_r: object, sobol_n: object, top: object, factors: Sequence[Factor] = FACTORS
) -> int:
    """Check a study's sizes before anything runs; return its number of plant evaluations.

    ``sobol_n = 0`` means no Sobol stage. The count is ``r (k + 1)`` Morris plants plus
    ``N (top + 2)`` Saltelli plants (``calc_second_order=False``).

    Raises
    ------
    hedgedyn.errors.InputError
        If ``morris_r`` is not an integer >= 2, ``sobol_n`` neither 0 nor a power of 2 >= 2,
        or ``top`` not an integer in 1..len(factors).
    """
    if isinstance(morris_r, bool) or not isinstance(morris_r, (int, np.integer)) or morris_r < 2:
        raise InputError(f"r must be an integer >= 2 (Morris trajectories), got {morris_r!r}")
    bad_n = (
        isinstance(sobol_n, bool)
        or not isinstance(sobol_n, (int, np.integer))
        or (sobol_n != 0 and (sobol_n < 2 or sobol_n & (sobol_n - 1)))
    )
    if bad_n:
        raise InputError(
            f"n must be 0 (no Sobol stage) or a power of 2 >= 2 (Saltelli base sample), "
            f"got {sobol_n!r}"
        )
    if (
        isinstance(top, bool)
        or not isinstance(top, (int, np.integer))
        or not 1 <= top <= len(factors)
    ):
        raise InputError(f"top must be an integer in 1..{len(factors)}, got {top!r}")
    k = len(factors)
    return int(morris_r) * (k + 1) + int(sobol_n) * (int(top) + 2)


def format_report(result: SensitivityResult) -> str:
    """The study as text: Morris importance per factor, Sobol indices, the ranking."""
    lines = [
        "Global sensitivity of the Table 1 outcome (hedgedyn.studies.sensitivity)",
        f"{result.n_evaluations} plants evaluated, {result.n_failed} failed and dropped.",
        f"The paper's ordering ANFIS-PID <= FPID <= PID (MAE, every joint) holds on "
        f"{100 * result.ranking_kept:.0f} % of them; ANFIS-PID < PID on every joint on "
        f"{100 * result.anfis_beats_pid:.0f} %.",
        "",
        "Morris screening: relative importance = max over outputs of mu* / mean |output|;",
        "flips = share of the factor's steps that change 'ANFIS-PID < PID on every joint'",
    ]
    imp = result.importance
    ratio_cols = [i for i, o in enumerate(result.outputs) if "/" in o]
    scale = result.output_mean if result.output_mean is not None else result.output_std
    flips = result.ranking_flips
    for i in np.argsort(-imp):
        best = int(np.nanargmax(result.mu_star[i] / np.maximum(np.abs(scale), 1e-300)))
        ratio_mu = np.nanmax(result.mu_star[i, ratio_cols]) if ratio_cols else float("nan")
        flip = "" if flips is None else f"; flips {100 * flips[i]:.0f} %"
        lines.append(
            f"  {result.factors[i]:>20}: {imp[i]:6.3f}  (largest on {result.outputs[best]}; "
            f"max mu* on a ratio {ratio_mu:.3g}{flip})"
        )
    if result.s1 is not None and result.st is not None:
        lines += ["", *_sobol_lines(result)]
    return "\n".join(fit_lines(lines))


#: Below this base sample the report warns that the bootstrap intervals are not reliable.
_SMALL_N = 128


def _pm(value: float, half: float | None, resolved: bool | None) -> str:
    if half is None:
        return f"{value:5.2f}"
    return f"{value:5.2f} +- {half:4.2f}{'*' if resolved else ' '}"


def _sobol_lines(result: SensitivityResult) -> list[str]:
    """The Sobol stage as text: per ratio output, each factor's S1 and ST with intervals."""
    if result.s1 is None or result.st is None:
        return []
    conf = result.s1_conf is not None and result.st_conf is not None
    r1, rt = result.s1_resolved, result.st_resolved
    ratio = [o for o, name in enumerate(result.outputs) if "/" in name]
    cols = ratio or list(range(len(result.outputs)))
    lines = [
        f"Sobol indices (Saltelli, N = {result.sobol_n}, {len(result.sobol_factors)} factors, "
        f"design '{result.tuning}'), first order S1 and total ST"
    ]
    if conf:
        n1, nt = int(np.sum(r1[:, cols])), int(np.sum(rt[:, cols]))
        size = len(result.sobol_factors) * len(cols)
        lines += [
            f"with {100 * result.conf_level:.0f} % bootstrap intervals ({result.num_resamples} "
            "resamples): index +- half-width; * = resolved (the interval excludes 0).",
            f"Resolved on the outputs below: {n1} of {size} first-order and {nt} of {size} "
            "total indices. An unresolved index is not shown to be non-zero; an interval",
            "wider than its index leaves even its size open.",
        ]
        if result.sobol_n < _SMALL_N:
            lines.append(
                f"N = {result.sobol_n} is too small for these intervals to mean much (the "
                f"bootstrap's normal interval needs N >= {_SMALL_N} or so; indices outside "
                "[0, 1] are the estimator's scatter)."
            )
    else:
        lines.append("(no confidence intervals)")
    for o in cols:
        lines.append(f"  {result.outputs[o]}:")
        for i in np.argsort(-result.st[:, o]):
            c1 = None if not conf else float(result.s1_conf[i, o])  # type: ignore[index]
            ct = None if not conf else float(result.st_conf[i, o])  # type: ignore[index]
            lines.append(
                f"    {result.sobol_factors[i]:>20}: S1 "
                f"{_pm(result.s1[i, o], c1, None if r1 is None else bool(r1[i, o]))}  ST "
                f"{_pm(result.st[i, o], ct, None if rt is None else bool(rt[i, o]))}"
            )
    return lines


def tornado_figure(result: SensitivityResult, *, output: str | None = None) -> Any:
    """A tornado chart of the Morris :math:`\\mu^*` (normalised), factors sorted by importance.

    ``output``: one output's bars (e.g. ``"ANFIS-PID/PID j2"``); by default each factor's
    largest normalised effect over all outputs.
    """
    from matplotlib.figure import Figure

    scale = result.output_mean if result.output_mean is not None else result.output_std
    with np.errstate(invalid="ignore", divide="ignore"):
        norm = result.mu_star / np.where(np.abs(scale) > 0, np.abs(scale), np.inf)
    if output is None:
        values, label = np.nanmax(norm, axis=1), "max over outputs"
    else:
        if output not in result.outputs:
            raise InputError(f"output must be one of {result.outputs}, got {output!r}")
        values, label = norm[:, result.outputs.index(output)], output
    order = np.argsort(values)
    fig = Figure(figsize=(6.5, 0.35 * len(values) + 1.5))
    ax = fig.subplots()
    ax.barh(np.array(result.factors)[order], values[order], color="tab:blue")
    ax.set_xlabel(r"Morris $\mu^*$ / mean |output| (relative effect)")
    ax.set_title(f"Which assumption moves Table 1 ({label})")
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    return fig


def write_report(result: SensitivityResult, out_dir: str | Path) -> list[Path]:
    """Write ``sensitivity.txt``, ``morris.csv`` (and ``sobol.csv``, with the intervals'
    half-widths and which indices are resolved), ``sensitivity.json`` (:func:`summary`) and
    the tornado figure (PNG and SVG) into ``out_dir``; every file atomically."""
    d = make_output_dir(out_dir, what="report folder")
    paths = [write_text(d / "sensitivity.txt", format_report(result) + "\n")]
    rows = ["factor,output,mu_star,sigma,output_std"]
    for i, f in enumerate(result.factors):
        for o, name in enumerate(result.outputs):
            rows.append(
                f"{f},{name},{result.mu_star[i, o]:.6g},{result.sigma[i, o]:.6g},"
                f"{result.output_std[o]:.6g}"
            )
    paths.append(write_text(d / "morris.csv", "\n".join(rows) + "\n"))
    paths.append(write_json(d / "sensitivity.json", summary(result)))
    if result.s1 is not None and result.st is not None:
        rows = ["factor,output,S1,S1_conf,ST,ST_conf,S1_resolved,ST_resolved"]
        nan = np.full_like(result.s1, np.nan)
        c1 = nan if result.s1_conf is None else result.s1_conf
        ct = nan if result.st_conf is None else result.st_conf
        r1 = result.s1 - c1 > 0
        rt = result.st - ct > 0
        for i, f in enumerate(result.sobol_factors):
            for o, name in enumerate(result.outputs):
                rows.append(
                    f"{f},{name},{result.s1[i, o]:.4f},{c1[i, o]:.4f},{result.st[i, o]:.4f},"
                    f"{ct[i, o]:.4f},{bool(r1[i, o])},{bool(rt[i, o])}"
                )
        paths.append(write_text(d / "sobol.csv", "\n".join(rows) + "\n"))
    fig = tornado_figure(result)
    for ext in ("png", "svg"):
        paths.append(
            atomic_write(d / f"tornado.{ext}", lambda tmp, e=ext: fig.savefig(tmp, format=e))
        )
    return paths


def summary(result: SensitivityResult) -> Mapping[str, Any]:
    """The result as a JSON-ready dict (NaN as None).

    Keys: the Morris ``factors`` and their ``importance``, the ranking fractions, the sizes,
    and for a Sobol stage ``sobol`` with ``factors``, ``outputs``, ``N``, ``conf_level``,
    ``num_resamples`` and per index (factor x output) ``S1``, ``S1_conf``, ``ST``,
    ``ST_conf``, ``S1_resolved``, ``ST_resolved``.
    """

    def listed(a: Any) -> Any:
        # NaN (a failed output, an undefined flip share) is null in strict JSON
        if a is None:
            return None
        values = np.asarray(a).tolist() if isinstance(a, np.ndarray) else a
        if isinstance(values, list):
            return [listed(v) for v in values]
        if isinstance(values, float) and not math.isfinite(values):
            return None
        return values

    out: dict[str, Any] = {
        "factors": list(result.factors),
        "importance": listed(result.importance),
        "ranking_kept": listed(result.ranking_kept),
        "ranking_flips": listed(result.ranking_flips),
        "anfis_beats_pid": listed(result.anfis_beats_pid),
        "sobol_factors": list(result.sobol_factors),
        "n_evaluations": result.n_evaluations,
        "n_failed": result.n_failed,
        "tuning": result.tuning,
    }
    if result.s1 is not None and result.st is not None:
        out["sobol"] = {
            "factors": list(result.sobol_factors),
            "outputs": list(result.outputs),
            "N": result.sobol_n,
            "conf_level": result.conf_level,
            "num_resamples": result.num_resamples,
            "S1": listed(result.s1),
            "S1_conf": listed(result.s1_conf),
            "ST": listed(result.st),
            "ST_conf": listed(result.st_conf),
            "S1_resolved": listed(result.s1_resolved),
            "ST_resolved": listed(result.st_resolved),
        }
    return out
