r"""Calibrate what the seed paper leaves unstated on its PID row, then predict the rest.

The paper gives no PID gains, no initial state and no plant parameters, so a reproduction of
Table 1 with hedgedyn's own choices (:mod:`hedgedyn.paper.table1`) can only say that the
magnitudes differ. The stronger test is the one a reviewer would run: fit the unknowns that the
PID row depends on to the PID row, change nothing else, and check whether the rest of the
paper's results then follow. This module does that (``hedgedyn calibrate``;
``docs/theory/calibration.rst`` has the derivation, ``docs/reproduction.rst`` the result).

Unknowns (:class:`Setup` and the fitted scales)
    Per joint :math:`j` the base gains are the tuned gains of
    :func:`~hedgedyn.paper.cases.base_gains` times a scale :math:`s_j`, with the integral and
    derivative ratios multiplied by :math:`c_i` and :math:`c_d`:

    .. math:: K_{p,j} = s_j K^{t}_{p,j}, \quad K_{i,j} = c_i\, s_j K^{t}_{i,j}, \quad
              K_{d,j} = c_d\, s_j K^{t}_{d,j}.

    The initial state is at rest (holding pressures,
    :meth:`hedgedyn.plant.HydraulicArm.equilibrium`) at
    :math:`q_0 + \delta_j`, where every joint starts ``offset`` rad from the trajectory's start
    towards Simulink's default zero state, as far as its cylinder's stroke allows
    (:func:`offset_state`; ``offset = 0`` is the reproduction's start on the trajectory).

Fit (PID row only)
    The four :math:`\log s_j` minimise :math:`\sum_j (\log \mathrm{MAE}_j(s) - \log
    \mathrm{MAE}^{paper}_j)^2` (``scipy.optimize.least_squares``, trust-region reflective,
    bounded, forward differences) on the compiled ``"rk4"`` engine, from the crossings of a
    one-joint-at-a-time scan and from the best solution moved up and down. Four data, four scales:
    the fit is exactly determined, and :math:`c_i, c_d` and ``offset`` cannot be identified
    from the MAE row; they are the *set-up* (:class:`Setup`), and :func:`calibration_study`
    repeats the fit over a small stated family of set-ups instead of fitting them.

Held out (never in the fit)
    The PID's RMSE row, overshoot and tracking time, and the FPID (paper's increment ranges,
    universes sized by the calibrated PID's run as :func:`~hedgedyn.paper.cases.base_gains`
    does) and ANFIS-PID (expert source, and the optimised source re-optimised for the
    calibrated gains) rows of Table 1 (:func:`predict`).

Everything is deterministic: no random numbers; the rk4 engine is a fixed-step method.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._io import fit_lines
from hedgedyn.control import PID, PIDGains
from hedgedyn.control.anfis_pid import E_RANGE, EC_RANGE, AnfisGainSchedule, TrainSettings
from hedgedyn.control.tuning import JointTuning, Tuned, closed_loop_error, max_sensitivity
from hedgedyn.errors import InputError, SimulationError
from hedgedyn.paper.anfis import train_optimised
from hedgedyn.paper.cases import Case, base_gains, check_case, reference
from hedgedyn.paper.controllers import controller
from hedgedyn.paper.data import DT, PID_TRACKING_TIMES, T_FINAL, TABLE1
from hedgedyn.plant import HydraulicArm
from hedgedyn.simulation import SimulationResult, simulate

__all__ = [
    "DEFAULT_FAMILY",
    "FAILED_RESIDUAL",
    "OPTIMISED_MAX_ITER",
    "PAPER_PID_MAE",
    "PERTURBATION",
    "PREDICTED",
    "PROFILE_HALF_WIDTH",
    "PROFILE_POINTS",
    "SCALE_BOUNDS",
    "SCAN_GRID",
    "STROKE_MARGIN",
    "Calibration",
    "CalibrationStudy",
    "PidRowModel",
    "Prediction",
    "Setup",
    "StartResult",
    "at_solution",
    "calibrate",
    "calibrated_tuned",
    "calibration_study",
    "format_report",
    "offset_state",
    "predict",
    "scaled_gains",
    "to_json",
]

#: The paper's PID MAE row (Table 1, rad), the only data of the fit.
PAPER_PID_MAE: NDArray[np.float64] = np.array(TABLE1["PID"]["mae"], dtype=np.float64)
PAPER_PID_MAE.setflags(write=False)
#: Residual (log units, per joint) given to a run that fails (a cylinder at an end stop):
#: e^10 times off, far above the residuals near the scan's starts (below 1), so a
#: trust-region step into a failing region is rejected.
FAILED_RESIDUAL: float = 10.0
#: Distance (rad) kept from the stroke ends by :func:`offset_state`: the offset start is
#: inside the model's range with room for the first samples' motion.
STROKE_MARGIN: float = 0.02
#: L-BFGS-B iterations (at most) of the optimised ANFIS source's schedule re-optimised for the
#: calibrated gains (the shipped networks used 200). For the tuned gains 20 take about a minute
#: on the 2-core project machine and lower the four linear-loop IAEs by 9.1, 12.1, 10.2 and
#: 10.3 %, against 9.1, 12.3, 10.2 and 10.3 % with 200 (both IAEs are reported).
OPTIMISED_MAX_ITER: int = 20
#: Bounds of each fitted scale :math:`s_j` (dimensionless): six decades below the tuned gains,
#: one above.
SCALE_BOUNDS: tuple[float, float] = (1e-6, 10.0)
#: Grid of the one-joint-at-a-time scan (the scale of one joint, the others at the scan's base
#: scale, :func:`_scan_base`): 1e-5 to 10, four points per decade.
SCAN_GRID: NDArray[np.float64] = np.logspace(-5.0, 1.0, 25)
SCAN_GRID.setflags(write=False)
#: Move (natural-log units, a factor e^0.25 = 1.28 on every scale) of the two starts that
#: check whether the fit returns to its best scan-started solution.
PERTURBATION: float = 0.25
#: Half-width (natural-log units, a factor e^1.5 = 4.5) and points of the objective's profile
#: about the optimum, per joint.
PROFILE_HALF_WIDTH: float = 1.5
PROFILE_POINTS: int = 13


@dataclass(frozen=True, slots=True)
class Setup:
    r"""The part of the paper's set-up that the PID MAE row cannot identify (fixed in a fit).

    Parameters
    ----------
    offset : float
        Initial offset (rad, >= 0): every joint starts at rest ``offset`` rad from the
        trajectory's start towards zero (Simulink's default initial state), capped by its
        stroke (:func:`offset_state`). 0: at rest on the trajectory (the reproduction's start).
    integral_ratio : float
        Multiplier :math:`c_i \ge 0` of the tuned :math:`K_i / K_p` (0: a PD controller).
    derivative_ratio : float
        Multiplier :math:`c_d \ge 0` of the tuned :math:`K_d / K_p`.
    """

    offset: float = 0.0
    integral_ratio: float = 1.0
    derivative_ratio: float = 1.0

    def __post_init__(self) -> None:
        for name in ("offset", "integral_ratio", "derivative_ratio"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a finite number >= 0, got {v!r}")

    def label(self) -> str:
        """Short description, e.g. ``"offset 0.1 rad, Ki/Kp x1, Kd/Kp x1"``."""
        return (
            f"offset {self.offset:g} rad, Ki/Kp x{self.integral_ratio:g}, "
            f"Kd/Kp x{self.derivative_ratio:g}"
        )

    def as_dict(self) -> dict[str, float]:
        """JSON-ready fields."""
        return {
            "offset": float(self.offset),
            "integral_ratio": float(self.integral_ratio),
            "derivative_ratio": float(self.derivative_ratio),
        }


#: The family of set-ups of :func:`calibration_study` (chosen before any held-out number was
#: computed, on plausibility alone): the reproduction's set-up first (the primary
#: calibration), then starts 0.1 and 0.5 rad off the trajectory and the start as near
#: Simulink's zero state as the strokes allow (offset 3 rad: every joint is capped), each with
#: the tuned integral ratio and with no integral action (PD, which leaves a steady error under
#: the gravity load: one reading of the paper's MAE close to its RMSE).
DEFAULT_FAMILY: tuple[Setup, ...] = tuple(
    Setup(offset=o, integral_ratio=c) for c in (1.0, 0.0) for o in (0.0, 0.1, 0.5, 3.0)
)


def scaled_gains(tuned: PIDGains, scale: ArrayLike, setup: Setup = Setup()) -> PIDGains:
    """The base gains of a calibration: ``Kp = s Kp_t``, ``Ki = c_i s Ki_t``, ``Kd = c_d s Kd_t``.

    Parameters
    ----------
    tuned : PIDGains
        The tuned gains (:func:`~hedgedyn.paper.cases.base_gains`).
    scale : array_like, shape (n,)
        Per-joint scales :math:`s_j > 0`.
    setup : Setup
        Integral and derivative ratio multipliers.
    """
    s = np.asarray(scale, dtype=np.float64)
    if s.shape != (tuned.n,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InputError(f"scale must be {tuned.n} positive finite numbers, got {scale!r}")
    return PIDGains(
        kp=tuned.kp * s,
        ki=tuned.ki * s * setup.integral_ratio,
        kd=tuned.kd * s * setup.derivative_ratio,
    )


def offset_state(case: Case, plant: Any, offset: float) -> NDArray[np.float64]:
    r"""At rest with holding pressures at the case's start moved ``offset`` rad towards zero.

    Joint :math:`j` starts at :math:`q_{0,j} + \operatorname{sign}(z_j - q_{0,j})
    \min(\text{offset}, |z_j - q_{0,j}|)` with :math:`z_j` the point of its stroke
    (shrunk by :data:`STROKE_MARGIN`) nearest to 0: Simulink's zero initial state where the
    geometry allows. A joint already starting at zero (joint 1 of both cases) does not move.

    Parameters
    ----------
    case : {"top", "side"}
    plant : HydraulicArm
    offset : float
        Offset (rad), >= 0.

    Returns
    -------
    ndarray, shape (n_states,)
        ``(q, 0, tau)`` with ``tau`` the holding torques
        (:meth:`hedgedyn.plant.HydraulicArm.equilibrium`).
    """
    if not (np.isfinite(offset) and offset >= 0):
        raise InputError(f"offset must be a finite angle >= 0 rad, got {offset!r}")
    q0 = np.asarray(reference(case).q0, dtype=np.float64)
    lo, hi = plant.stroke_limits
    z = np.clip(0.0, lo + STROKE_MARGIN, hi - STROKE_MARGIN)
    gap = z - q0
    q = q0 + np.sign(gap) * np.minimum(offset, np.abs(gap))
    x, _ = plant.equilibrium(q)
    return x


class PidRowModel:
    """The map from log-scales to the fixed-gain PID's per-joint MAE, for one set-up.

    The MAE of every run is memoised by its log-scales, so the scan, the fits and the profile
    share them.

    Parameters
    ----------
    plant : HydraulicArm
    case : {"top", "side"}
    setup : Setup
    tuned : Tuned
        Tuned gains the scales multiply.
    t_final : float
        Simulated time (s).
    """

    def __init__(
        self, plant: Any, case: Case, setup: Setup, tuned: Tuned, *, t_final: float = T_FINAL
    ) -> None:
        self.plant = plant
        self.case = check_case(case)
        self.setup = setup
        self.tuned = tuned
        self.t_final = float(t_final)
        self.reference = reference(case)
        self.x0 = offset_state(case, plant, setup.offset)
        self._mae: dict[bytes, NDArray[np.float64] | None] = {}
        self._messages: dict[bytes, str] = {}

    @property
    def n_runs(self) -> int:
        """Number of distinct simulations run so far."""
        return len(self._mae)

    def gains(self, log_scale: ArrayLike) -> PIDGains:
        """Base gains for ``log_scale`` (natural log of the scales)."""
        return scaled_gains(self.tuned.gains, np.exp(np.asarray(log_scale, float)), self.setup)

    def controller(self, log_scale: ArrayLike) -> PID:
        """The fixed-gain PID of Table 1 with the gains of ``log_scale``."""
        return PID(self.gains(log_scale), dt=DT, u_max=self.plant.rated_voltage, name="PID")

    def run(self, log_scale: ArrayLike) -> SimulationResult | None:
        """The PID's run (``"rk4"`` engine), or None if it failed (:meth:`message` says why).

        Only its MAE is memoised (a run holds about 2 MB of samples)."""
        x = np.ascontiguousarray(log_scale, dtype=np.float64)
        key = x.tobytes()
        try:
            res = simulate(
                self.plant,
                self.controller(x),
                self.reference,
                t_final=self.t_final,
                dt=DT,
                x0=self.x0,
                engine="rk4",
            )
        except SimulationError as exc:
            self._mae[key] = None
            self._messages[key] = str(exc)
            return None
        self._mae[key] = np.mean(np.abs(res.q_ref - res.q), axis=0)
        return res

    def message(self, log_scale: ArrayLike) -> str:
        """Why the run of ``log_scale`` failed ("" if it did not)."""
        return self._messages.get(np.ascontiguousarray(log_scale, dtype=np.float64).tobytes(), "")

    def mae(self, log_scale: ArrayLike) -> NDArray[np.float64] | None:
        """Per-joint MAE (rad) of the run (memoised), or None if it failed."""
        key = np.ascontiguousarray(log_scale, dtype=np.float64).tobytes()
        if key not in self._mae:
            self.run(log_scale)
        return self._mae[key]

    def residual(self, log_scale: ArrayLike, target: ArrayLike) -> NDArray[np.float64]:
        """``log(MAE) - log(target)`` per joint; :data:`FAILED_RESIDUAL` for a failed run."""
        m = self.mae(log_scale)
        t = np.asarray(target, dtype=np.float64)
        if m is None:
            return np.full(t.shape, FAILED_RESIDUAL)
        return np.log(m) - np.log(t)


@dataclass(frozen=True, slots=True)
class StartResult:
    """One start of the multi-start fit."""

    start: NDArray[np.float64]
    """Start (log-scales)."""
    origin: str
    """Where the start comes from, ``"scan"`` (a combination of the scan's crossings) or
    ``"best +0.25"`` / ``"best -0.25"`` (the best scan-started solution moved by
    :data:`PERTURBATION` in every log-scale)."""
    log_scale: NDArray[np.float64]
    """Solution (log-scales)."""
    cost: float
    """Half the sum of squared log-residuals at the solution."""
    nfev: int
    """Residual evaluations (without the finite-difference ones)."""
    status: int
    """``scipy.optimize.least_squares`` status."""


@dataclass(frozen=True, slots=True)
class Calibration:
    """The fit of the scales for one set-up (:func:`calibrate`)."""

    case: str
    setup: Setup
    target: NDArray[np.float64]
    """The fitted MAE row (rad)."""
    log_scale: NDArray[np.float64]
    """Best solution, natural log of the per-joint scales."""
    gains: PIDGains
    """Calibrated base gains."""
    x0: NDArray[np.float64]
    """Initial plant state."""
    mae: NDArray[np.float64] | None
    """The calibrated PID's MAE (rad), None if no start converged to a run that succeeds."""
    residual: NDArray[np.float64]
    """``log(MAE) - log(target)`` per joint at the solution."""
    starts: tuple[StartResult, ...]
    """Every start and where it went."""
    solutions: tuple[NDArray[np.float64], ...]
    """Distinct solutions with a cost below 1e-6 (log-scales, 0.05 apart at least)."""
    scan: dict[str, Any]
    """The one-joint-at-a-time scan, with keys ``grid`` (scales), ``base`` (the common scale of
    the joints not scanned: 1, the tuned gains, unless that run fails), ``mae`` (len(grid), n;
    NaN for failed runs) and ``crossings`` (per joint, the scales where it crosses the
    target)."""
    profile: dict[str, Any] = field(default_factory=dict)
    """The cost along each joint's log-scale about the solution with the others fixed, with
    keys ``delta`` (log units) and ``cost`` (n, len(delta); NaN for failed runs); empty if
    not computed."""
    run: SimulationResult | None = None
    """The calibrated PID's run."""
    n_runs: int = 0
    """Simulations run for this calibration."""
    message: str = ""
    """Why the run at the solution failed ("" if it succeeded)."""

    @property
    def scale(self) -> NDArray[np.float64]:
        """The per-joint scales :math:`s_j`."""
        return np.exp(self.log_scale)

    @property
    def fitted(self) -> bool:
        """Whether the fit matches the target (every log-residual below 1e-3, 0.1 %)."""
        return self.mae is not None and bool(np.all(np.abs(self.residual) < 1e-3))

    @property
    def unique(self) -> bool:
        """Whether exactly one distinct exact solution was found."""
        return len(self.solutions) == 1


def _crossings(grid: NDArray[np.float64], values: NDArray[np.float64], target: float) -> list:
    """Scales at which ``values`` (NaN: failed) crosses ``target``, by log-log interpolation
    between neighbouring successful points."""
    out = []
    lg, lv, lt = np.log(grid), np.log(values), np.log(target)
    for k in range(len(grid) - 1):
        a, b = lv[k], lv[k + 1]
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        if (a - lt) * (b - lt) <= 0 and a != b:
            w = (lt - a) / (b - a)
            out.append(float(np.exp(lg[k] + w * (lg[k + 1] - lg[k]))))
    return sorted(set(out))


def _candidates(scan: dict[str, Any], target: NDArray[np.float64]) -> list[list[float]]:
    """Per joint: the scan's crossings of the target or, if there is none, the successful
    grid scale whose MAE is nearest the target (in log)."""
    out = []
    for j, cross in enumerate(scan["crossings"]):
        if cross:
            out.append(list(cross))
            continue
        col = scan["mae"][:, j]
        ok = np.isfinite(col)
        if not ok.any():
            out.append([float(scan["base"])])
            continue
        k = int(
            np.argmin(
                np.where(ok, np.abs(np.log(np.where(ok, col, 1.0)) - np.log(target[j])), np.inf)
            )
        )
        out.append([float(scan["grid"][k])])
    return out


def _scan_base(model: PidRowModel, n: int, grid: NDArray[np.float64]) -> float:
    """The common scale of the joints not scanned: 1 (the tuned gains) if the run with every
    joint at 1 succeeds, else the largest grid scale below 1 whose run succeeds (1 if none).

    From a start far off the trajectory the tuned gains can drive a cylinder beyond the
    supply pressure within milliseconds (a PhysicsError); holding the other joints there would
    make every scan run fail whatever the scanned joint does."""
    for s in (1.0, *(float(v) for v in grid[::-1] if v < 1.0)):
        if model.mae(np.full(n, np.log(s))) is not None:
            return s
    return 1.0


def _scan(
    model: PidRowModel, target: NDArray[np.float64], grid: NDArray[np.float64]
) -> dict[str, Any]:
    n = target.size
    base = _scan_base(model, n, grid)
    mae = np.full((grid.size, n), np.nan)
    for j in range(n):
        for k, s in enumerate(grid):
            x = np.full(n, np.log(base))
            x[j] = np.log(s)
            m = model.mae(x)
            if m is not None:
                mae[k, j] = m[j]
    crossings = [_crossings(grid, mae[:, j], float(target[j])) for j in range(n)]
    return {"grid": grid.copy(), "base": base, "mae": mae, "crossings": crossings}


def _fit_from(
    model: PidRowModel, target: NDArray[np.float64], start: NDArray[np.float64], max_nfev: int
) -> Any:
    # scipy.optimize pulls in scipy.stats (~0.5 s of import): imported where needed, as in
    # hedgedyn.control.tuning, so that `import hedgedyn` does not pay for it
    from scipy import optimize

    lo, hi = np.log(SCALE_BOUNDS[0]), np.log(SCALE_BOUNDS[1])
    return optimize.least_squares(
        model.residual,
        np.clip(start, lo + 1e-9, hi - 1e-9),
        args=(target,),
        bounds=(lo, hi),
        method="trf",
        diff_step=1e-4,
        xtol=1e-10,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=max_nfev,
    )


def _profile(model: PidRowModel, x: NDArray[np.float64], target: NDArray[np.float64]) -> dict:
    delta = np.linspace(-PROFILE_HALF_WIDTH, PROFILE_HALF_WIDTH, PROFILE_POINTS)
    cost = np.full((x.size, delta.size), np.nan)
    for j in range(x.size):
        for k, d in enumerate(delta):
            xx = x.copy()
            xx[j] += d
            if model.mae(xx) is not None:
                cost[j, k] = 0.5 * float(np.sum(model.residual(xx, target) ** 2))
    return {"delta": delta, "cost": cost}


def calibrate(
    plant: Any = None,
    case: Case = "top",
    setup: Setup = Setup(),
    *,
    target: ArrayLike = PAPER_PID_MAE,
    tuned: Tuned | None = None,
    t_final: float = T_FINAL,
    max_starts: int = 4,
    max_nfev: int = 40,
    profile: bool = True,
    scan_grid: ArrayLike = SCAN_GRID,
) -> Calibration:
    r"""Fit the per-joint gain scales so that the PID's MAE matches ``target``.

    Parameters
    ----------
    plant : HydraulicArm, optional
        The default arm if omitted.
    case : {"top", "side"}
    setup : Setup
        The set-up held fixed (initial offset, integral and derivative ratios).
    target : array_like, shape (n,)
        MAE row to fit (rad); the paper's PID row by default.
    tuned : Tuned, optional
        Tuned gains the scales multiply (:func:`~hedgedyn.paper.cases.base_gains` by default).
    t_final : float
        Simulated time (s).
    max_starts : int
        Most starts taken from the scan's crossings (their combinations, nearest to the
        tuned gains first); two more start from the best of their solutions with every scale
        times :math:`e^{\pm 0.25}` (:data:`PERTURBATION`).
    max_nfev : int
        Residual evaluations per start.
    profile : bool
        Compute the objective's profile about the solution (``4 * 13`` more runs).
    scan_grid : array_like
        Scales of the one-joint-at-a-time scan (increasing, positive; default
        :data:`SCAN_GRID`, ``4 * 25`` runs).

    Returns
    -------
    Calibration
    """
    arm = HydraulicArm.default() if plant is None else plant
    tuned = base_gains(case, arm) if tuned is None else tuned
    tgt = np.asarray(target, dtype=np.float64)
    if tgt.shape != (tuned.gains.n,) or not np.all(np.isfinite(tgt)) or np.any(tgt <= 0):
        raise InputError(f"target must be {tuned.gains.n} positive MAE values, got {target!r}")
    if int(max_starts) < 1 or int(max_nfev) < 1:
        raise InputError(f"max_starts and max_nfev must be >= 1, got {max_starts}, {max_nfev}")
    grid = np.asarray(scan_grid, dtype=np.float64)
    if grid.ndim != 1 or grid.size < 2 or np.any(grid <= 0) or np.any(np.diff(grid) <= 0):
        raise InputError(f"scan_grid must be >= 2 increasing positive scales, got {scan_grid!r}")
    model = PidRowModel(arm, case, setup, tuned, t_final=t_final)
    scan = _scan(model, tgt, grid)
    combos = sorted(
        itertools.product(*_candidates(scan, tgt)),
        key=lambda c: float(np.sum(np.abs(np.log(c)))),
    )[: int(max_starts)]

    def fit(x0: NDArray[np.float64], origin: str) -> StartResult:
        res = _fit_from(model, tgt, x0, int(max_nfev))
        return StartResult(
            start=x0,
            origin=origin,
            log_scale=np.asarray(res.x, dtype=np.float64),
            cost=float(res.cost),
            nfev=int(res.nfev),
            status=int(res.status),
        )

    results = [fit(np.log(np.array(c)), "scan") for c in combos]
    # the best solution so far moved up and down on every joint: does the fit come back?
    first = min(results, key=lambda r: r.cost).log_scale
    results += [fit(first + d, f"best {d:+g}") for d in (PERTURBATION, -PERTURBATION)]
    best = min(results, key=lambda r: r.cost)
    solutions: list[NDArray[np.float64]] = []
    for r in sorted(results, key=lambda r: r.cost):
        if r.cost < 1e-6 and all(np.max(np.abs(r.log_scale - s)) > 0.05 for s in solutions):
            solutions.append(r.log_scale)
    x = best.log_scale
    run = model.run(x)
    mae = model.mae(x)
    prof = _profile(model, x, tgt) if profile and mae is not None else {}
    return Calibration(
        case=model.case,
        setup=setup,
        target=tgt,
        log_scale=x,
        gains=model.gains(x),
        x0=model.x0,
        mae=mae,
        residual=model.residual(x, tgt),
        starts=tuple(results),
        solutions=tuple(solutions),
        scan=scan,
        profile=prof,
        run=run,
        n_runs=model.n_runs,
        message=model.message(x),
    )


# ---------------------------------------------------------------------------- held-out


def calibrated_tuned(calibration: Calibration, tuned: Tuned) -> Tuned:
    """The ``Tuned`` (:mod:`hedgedyn.control.tuning`) of a calibration, built as
    :func:`~hedgedyn.paper.cases.base_gains` builds the reproduction's.

    Gains: the calibrated ones. ``e_max``, ``ec_max`` (the fuzzy universes' sizes, ``ke =
    6 / e_max``, ``kec = 3 / ec_max``): the peaks of the error and of its backward-difference
    rate in the calibrated PID's run. ``details``: the tuning's linear joint models with the
    calibrated gains' :math:`M_s` (``inf`` if the linear loop is unstable), IAE and peaks.

    Raises
    ------
    hedgedyn.errors.InputError
        If the calibration has no successful run.
    """
    run = calibration.run
    if run is None:
        raise InputError(
            f"the calibration for {calibration.setup.label()} has no successful PID run"
        )
    e = run.error
    ec = np.diff(e, axis=0) / DT
    q_ref = run.q_ref
    k = calibration.gains.as_array()
    details = []
    for j, d in enumerate(tuned.details):
        g = (float(k[0, j]), float(k[1, j]), float(k[2, j]))
        err = closed_loop_error(d.plant, g, q_ref[:, j] - q_ref[0, j], DT)
        details.append(
            JointTuning(
                kp=g[0],
                ki=g[1],
                kd=g[2],
                ms=max_sensitivity(d.plant, g, DT),
                iae=float(np.sum(np.abs(err)) * DT),
                plant=d.plant,
                e_max=float(np.max(np.abs(err))),
                ec_max=float(np.max(np.abs(np.diff(err))) / DT),
            )
        )
    return Tuned(
        gains=calibration.gains,
        details=tuple(details),
        e_max=np.max(np.abs(e), axis=0),
        ec_max=np.max(np.abs(ec), axis=0),
    )


#: Names of the held-out runs of :func:`predict`, in report order.
PREDICTED: tuple[str, ...] = ("FPID", "ANFIS-PID expert", "ANFIS-PID optimised")


@dataclass(frozen=True, slots=True)
class Prediction:
    """A calibration and the held-out runs made with it (:func:`predict`)."""

    calibration: Calibration
    tuned: Tuned | None
    """The calibrated base gains and universes (None if the fit failed)."""
    runs: dict[str, SimulationResult]
    """Held-out runs by name (:data:`PREDICTED`); the calibrated PID's run is
    ``calibration.run``."""
    failed: dict[str, str] = field(default_factory=dict)
    """Held-out runs that failed or were not made, with the reason."""
    optimisation: dict[str, Any] = field(default_factory=dict)
    """The optimised source's re-optimisation for the calibrated gains, with keys ``rho``,
    ``iae_base``, ``iae_optimised`` (linear loops, rad s), ``iterations``, ``warnings``."""

    def metrics(self, name: str) -> Any:
        """:class:`~hedgedyn.simulation.metrics.TrackingMetrics` of ``"PID"`` or a held-out run."""
        if name == "PID":
            if self.calibration.run is None:
                raise InputError("the calibration has no successful PID run")
            return self.calibration.run.metrics()
        if name not in self.runs:
            raise InputError(f"no run {name!r}; have {['PID', *self.runs]}")
        return self.runs[name].metrics()


def _optimised_controller(
    plant: Any, case: Case, tuned: Tuned, max_iter: int
) -> tuple[PID, dict[str, Any]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        nets, report = train_optimised(
            plant, case, TrainSettings(max_iter=int(max_iter)), tuned=tuned
        )
    ke = E_RANGE[1] / tuned.e_max
    kec = EC_RANGE[1] / tuned.ec_max
    schedule = AnfisGainSchedule(nets, ke, kec, report["bounds"], source="optimised")
    ctrl = PID(
        gains=tuned.gains,
        dt=DT,
        u_max=plant.rated_voltage,
        name="ANFIS-PID",
        schedule=schedule,
        schedule_casadi=schedule.casadi_function(),
    )
    o = report["optimisation"]
    info = {
        "rho": o["rho"],
        "iae_base": o["iae_base"],
        "iae_optimised": o["iae_optimised"],
        "iterations": o["iterations"],
        "max_iter": int(max_iter),
        "warnings": [str(w.message) for w in caught],
    }
    return ctrl, info


def predict(
    calibration: Calibration,
    plant: Any = None,
    *,
    tuned: Tuned | None = None,
    optimised: bool = True,
    max_iter: int = OPTIMISED_MAX_ITER,
    t_final: float = T_FINAL,
) -> Prediction:
    """Run the held-out controllers with the calibrated unknowns and nothing else changed.

    FPID: :func:`~hedgedyn.paper.controllers.controller` ("FPID") with the calibrated
    ``Tuned`` (:func:`calibrated_tuned`). ANFIS-PID, expert source: the shipped networks
    (they learn the FPID's surfaces, which do not depend on the gains) with the calibrated
    universes.
    ANFIS-PID, optimised source: its schedule re-optimised on the linear joint models for the
    calibrated gains (:func:`hedgedyn.paper.anfis.train_optimised`, ``max_iter`` L-BFGS-B
    iterations) and the networks fitted to it. Same initial state and engine (``"rk4"``) as
    the calibration.

    Parameters
    ----------
    calibration : Calibration
    plant : HydraulicArm, optional
        The arm of the calibration (the default arm if omitted).
    tuned : Tuned, optional
        The tuned gains the calibration scaled (:func:`~hedgedyn.paper.cases.base_gains`).
    optimised : bool
        Also train and run the optimised source (about a minute).
    max_iter : int
        L-BFGS-B iterations of that re-optimisation.
    t_final : float
        Simulated time (s), as the calibration's.
    """
    arm = HydraulicArm.default() if plant is None else plant
    case = calibration.case
    if calibration.run is None or not calibration.fitted:
        reason = "the PID row was not fitted for this set-up: no prediction"
        return Prediction(calibration, None, {}, dict.fromkeys(PREDICTED, reason))
    tuned0 = base_gains(case, arm) if tuned is None else tuned
    cal_tuned = calibrated_tuned(calibration, tuned0)
    ref = reference(case)
    builders: dict[str, Any] = {
        "FPID": lambda: controller("FPID", arm, case=case, tuned=cal_tuned),
        "ANFIS-PID expert": lambda: controller(
            "ANFIS-PID", arm, case=case, tuned=cal_tuned, anfis_source="expert"
        ),
    }
    runs: dict[str, SimulationResult] = {}
    failed: dict[str, str] = {}
    info: dict[str, Any] = {}
    for name in PREDICTED:
        if name == "ANFIS-PID optimised":
            if not optimised:
                failed[name] = "not run (optimised=False)"
                continue
            ctrl, info = _optimised_controller(arm, case, cal_tuned, max_iter)
        else:
            ctrl = builders[name]()
        try:
            runs[name] = simulate(
                arm, ctrl, ref, t_final=t_final, dt=DT, x0=calibration.x0, engine="rk4"
            )
        except SimulationError as exc:
            failed[name] = str(exc)
    return Prediction(calibration, cal_tuned, runs, failed, info)


def at_solution(
    calibration: Calibration,
    log_scale: ArrayLike,
    plant: Any = None,
    *,
    tuned: Tuned | None = None,
    t_final: float = T_FINAL,
) -> Calibration:
    """The calibration moved to another of its solutions (e.g. ``calibration.solutions[1]``):
    gains, run, MAE and residual at ``log_scale``; scan and starts kept, no profile."""
    arm = HydraulicArm.default() if plant is None else plant
    tuned = base_gains(calibration.case, arm) if tuned is None else tuned
    model = PidRowModel(arm, calibration.case, calibration.setup, tuned, t_final=t_final)
    x = np.asarray(log_scale, dtype=np.float64)
    run = model.run(x)
    return replace(
        calibration,
        log_scale=x,
        gains=model.gains(x),
        mae=model.mae(x),
        residual=model.residual(x, calibration.target),
        profile={},
        run=run,
        n_runs=1,
        message=model.message(x),
    )


# ---------------------------------------------------------------------------- study


@dataclass(frozen=True, slots=True)
class CalibrationStudy:
    """The primary calibration and the family of set-ups (:func:`calibration_study`)."""

    case: str
    primary: Prediction
    """The reproduction's set-up (:class:`Setup` defaults) with every held-out run."""
    family: tuple[Prediction, ...]
    """The other set-ups (:data:`DEFAULT_FAMILY`), without the optimised source."""
    sampled_check: dict[str, Any] = field(default_factory=dict)
    """The primary calibrated PID re-run on the ``"sampled"`` (IDAS) engine, with keys
    ``mae`` and ``max_rel_diff`` (largest relative difference from the rk4 MAE); empty if not
    run."""
    equivalent: dict[str, Calibration] = field(default_factory=dict)
    """A diagnostic, computed after the predictions and never fed back into them. The
    fixed-gain PID (same set-up, one scale per joint) whose MAE matches the paper's FPID and
    ANFIS-PID rows ("top" case only) -- what the paper's controllers act like."""
    alternatives: tuple[Prediction, ...] = ()
    """Predictions at the other exact solutions of any set-up (:attr:`Calibration.solutions`
    beyond the best), FPID and expert ANFIS-PID only."""


def calibration_study(
    plant: Any = None,
    case: Case = "top",
    *,
    family: Sequence[Setup] = DEFAULT_FAMILY,
    optimised: bool = True,
    max_iter: int = OPTIMISED_MAX_ITER,
    sampled_check: bool = True,
    equivalents: bool = True,
    t_final: float = T_FINAL,
) -> CalibrationStudy:
    """Calibrate on the PID row for every set-up of ``family`` and predict the held-out rows.

    The first set-up of ``family`` is the primary one (all held-out runs, the optimised
    source included, and a check of the PID on the IDAS engine); the others get the FPID and
    the expert ANFIS-PID. What ``hedgedyn calibrate`` runs.

    Parameters
    ----------
    plant : HydraulicArm, optional
    case : {"top"}
        The paper's Table 1 is for ``"top"`` only (an InputError otherwise).
    family : sequence of Setup
        Set-ups, primary first.
    optimised : bool
        Train and run the optimised ANFIS source for the primary set-up.
    max_iter : int
        Its L-BFGS-B iterations.
    sampled_check : bool
        Re-run the primary calibrated PID on the ``"sampled"`` engine.
    equivalents : bool
        Compute :attr:`CalibrationStudy.equivalent` (two more fits, after the predictions).
    t_final : float
        Simulated time (s).
    """
    if check_case(case) != "top":
        raise InputError(
            f"the paper reports Table 1 for the 'top' case only: there is no PID row of "
            f"case {case!r} to calibrate on (calibrate() takes any target)"
        )
    arm = HydraulicArm.default() if plant is None else plant
    setups = list(family)
    if not setups:
        raise InputError("family must hold at least one Setup")
    tuned = base_gains(case, arm)
    out = []
    alternatives = []
    for k, setup in enumerate(setups):
        cal = calibrate(arm, case, setup, tuned=tuned, t_final=t_final, profile=k == 0)
        out.append(
            predict(
                cal,
                arm,
                tuned=tuned,
                optimised=optimised and k == 0,
                max_iter=max_iter,
                t_final=t_final,
            )
        )
        for sol in cal.solutions[1:]:
            alt = at_solution(cal, sol, arm, tuned=tuned, t_final=t_final)
            alternatives.append(predict(alt, arm, tuned=tuned, optimised=False, t_final=t_final))
    check: dict[str, Any] = {}
    primary = out[0].calibration
    if sampled_check and primary.run is not None:
        res = simulate(
            arm,
            PID(primary.gains, dt=DT, u_max=arm.rated_voltage, name="PID"),
            reference(case),
            t_final=t_final,
            dt=DT,
            x0=primary.x0,
            engine="sampled",
        )
        m = res.metrics().mae
        check = {"mae": m, "max_rel_diff": float(np.max(np.abs(m / primary.mae - 1.0)))}
    equivalent = {}
    if equivalents:
        for row in ("FPID", "ANFIS-PID"):
            equivalent[row] = calibrate(
                arm,
                case,
                primary.setup,
                target=TABLE1[row]["mae"],
                tuned=tuned,
                t_final=t_final,
                profile=False,
            )
    return CalibrationStudy(
        check_case(case), out[0], tuple(out[1:]), check, equivalent, tuple(alternatives)
    )


# ---------------------------------------------------------------------------- report


def _row(values: Any) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=float)]


def _prediction_json(p: Prediction) -> dict[str, Any]:
    c = p.calibration
    out: dict[str, Any] = {
        "setup": c.setup.as_dict(),
        "fitted": c.fitted,
        "unique": c.unique,
        "scale": _row(c.scale),
        "gains": {
            "kp": _row(c.gains.kp),
            "ki": _row(c.gains.ki),
            "kd": _row(c.gains.kd),
        },
        "q_start": _row(c.x0[: c.gains.n]),
        "residual": _row(c.residual),
        "starts": [
            {
                "origin": s.origin,
                "start_scale": _row(np.exp(s.start)),
                "scale": _row(np.exp(s.log_scale)),
                "cost": s.cost,
                "nfev": s.nfev,
                "status": s.status,
            }
            for s in c.starts
        ],
        "solutions": [_row(np.exp(s)) for s in c.solutions],
        "scan_base": c.scan.get("base"),
        "scan_crossings": [list(cr) for cr in c.scan["crossings"]],
        "n_runs": c.n_runs,
        "message": c.message,
        "runs": {},
        "failed": dict(p.failed),
    }
    if c.profile:
        out["profile"] = {
            "delta": _row(c.profile["delta"]),
            "cost": [_row(r) for r in c.profile["cost"]],
        }
    if c.run is not None:
        out["runs"]["PID"] = c.run.metrics().as_dict()
    for name, res in p.runs.items():
        out["runs"][name] = res.metrics().as_dict()
    for m in out["runs"].values():
        m["tracking_time"] = _row(m["tracking_time"])
    if p.tuned is not None:
        out["e_max"] = _row(p.tuned.e_max)
        out["ec_max"] = _row(p.tuned.ec_max)
        out["ms"] = _row([d.ms for d in p.tuned.details])
    if p.optimisation:
        out["optimisation"] = p.optimisation
    return out


def to_json(study: CalibrationStudy) -> dict[str, Any]:
    """The study as a JSON-ready dict (deterministic: no timings).

    Keys: ``case``, ``fitted_to`` (the paper's PID MAE row), ``paper`` (Table 1 and the PID
    tracking times of section 5), ``primary`` and ``family`` (per set-up: the fit, its starts,
    scan crossings, profile, and every run's metrics), ``sampled_check``.
    """
    check = {
        k: (_row(v) if isinstance(v, np.ndarray) else v) for k, v in study.sampled_check.items()
    }
    return {
        "case": study.case,
        "fitted_to": {"PID": {"mae": list(TABLE1["PID"]["mae"])}},
        "paper": {
            **{k: {kk: list(vv) for kk, vv in v.items()} for k, v in TABLE1.items()},
            "pid_tracking_times": list(PID_TRACKING_TIMES),
        },
        "primary": _prediction_json(study.primary),
        "family": [_prediction_json(p) for p in study.family],
        "alternatives": [_prediction_json(p) for p in study.alternatives],
        "sampled_check": check,
        "equivalent_pid": {
            row: {
                "fitted": c.fitted,
                "scale": _row(c.scale),
                "scale_over_pid": _row(c.scale / study.primary.calibration.scale),
                "gains": {"kp": _row(c.gains.kp), "ki": _row(c.gains.ki), "kd": _row(c.gains.kd)},
                "residual": _row(c.residual),
                "metrics": None if c.run is None else c.run.metrics().as_dict(),
            }
            for row, c in study.equivalent.items()
        },
    }


def _cell(ours: float | None, theirs: float) -> str:
    a = "   --   " if ours is None or not np.isfinite(ours) else f"{ours:8.5f}"
    return f"{a} / {theirs:8.5f}"


def _join(values: Any, fmt: str) -> str:
    return ", ".join(format(float(v), fmt) for v in values)


def _times(values: NDArray[np.float64]) -> str:
    return ", ".join("never" if not np.isfinite(v) else f"{v:.2f}" for v in values)


def _paper_ratio(row: str) -> NDArray[np.float64]:
    return 100 * np.array(TABLE1[row]["mae"]) / PAPER_PID_MAE


def _fit_lines(c: Calibration) -> list[str]:
    lines = [
        f"  scale s_j:    {_join(c.scale, '.4g')}",
        f"  Kp (V/rad):   {_join(c.gains.kp, '.4g')}",
        f"  Ki (V/rad/s): {_join(c.gains.ki, '.4g')}",
        f"  Kd (V s/rad): {_join(c.gains.kd, '.4g')}",
        f"  start q (rad): {_join(c.x0[: c.gains.n], '.4g')}",
        f"  log-residual: {_join(c.residual, '.1e')}  ({'fitted' if c.fitted else 'NOT fitted'})",
        f"  starts: {len(c.starts)}, reaching an exact fit: "
        f"{sum(s.cost < 1e-6 for s in c.starts)}; distinct exact solutions: "
        f"{len(c.solutions)}; crossings of the target in the one-joint scan: "
        + ", ".join(str(len(cr)) for cr in c.scan["crossings"]),
    ]
    if c.profile:
        delta, cost = c.profile["delta"], c.profile["cost"]
        mins = [
            "failed" if not np.isfinite(r).any() else f"{delta[int(np.nanargmin(r))]:+.2f}"
            for r in cost
        ]
        lines.append(
            "  profile of the cost along each log s_j (others fixed), minimum at: "
            + ", ".join(mins)
            + f" (grid step {delta[1] - delta[0]:.2f}, half-width {delta[-1]:g})"
        )
    return lines


def _family_lines(p: Prediction) -> list[str]:
    c = p.calibration
    pm = c.run.metrics()
    parts = []
    for name in ("FPID", "ANFIS-PID expert"):
        if name in p.runs:
            r = 100 * p.runs[name].metrics().mae / pm.mae
            parts.append(f"{name}/PID {_join(r, '.0f')} %")
        else:
            parts.append(f"{name} failed")
    return [
        f"    s = {_join(c.scale, '.3g')}: " + "; ".join(parts),
        f"      PID RMSE/MAE {_join(pm.rmse / pm.mae, '.2f')}; tracking "
        f"{_times(pm.tracking_time)} s; overshoot {_join(pm.overshoot, '.3f')} rad",
    ]


def _unfitted_lines(c: Calibration) -> list[str]:
    """Why a set-up was not fitted: the residual (or the failed run) and the scan's reach."""
    why = (
        f"the run at the fit's end failed: {c.message}"
        if c.mae is None
        else f"log-residual {_join(c.residual, '.2g')}"
    )
    lines = [f"  {c.setup.label()}: NOT fitted, the PID MAE row is out of reach ({why})"]
    if c.scan:
        mae = c.scan["mae"]
        ok = np.isfinite(mae)
        low = np.where(ok.any(axis=0), np.min(np.where(ok, mae, np.inf), axis=0), np.nan)
        lines.append(
            "      smallest MAE per joint in the one-joint scan (others at scale "
            f"{c.scan['base']:.3g}): {_join(low, '.3g')} rad; failed runs "
            f"{_join((~ok).sum(axis=0), '.0f')} of {mae.shape[0]}"
        )
    return lines


def format_report(study: CalibrationStudy) -> str:
    """The calibration in words and numbers: what was fitted, how well, whether uniquely,
    and every held-out number beside the paper's."""
    p = study.primary
    c = p.calibration
    lines = [
        f"Calibration on the paper's PID row -- case {study.case!r}, {T_FINAL:g} s at "
        f"{DT * 1e3:g} ms, engine 'rk4'",
        "FITTED (the only numbers in the fit): the PID's MAE per joint, by one scale s_j of",
        "the tuned gains per joint (Kp, Ki, Kd all times s_j), least squares in log-error.",
        "Everything else is PREDICTED with the fitted scales and nothing else changed.",
        "",
        f"Primary set-up: {c.setup.label()} (at rest on the trajectory's start).",
        *_fit_lines(c),
    ]
    if p.tuned is not None:
        lines.append(
            "  linear-loop M_s of the calibrated gains: "
            + ", ".join("inf" if not np.isfinite(d.ms) else f"{d.ms:.3g}" for d in p.tuned.details)
        )
    if study.sampled_check:
        lines.append(
            "  the calibrated PID on the IDAS ('sampled') engine: MAE within "
            f"{100 * study.sampled_check['max_rel_diff']:.2g} % of rk4's"
        )
    lines.append("")
    if c.run is None or not c.fitted:
        lines.append("The PID row could not be fitted: no prediction.")
        return "\n".join(lines)
    pid = c.run.metrics()
    lines.append("Table 1, each cell calibrated hedgedyn / paper (rad); ANFIS-PID: expert source")
    # an MAE block and an RMSE block, so that a row fits a terminal's 100 columns
    for key, label in (("mae", "MAE"), ("rmse", "RMSE")):
        pid_head = "PID MAE (fitted)" if key == "mae" else "PID RMSE"
        lines.append(
            f"{'joint':>5} | {pid_head:^19} | {'FPID ' + label:^19} | {'ANFIS-PID ' + label:^19}"
        )
        for j in range(c.gains.n):
            cells = [_cell(getattr(pid, key)[j], TABLE1["PID"][key][j])]
            for col, name in (("FPID", "FPID"), ("ANFIS-PID", "ANFIS-PID expert")):
                m = p.runs[name].metrics() if name in p.runs else None
                cells.append(_cell(getattr(m, key)[j] if m else None, TABLE1[col][key][j]))
            lines.append(f"{j + 1:>5} | " + " | ".join(cells))
    lines += ["", "MAE as % of the PID's (ours / paper):"]
    for col, name in (
        ("FPID", "FPID"),
        ("ANFIS-PID", "ANFIS-PID expert"),
        ("ANFIS-PID", "ANFIS-PID optimised"),
    ):
        if name in p.runs:
            ours = 100 * p.runs[name].metrics().mae / pid.mae
            lines.append(
                f"  {name:>19}: {_join(ours, '6.2f')} / {_join(_paper_ratio(col), '6.2f')}"
            )
    for name, why in p.failed.items():
        lines.append(f"  {name:>19}: {why}")
    if p.optimisation:
        o = p.optimisation
        lines.append(
            "  optimised source re-optimised for the calibrated gains: increment bound rho "
            f"{_join(o['rho'], '.2f')}; linear-loop IAE {_join(o['iae_base'], '.3g')} -> "
            f"{_join(o['iae_optimised'], '.3g')} rad s ({o['max_iter']} L-BFGS-B iterations)"
        )
    if "FPID" in p.runs:
        k = p.runs["FPID"].logs["gains"]  # (K+1, 3, n)
        k0 = c.gains.as_array()
        lines.append(
            f"  FPID gains over its run: mean Kp - Kp0 {_join(k[:, 0].mean(0) - k0[0], '+.3g')}"
            f" V/rad; Kp < 0 in {_join(100 * (k[:, 0] < 0).mean(0), '.0f')} % of samples; "
            f"mean Ki - Ki0 {_join(k[:, 1].mean(0) - k0[1], '+.2g')} V/(rad s)"
        )
    paper_ratio = np.array(TABLE1["PID"]["rmse"]) / PAPER_PID_MAE
    lines += [
        "",
        "The PID's behaviour, predicted / the paper's (section 5):",
        f"  RMSE/MAE:        {_join(pid.rmse / pid.mae, '.3f')} / {_join(paper_ratio, '.3f')}",
        f'  overshoot (rad): {_join(pid.overshoot, ".4f")} / "relatively large"',
        f"  tracking time (s; error within {pid.band:g} rad to the end): "
        f"{_times(pid.tracking_time)} / {_join(PID_TRACKING_TIMES, 'g')}",
    ]
    if study.equivalent:
        lines += [
            "",
            "Diagnostic, after the predictions and not used by them: the fixed-gain PID (same",
            "set-up, one scale per joint) whose MAE matches each of the paper's rows:",
        ]
        for row, ec in study.equivalent.items():
            state = (
                "matches" if ec.fitted else "CANNOT match it (scale bound, runs outside physics)"
            )
            lines.append(
                f"  {row:>9} row: {state}: gains x {_join(ec.scale / c.scale, '.3g')} the "
                f"calibrated PID's (Kp {_join(ec.gains.kp, '.3g')}; "
                f"Ki {_join(ec.gains.ki, '.3g')})"
            )
            if ec.run is not None:
                m = ec.run.metrics()
                lines.append(
                    f"             its MAE {_join(m.mae, '.5f')}, RMSE {_join(m.rmse, '.5f')}"
                    f" (paper's RMSE {_join(TABLE1[row]['rmse'], '.5f')})"
                )
        lines.append(
            "  (the paper's increment ranges: |dKp| <= 3 V/rad, |dKi| <= 0.03 V/(rad s), "
            "|dKd| <= 0.6 V s/rad)"
        )
    if study.family:
        lines += [
            "",
            "Family of set-ups, each fitted to the PID MAE row alone (FPID, expert ANFIS-PID "
            "predicted):",
        ]
        for fp in (p, *study.family):
            fc = fp.calibration
            if not fc.fitted:
                lines += _unfitted_lines(fc)
                continue
            lines.append(
                f"  {fc.setup.label()}: fitted ({len(fc.solutions)} exact solution"
                f"{'s' if len(fc.solutions) > 1 else ''})"
            )
            same = [a for a in study.alternatives if a.calibration.setup == fc.setup]
            for q in (fp, *same):
                lines += _family_lines(q)
        lines.append(
            f"  paper: FPID/PID {_join(_paper_ratio('FPID'), '.0f')} %; ANFIS-PID/PID "
            f"{_join(_paper_ratio('ANFIS-PID'), '.2f')} %; RMSE/MAE {_join(paper_ratio, '.2f')}"
            f"; tracking {_join(PID_TRACKING_TIMES, 'g')} s"
        )
    return "\n".join(fit_lines(lines))
