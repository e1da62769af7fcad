r"""The ANFIS-PID controller of the seed paper (section 4.4.2) and its training data.

Structure (per joint, as the fuzzy PID of section 4.4.1):

* inputs: the quantised, saturated error and error rate,
  :math:`E = \operatorname{sat}_{[-6, 6]}(k_e e)`, :math:`EC = \operatorname{sat}_{[-3,3]}(k_{ec}
  \dot e)` with the fuzzy PID's factors :math:`k_e = 6/e_{max}`, :math:`k_{ec} = 3/\dot e_{max}`
  from :class:`hedgedyn.control.tuning.Tuned`;
* one first-order Takagi-Sugeno ANFIS per PID parameter increment
  (:math:`\Delta K_p, \Delta K_i, \Delta K_d`), each the paper's 2 x 7 Gaussian grid
  (49 rules, Eq. 18-23), trained by Jang's hybrid rule (:mod:`hedgedyn.anfis.training`);
* the increments enter the same discrete PID law as PID and fuzzy PID
  (:class:`hedgedyn.control.PID`, :math:`K = K_0 + \Delta K`), each saturated to its
  training source's increment range.

The paper trains on "the given input and output data" without saying where it comes from.
Two sources are provided (:data:`SOURCES`):

``"expert"``
    The fuzzy PID's own surfaces: the Mamdani system
    :func:`hedgedyn.control.fuzzy_pid.fuzzy_pid_fis` is sampled on a grid of
    :math:`[-6, 6] \times [-3, 3]` and the three networks learn it (ANFIS learning the expert
    knowledge). One set of three networks is shared by all joints,
    exactly as the fuzzy PID shares its FIS: the inputs are normalised by the per-joint
    quantisation factors and the increments are in the paper's absolute units.
``"optimised"``
    A schedule found offline on the plant model (:func:`optimise_schedule`): the 49 constant
    consequents of a zero-order Sugeno table per increment and joint (same Gaussian grid)
    minimise the tracking IAE of the linearised joint's discrete closed loop, within a box
    of relative increments :math:`|\Delta K| \le \rho_j K_0` whose every frozen gain triple
    keeps the maximum sensitivity :math:`M_s \le 2` (:func:`robust_increment_bound`); the
    ANFIS networks then learn the optimised tables. Networks are per joint (12 in all):
    each joint's linear model and increment bounds differ. Optimised per case ("top",
    "side"), since the reference enters the objective.

This module is general (any plant, gains and reference): the design tools, the schedule
:class:`AnfisGainSchedule` (vectorised over joints) and its persistence (:func:`save_networks`,
:func:`load_networks`). The networks of the paper's Table 1, trained for its two cases and
shipped with hedgedyn, are loaded by :func:`hedgedyn.paper.anfis.anfis_pid_schedule`.
"""

from __future__ import annotations

import itertools
import json
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._io import make_output_dir, write_json
from hedgedyn.anfis.network import Anfis
from hedgedyn.control.fuzzy_pid import (
    DKD_RANGE,
    DKI_RANGE,
    DKP_RANGE,
    E_RANGE,
    EC_RANGE,
    fuzzy_pid_fis,
    require_finite_errors,
)
from hedgedyn.control.tuning import max_sensitivity
from hedgedyn.errors import DataNotFoundError, InputError, InputTypeError
from hedgedyn.fuzzy import write_fis
from hedgedyn.fuzzy.lookup import DEFAULT_LOOKUP_POINTS, tabulate

__all__ = [
    "OUTPUTS",
    "SOURCES",
    "AnfisGainSchedule",
    "OptimisedSchedule",
    "TrainSettings",
    "expert_training_data",
    "fit_network",
    "linear_loop_iae",
    "load_networks",
    "optimise_schedule",
    "robust_increment_bound",
    "save_networks",
    "source_folder",
    "table_network",
    "train_expert",
    "training_inputs",
]

#: Names of the three networks' outputs, in the order of :class:`hedgedyn.control.PID`'s
#: schedule rows (Kp, Ki, Kd).
OUTPUTS: tuple[str, str, str] = ("dKp", "dKi", "dKd")
#: Training-data sources (module docstring).
SOURCES: tuple[str, str] = ("expert", "optimised")
#: The paper's increment universes (section 4.4.1), the expert source's output bounds.
EXPERT_BOUNDS: tuple[tuple[float, float], ...] = (DKP_RANGE, DKI_RANGE, DKD_RANGE)
#: Robustness bound of the optimised source: every frozen gain triple of the increment box
#: keeps M_s <= 2.0, the upper end of the range 1.2-2.0 recommended by Astrom and Hagglund,
#: "Advanced PID Control" (ISA 2006), section 4.4 (the base gains are tuned to M_s <= 1.7).
MS_MAX_OPTIMISED: float = 2.0

_FORMAT = "hedgedyn.anfis_pid"
_FORMAT_VERSION = 1
_N_MF = 7
_INPUT_RANGES = np.array([E_RANGE, EC_RANGE], dtype=np.float64)


def _check_source(source: str) -> str:
    if source not in SOURCES:
        raise InputError(f"source must be one of {SOURCES}, got {source!r}")
    return source


def source_folder(source: str, case: str) -> str:
    """Sub-folder name of a source's networks: ``"expert"`` or ``"optimised_<case>"``."""
    return "expert" if _check_source(source) == "expert" else f"optimised_{case}"


# ---------------------------------------------------------------------------- settings


@dataclass(frozen=True, slots=True)
class TrainSettings:
    """Settings of :func:`train_expert` / :func:`hedgedyn.paper.anfis.train_optimised` (the
    shipped defaults).

    All are assumed design choices (the paper gives none), chosen so that training is quick
    (a few seconds) and the fit error is well below the increments' resolution.
    """

    epochs: int = 100
    """Hybrid-learning epochs per network (MATLAB's ``anfis`` default is 10; 100 reach the
    flat part of the learning curve on these surfaces)."""
    n_grid: int = 41
    """Training points per input axis: an ``n_grid x n_grid`` grid of [-6, 6] x [-3, 3]
    (41: spacing 0.3 in E, a twentieth of an MF spacing of 2)."""
    n_validation: int = 1000
    """Uniform random validation points (the network of the best validation epoch is kept)."""
    seed: int = 0
    """Seed of the validation points (``numpy.random.default_rng``)."""
    max_iter: int = 200
    """L-BFGS-B iterations of the offline optimisation (optimised source), per joint."""

    def __post_init__(self) -> None:
        for name in ("epochs", "n_grid", "n_validation", "max_iter"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise InputError(f"{name} must be a positive integer, got {v!r}")
        if self.n_grid < 2 * _N_MF:
            raise InputError(
                f"n_grid must be >= {2 * _N_MF} (two points per MF), got {self.n_grid}"
            )
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InputError(f"seed must be a non-negative integer, got {self.seed!r}")

    def as_dict(self) -> dict[str, int]:
        """The settings as a JSON-ready dict."""
        return {
            "epochs": int(self.epochs),
            "n_grid": int(self.n_grid),
            "n_validation": int(self.n_validation),
            "seed": int(self.seed),
            "max_iter": int(self.max_iter),
        }


def training_inputs(settings: TrainSettings) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Grid training inputs (n_grid^2, 2) over [-6, 6] x [-3, 3] and seeded uniform
    validation inputs (n_validation, 2)."""
    g = np.linspace(*E_RANGE, settings.n_grid)
    h = np.linspace(*EC_RANGE, settings.n_grid)
    X = np.stack(np.meshgrid(g, h, indexing="ij"), axis=-1).reshape(-1, 2)
    rng = np.random.default_rng(settings.seed)
    Xv = (
        _INPUT_RANGES[:, 0]
        + rng.random((settings.n_validation, 2)) * np.diff(_INPUT_RANGES, axis=1).ravel()
    )
    return X, Xv


def expert_training_data(
    settings: TrainSettings = TrainSettings(),
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Samples of the fuzzy PID's surfaces (source ``"expert"``).

    Returns
    -------
    X : ndarray, shape (n_grid**2, 2)
        Grid of (E, EC) over [-6, 6] x [-3, 3].
    Y : ndarray, shape (n_grid**2, 3)
        ``fuzzy_pid_fis().evaluate(X)``: columns ΔKp, ΔKi, ΔKd.
    Xv, Yv : ndarray, shapes (n_validation, 2), (n_validation, 3)
        Seeded uniform random validation points and their FIS outputs.
    """
    fis = fuzzy_pid_fis()
    X, Xv = training_inputs(settings)
    return X, np.atleast_2d(fis.evaluate(X)), Xv, np.atleast_2d(fis.evaluate(Xv))


def _grid_network(name: str) -> Anfis:
    return Anfis.grid(
        2, _N_MF, _INPUT_RANGES, "gaussmf", input_names=("E", "EC"), output_name=name
    )


def fit_network(
    X: NDArray[np.float64],
    y: NDArray[np.float64],
    Xv: NDArray[np.float64],
    yv: NDArray[np.float64],
    name: str,
    epochs: int,
) -> tuple[Anfis, dict[str, Any]]:
    """Fit a 7 x 7 Gaussian grid network to ``(X, y)``, keeping the best validation epoch.

    Returns the network and its fit report (training and validation RMSE, best epoch, the
    target's range).
    """
    net = _grid_network(name)
    hist = net.fit(X, y, epochs=epochs, validation=(Xv, yv))
    return net, {
        "train_rmse": hist.best_train_rmse,
        "validation_rmse": hist.best_validation_rmse,
        "initial_train_rmse": float(hist.train_rmse[0]),
        "best_epoch": hist.best_epoch,
        "target_range": [float(min(y.min(), yv.min())), float(max(y.max(), yv.max()))],
    }


def train_expert(
    settings: TrainSettings = TrainSettings(),
    *,
    on_step: Callable[[str], None] | None = None,
) -> tuple[list[Anfis], dict[str, Any]]:
    """Train the three shared networks on the fuzzy PID's surfaces (source ``"expert"``).

    Parameters
    ----------
    settings : TrainSettings
        Training settings.
    on_step : callable, optional
        Called with a label (``"dKp fit"``, ...) when each of the three fits is done, for
        progress reporting (:func:`hedgedyn.paper.anfis.train_networks` drives a bar with it).

    Returns
    -------
    networks : list of Anfis
        ΔKp, ΔKi, ΔKd networks.
    report : dict
        Fit RMSE per output (training grid and validation points, in the increment's units)
        and the settings; written into the manifest.
    """
    X, Y, Xv, Yv = expert_training_data(settings)
    nets, fits = [], {}
    for k, name in enumerate(OUTPUTS):
        net, fit = fit_network(X, Y[:, k], Xv, Yv[:, k], name, settings.epochs)
        nets.append(net)
        fits[name] = fit
        if on_step is not None:
            on_step(f"{name} fit")
    report = {
        "source": "expert",
        "shared_across_joints": True,
        "bounds": [list(b) for b in EXPERT_BOUNDS],
        "fit": fits,
    }
    return nets, report


# ---------------------------------------------------------------------------- optimised


def robust_increment_bound(
    plant: tuple[NDArray[np.float64], NDArray[np.float64]],
    gains: ArrayLike,
    dt: float,
    *,
    ms_max: float = MS_MAX_OPTIMISED,
    step: float = 0.01,
    n_check: int = 5,
) -> float:
    """Largest relative increment bound :math:`\\rho` with :math:`M_s \\le M_{s,max}` in the box.

    :math:`\\rho` is increased in steps of ``step`` while every frozen gain triple
    :math:`K_0 (1 + \\rho s)`, :math:`s` on an ``n_check**3`` grid of :math:`[-1, 1]^3`, gives a
    stable discrete loop with :func:`~hedgedyn.control.tuning.max_sensitivity`
    :math:`\\le M_{s,max}`.

    Parameters
    ----------
    plant : (num, den)
        ZOH model of the joint (:attr:`hedgedyn.control.tuning.JointTuning.plant`).
    gains : array_like, shape (3,)
        Base gains ``(Kp0, Ki0, Kd0)``.
    dt : float
        Sampling period (s).
    """
    k0 = np.asarray(gains, dtype=np.float64)
    corners = np.array(list(itertools.product(np.linspace(-1.0, 1.0, n_check), repeat=3)))
    best = 0.0
    for i in range(1, round(1.0 / step)):
        rho = i * step
        if any(max_sensitivity(plant, tuple(k0 * (1.0 + rho * s)), dt) > ms_max for s in corners):
            break
        best = rho
    return best


def table_network(table: NDArray[np.float64], name: str) -> Anfis:
    """The zero-order Sugeno network with the grid MFs and constants ``table`` (49,)."""
    g = _grid_network(name)
    return Anfis(
        g.mf_types,
        g.premise_parameters,
        g.rules,
        np.asarray(table, dtype=np.float64).reshape(-1, 1),
        input_ranges=_INPUT_RANGES,
        input_names=("E", "EC"),
        output_name=name,
    )


def _linear_loop_function(
    plant: tuple[NDArray[np.float64], NDArray[np.float64]],
    gains: NDArray[np.float64],
    scale: NDArray[np.float64],
    ke: float,
    kec: float,
    dt: float,
    n_samples: int,
    smoothing: float,
) -> Any:
    """CasADi ``J(theta[147], r[1, N]) -> (iae, grad)`` of the scheduled linear loop.

    The loop (zero initial state; the reference starts at 0, so :math:`e_{-1} = e_0 = 0` as
    after a PID reset), for k = 0..N-1::

        y_k = C x_k;  e_k = r_k - y_k;  d_k = (e_k - e_{k-1}) / dt
        dK_k = scale * (table^T wbar(sat(ke e_k), sat(kec d_k)))      (zero-order Sugeno)
        I_k = I_{k-1} + dt (Ki0 + dKi_k) e_k
        u_k = (Kp0 + dKp_k) e_k + I_k + (Kd0 + dKd_k) d_k
        x_{k+1} = A x_k + B u_k

    the law of :class:`hedgedyn.control.PID` without filter; the valve saturation is left
    out (the linear loops' voltages stay far below it; :func:`optimise_schedule` checks).
    ``iae = dt * sum(sqrt(e_k^2 + s^2) - s)`` (|e| smoothed over ``s`` for the gradient).
    """
    # scipy.signal pulls in scipy.stats (~0.5 s of import): imported where needed, so
    # that `import hedgedyn` and a cached `hedgedyn table1` do not pay for it
    import casadi as ca
    from scipy import signal

    num, den = plant
    num_p = np.concatenate([np.zeros(len(den) - len(num)), num])
    with warnings.catch_warnings():
        # The ZOH numerators are ~1e-7 (rad per V per sample); SciPy flags such small
        # coefficients as "badly conditioned", but the realisation is exact (checked against
        # hedgedyn.control.tuning.closed_loop_error in the tests).
        warnings.simplefilter("ignore", signal.BadCoefficients)
        A, B, C, _ = signal.tf2ss(num_p, den)
    nx = A.shape[0]
    g = _grid_network("table")
    (pe, pc) = g.premise_parameters
    th = ca.SX.sym("theta", 3 * 49)
    table = ca.reshape(th, 49, 3)
    s = ca.SX.sym("s", nx + 2)
    r = ca.SX.sym("r")
    x, integ, e_prev = s[:nx], s[nx], s[nx + 1]
    e = r - ca.mtimes(ca.DM(C), x)
    d = (e - e_prev) / dt
    E = ca.fmin(ca.fmax(ke * e, E_RANGE[0]), E_RANGE[1])
    EC = ca.fmin(ca.fmax(kec * d, EC_RANGE[0]), EC_RANGE[1])
    le = -0.5 * ((E - ca.DM(pe[:, 1])) / ca.DM(pe[:, 0])) ** 2
    lc = -0.5 * ((EC - ca.DM(pc[:, 1])) / ca.DM(pc[:, 0])) ** 2
    rules = g.rules
    L = ca.vertcat(*[le[int(a)] + lc[int(b)] for a, b in rules])
    w = ca.exp(L - ca.mmax(L))
    w = w / ca.sum1(w)
    dk = ca.mtimes(table.T, w) * ca.DM(scale)
    kp, ki, kd = gains[0] + dk[0], gains[1] + dk[1], gains[2] + dk[2]
    integ_new = integ + dt * ki * e
    u = kp * e + integ_new + kd * d
    x_new = ca.mtimes(ca.DM(A), x) + ca.DM(B) * u
    cost = ca.sqrt(e * e + smoothing**2) - smoothing
    step = ca.Function("step", [s, r, th], [ca.vertcat(x_new, integ_new, e), cost, u])
    sim = step.mapaccum("loop", n_samples)
    R = ca.MX.sym("r", 1, n_samples)
    TH = ca.MX.sym("theta", 3 * 49)
    _, costs, us = sim(ca.MX.zeros(nx + 2), R, ca.repmat(TH, 1, n_samples))
    J = dt * ca.sum2(costs)
    return ca.Function(
        "linear_iae",
        [TH, R],
        [J, ca.gradient(J, TH), ca.mmax(ca.fabs(us))],
        ["theta", "r"],
        ["iae", "grad", "u_peak"],
    )


def linear_loop_iae(
    plant: tuple[NDArray[np.float64], NDArray[np.float64]],
    gains: ArrayLike,
    table: ArrayLike,
    scale: ArrayLike,
    ke: float,
    kec: float,
    reference: ArrayLike,
    dt: float,
) -> float:
    """IAE (rad s, exact :math:`|e|`) of a linearised joint under a tabulated schedule.

    Parameters
    ----------
    plant : (num, den)
        ZOH model of the joint.
    gains : array_like, shape (3,)
        Base gains.
    table : array_like, shape (49, 3)
        Normalised zero-order consequents per rule (rows: rule ``7 i + j`` for E-MF ``i``,
        EC-MF ``j``; columns ΔKp, ΔKi, ΔKd); the increment is ``scale * table^T wbar``.
    scale : array_like, shape (3,)
        Increment units per output.
    ke, kec : float
        Quantisation factors.
    reference : array_like, shape (N,)
        Joint reference as a deviation from its start (rad), one value per sample.
    dt : float
        Sampling period (s).
    """
    r = np.asarray(reference, dtype=np.float64)[None, :]
    f = _linear_loop_function(
        plant, np.asarray(gains, float), np.asarray(scale, float), ke, kec, dt, r.shape[1], 0.0
    )
    return float(f(np.asarray(table, float).reshape(49, 3).T.ravel(), r)[0])


@dataclass(frozen=True, slots=True)
class OptimisedSchedule:
    """Result of :func:`optimise_schedule` for one case."""

    tables: NDArray[np.float64]
    """Optimised increments, shape (n_joints, 49, 3), in the gains' units (V/rad, ...)."""
    rho: NDArray[np.float64]
    """Relative increment bound per joint, shape (n_joints,)."""
    bounds: NDArray[np.float64]
    """Absolute increment bound ``rho_j K0`` per joint and output, shape (n_joints, 3)."""
    iae_base: NDArray[np.float64]
    """Linear-loop IAE with the base gains (rad s), per joint."""
    iae_optimised: NDArray[np.float64]
    """Linear-loop IAE with the optimised schedule (rad s), per joint."""
    iterations: tuple[int, ...]
    """L-BFGS-B iterations per joint."""
    messages: tuple[str, ...]
    """L-BFGS-B exit messages per joint."""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready description (floats exact through ``json``)."""
        return {
            "tables": self.tables.tolist(),
            "rho": self.rho.tolist(),
            "bounds": self.bounds.tolist(),
            "iae_base": self.iae_base.tolist(),
            "iae_optimised": self.iae_optimised.tolist(),
            "iterations": list(self.iterations),
            "messages": list(self.messages),
        }


def optimise_schedule(
    tuned: Any,
    reference: Any,
    *,
    dt: float = 1e-3,
    t_final: float = 10.0,
    max_iter: int = 200,
    ms_max: float = MS_MAX_OPTIMISED,
    on_step: Callable[[str], None] | None = None,
) -> OptimisedSchedule:
    """Offline optimisation of the gain schedule on the linearised joints (source ``"optimised"``).

    Per joint ``j``: the normalised table :math:`\\theta \\in [-1, 1]^{49 \\times 3}` (the
    49 constant consequents of a zero-order Sugeno system on the fuzzy PID's 7 x 7 Gaussian
    grid, per increment) minimises :math:`\\mathrm{IAE}(\\theta)/\\mathrm{IAE}(0)` of the
    discrete closed loop on the joint's ZOH model (``_linear_loop_function``), tracking
    the case's reference over ``t_final``; the increments are
    :math:`\\Delta K = \\rho_j K_0 \\odot \\theta^T \\bar w(E, EC)` with
    :math:`\\rho_j` = :func:`robust_increment_bound`. SciPy's L-BFGS-B from
    :math:`\\theta = 0` (the base PID) with CasADi's reverse-mode gradient; no random numbers,
    so the result is deterministic.

    Parameters
    ----------
    tuned : hedgedyn.control.tuning.Tuned
        Base gains, linear models and quantisation bounds of the case.
    reference : callable
        The case's reference ``t -> (q, qd, qdd)``.
    dt, t_final : float
        Sampling period and horizon (s), as Table 1.
    max_iter : int
        L-BFGS-B iteration limit per joint.
    ms_max : float
        Robustness bound of the increment box.
    on_step : callable, optional
        Called with a label (``"joint 1 schedule"``, ...) when each joint's optimisation is
        done (the optimisation takes about ten seconds per joint), for progress reporting.
    """
    # scipy.optimize pulls in scipy.stats (~0.5 s of import): imported where needed, so
    # that `import hedgedyn` and a cached `hedgedyn table1` do not pay for it
    from scipy import optimize

    t = np.arange(round(t_final / dt) + 1) * dt
    q_ref = np.asarray(reference(t)[0], dtype=np.float64)
    K0 = tuned.gains.as_array()
    n = K0.shape[1]
    ke = E_RANGE[1] / tuned.e_max
    kec = EC_RANGE[1] / tuned.ec_max
    tables, rhos, iae0, iae1, its, msgs = [], [], [], [], [], []
    for j in range(n):
        d = tuned.details[j]
        rho = robust_increment_bound(d.plant, K0[:, j], dt, ms_max=ms_max)
        scale = rho * K0[:, j]
        r = (q_ref[:, j] - q_ref[0, j])[None, :]
        f = _linear_loop_function(
            d.plant, K0[:, j], scale, ke[j], kec[j], dt, r.shape[1], 1e-3 * d.e_max
        )
        exact = _linear_loop_function(d.plant, K0[:, j], scale, ke[j], kec[j], dt, r.shape[1], 0.0)
        j0 = float(f(np.zeros(147), r)[0])

        def fun(theta: NDArray[np.float64], f=f, r=r, j0=j0) -> tuple[float, NDArray]:
            val, grad, _ = f(theta, r)
            return float(val) / j0, np.asarray(grad, dtype=np.float64).ravel() / j0

        res = optimize.minimize(
            fun,
            np.zeros(147),
            jac=True,
            method="L-BFGS-B",
            bounds=[(-1.0, 1.0)] * 147,
            options={"maxiter": int(max_iter)},
        )
        theta = np.asarray(res.x, dtype=np.float64)
        base_iae, _, _ = exact(np.zeros(147), r)
        opt_iae, _, u_peak = exact(theta, r)
        if float(opt_iae) > float(base_iae):  # never worse than the start (the base PID)
            theta = np.zeros(147)
            opt_iae = base_iae
        if float(u_peak) >= 10.0:
            warnings.warn(
                f"joint {j + 1}: the optimised linear loop reaches {float(u_peak):.3g} V; the "
                "valve saturation, left out of the linear model, would act",
                stacklevel=2,
            )
        tables.append(theta.reshape(3, 49).T * scale)
        rhos.append(rho)
        iae0.append(float(base_iae))
        iae1.append(float(opt_iae))
        its.append(int(res.nit))
        msgs.append(str(res.message))
        if on_step is not None:
            on_step(f"joint {j + 1} schedule")
    rho_a = np.array(rhos)
    return OptimisedSchedule(
        tables=np.array(tables),
        rho=rho_a,
        bounds=rho_a[:, None] * K0.T,
        iae_base=np.array(iae0),
        iae_optimised=np.array(iae1),
        iterations=tuple(its),
        messages=tuple(msgs),
    )


# ---------------------------------------------------------------------------- schedule


class AnfisGainSchedule:
    """The ANFIS-PID gain schedule ``(e, ec) -> (3, n_joints)``, vectorised over joints.

    Parameters
    ----------
    networks : sequence (per joint) of sequences (ΔKp, ΔKi, ΔKd) of Anfis
        Two-input ``gaussmf`` networks sharing one rule list (e.g. the 49-rule grid). Pass
        the same three networks for every joint to share them.
    ke, kec : array_like, shape (n_joints,)
        Quantisation factors (1/rad, s/rad): ``E = sat(ke e)``, ``EC = sat(kec ec)`` to
        [-6, 6] x [-3, 3].
    bounds : array_like, shape (n_joints, 3, 2)
        Each increment is saturated to ``[lower, upper]``.
    source : str
        Label (``"expert"`` / ``"optimised"``) for tables and plots.

    Notes
    -----
    The networks' parameters are stacked once into arrays of shape (3, n_joints, ...), so a
    call is a fixed number of NumPy operations on (3, n_joints, 49) arrays with no Python
    loop over joints or outputs; the result equals every network's
    :meth:`Anfis.predict` at its joint's input (then saturated) to rounding.
    """

    def __init__(
        self,
        networks: Sequence[Sequence[Anfis]],
        ke: ArrayLike,
        kec: ArrayLike,
        bounds: ArrayLike,
        *,
        source: str = "custom",
    ) -> None:
        n = len(networks)
        if n == 0 or any(len(row) != 3 for row in networks):
            raise InputError("networks must hold three networks (ΔKp, ΔKi, ΔKd) per joint")
        rules = networks[0][0].rules
        for j, row in enumerate(networks):
            for k, net in enumerate(row):
                if not isinstance(net, Anfis):
                    raise InputTypeError(
                        f"networks[{j}][{k}] must be an Anfis, got {type(net).__name__}"
                    )
                if net.n_inputs != 2 or net.mf_types != ("gaussmf", "gaussmf"):
                    raise InputError(
                        f"networks[{j}][{k}] must be a 2-input gaussmf network, got "
                        f"{net.n_inputs} inputs of {net.mf_types}"
                    )
                if net.rules.shape != rules.shape or not np.array_equal(net.rules, rules):
                    raise InputError(f"networks[{j}][{k}] has a different rule list")
        self.ke = self._factor(ke, n, "ke")
        self.kec = self._factor(kec, n, "kec")
        b = np.array(bounds, dtype=np.float64)
        if b.shape != (n, 3, 2) or not np.all(np.isfinite(b)) or np.any(b[..., 0] > b[..., 1]):
            raise InputError(f"bounds must be finite (lower <= upper) of shape ({n}, 3, 2)")
        self.n_joints = n
        self.source = str(source)
        self._lo = np.ascontiguousarray(b[..., 0].T)  # (3, n)
        self._hi = np.ascontiguousarray(b[..., 1].T)
        m_e, m_c = networks[0][0].n_mfs
        # Rule incidence: L_r = sum of the log grades rule r uses (one matrix product).
        self._inc = np.zeros((m_e + m_c, rules.shape[0]))
        self._inc[rules[:, 0], np.arange(rules.shape[0])] = 1.0
        self._inc[m_e + rules[:, 1], np.arange(rules.shape[0])] = 1.0
        self._sel = np.array([0] * m_e + [1] * m_c)
        nets = [[networks[j][k] for j in range(n)] for k in range(3)]  # (3, n)
        self._networks = nets
        self._lookups: dict[Any, ca.Function] = {}
        self._c = np.array(
            [
                [np.concatenate([p[:, 1] for p in net.premise_parameters]) for net in row]
                for row in nets
            ]
        )  # (3, n, m_e + m_c)
        self._s = np.array(
            [
                [np.concatenate([p[:, 0] for p in net.premise_parameters]) for net in row]
                for row in nets
            ]
        )
        for net_row in nets:
            for net in net_row:
                if net.n_mfs != (m_e, m_c):
                    raise InputError("all networks must have the same number of MFs per input")
        cons = np.array([[self._first_order(net) for net in row] for row in nets])  # (3,n,R,3)
        self._p = np.ascontiguousarray(cons[..., 0])
        self._q = np.ascontiguousarray(cons[..., 1])
        self._r = np.ascontiguousarray(cons[..., 2])
        self._lower_in = _INPUT_RANGES[:, 0]
        self._upper_in = _INPUT_RANGES[:, 1]

    @staticmethod
    def _first_order(net: Anfis) -> NDArray[np.float64]:
        c = net.consequents
        if c.shape[1] == 1:
            return np.column_stack([np.zeros_like(c), np.zeros_like(c), c])
        return c

    @staticmethod
    def _factor(value: ArrayLike, n: int, name: str) -> NDArray[np.float64]:
        a = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()
        if not (np.all(np.isfinite(a)) and np.all(a > 0)):
            raise InputError(f"{name} must be positive and finite, got {a.tolist()}")
        return a

    def quantise(self, e: ArrayLike, ec: ArrayLike) -> NDArray[np.float64]:
        """Quantised, saturated inputs ``(E, EC)`` per joint, shape (n_joints, 2)."""
        e_a, ec_a = self._check(e, ec)
        out = np.empty((self.n_joints, 2))
        np.multiply(self.ke, e_a, out=out[:, 0])
        np.multiply(self.kec, ec_a, out=out[:, 1])
        np.clip(out, self._lower_in, self._upper_in, out=out)
        return out

    def _check(self, e: ArrayLike, ec: ArrayLike) -> tuple[NDArray, NDArray]:
        e_a = np.asarray(e, dtype=np.float64)
        ec_a = np.asarray(ec, dtype=np.float64)
        n = self.n_joints
        if e_a.shape != (n,) or ec_a.shape != (n,):
            raise InputError(
                f"e and ec must have shape ({n},) (one value per joint), got {e_a.shape} and "
                f"{ec_a.shape}"
            )
        require_finite_errors(e_a, ec_a)
        return e_a, ec_a

    def increments(self, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Saturated network outputs at quantised inputs ``Q`` (n_joints, 2): shape (3, n)."""
        z = (Q[:, self._sel] - self._c) / self._s  # (3, n, m_e + m_c)
        L = (z * z) @ self._inc  # -2 log w, (3, n, R)
        L -= L.min(axis=2, keepdims=True)
        w = np.exp(-0.5 * L)
        f = self._p * Q[:, 0, None] + self._q * Q[:, 1, None] + self._r
        out = (w * f).sum(axis=2) / w.sum(axis=2)
        return np.clip(out, self._lo, self._hi, out=out)

    def casadi_function(self, *, lookup: bool | int = False) -> Any:
        """The schedule as a ``casadi.Function`` ``(e[n], ec[n]) -> dk[3, n]`` (SX).

        The same quantisation, layers and saturation as :meth:`__call__`, for a compiled
        closed loop (``PID(schedule_casadi=...)``).

        Parameters
        ----------
        lookup : bool or int
            Evaluate the networks by lookup tables instead: per joint one cubic B-spline on a
            grid over E x EC holding its three networks' outputs
            (:func:`hedgedyn.fuzzy.lookup.tabulate` of :meth:`~hedgedyn.anfis.Anfis.predict`;
            an int gives the points per input, True the default 97). It makes the
            ``"continuous"`` engine's ANFIS-PID several times cheaper; its error against the
            exact schedule is tested (``tests/test_paper_controllers.py``: within 1 % of each
            increment's spread) and its effect on Table 1 measured in
            ``docs/theory/performance.rst``.
        """
        if lookup is not False:
            return self._lookup_function(lookup)
        n = self.n_joints
        e, ec = ca.SX.sym("e", n), ca.SX.sym("ec", n)
        rows = []
        for k in range(3):
            row = []
            for j in range(n):
                E = ca.fmin(ca.fmax(self.ke[j] * e[j], self._lower_in[0]), self._upper_in[0])
                EC = ca.fmin(ca.fmax(self.kec[j] * ec[j], self._lower_in[1]), self._upper_in[1])
                x = ca.vertcat(*[E if i == 0 else EC for i in self._sel])
                z = (x - ca.DM(self._c[k, j])) / ca.DM(self._s[k, j])
                L = ca.mtimes(ca.DM(self._inc.T), z * z)
                w = ca.exp(-0.5 * (L - ca.mmin(L)))
                f = ca.DM(self._p[k, j]) * E + ca.DM(self._q[k, j]) * EC + ca.DM(self._r[k, j])
                out = ca.dot(w, f) / ca.sum1(w)
                row.append(ca.fmin(ca.fmax(out, self._lo[k, j]), self._hi[k, j]))
            rows.append(ca.horzcat(*row))
        dk = ca.vertcat(*rows)
        return ca.Function("anfis_pid_schedule", [e, ec], [dk], ["e", "ec"], ["dk"])

    def _lookup_function(self, lookup: bool | int) -> ca.Function:
        if not isinstance(lookup, bool) and (
            not isinstance(lookup, (int, np.integer)) or lookup < 4
        ):
            raise InputError(f"lookup must be a bool or >= 4 points per input, got {lookup!r}")
        points = DEFAULT_LOOKUP_POINTS if lookup is True else int(lookup)
        if points in self._lookups:
            return self._lookups[points]
        n = self.n_joints
        e, ec = ca.SX.sym("e", n), ca.SX.sym("ec", n)
        # One table per joint holding its three networks (one B-spline evaluation for the
        # three increments); joints with the same networks (expert source) share it.
        tables: dict[tuple[int, ...], ca.Function] = {}
        cols = []
        for j in range(n):
            nets = tuple(self._networks[k][j] for k in range(3))
            key = tuple(id(net) for net in nets)
            if key not in tables:

                def exact(rows: NDArray[np.float64], nets: tuple[Anfis, ...] = nets) -> Any:
                    return np.column_stack([net.predict(rows) for net in nets])

                tables[key], _ = tabulate(
                    exact,
                    self._lower_in,
                    self._upper_in,
                    (points, points),
                    name=f"anfis_pid_table_{len(tables) + 1}",
                )
            E = ca.fmin(ca.fmax(self.ke[j] * e[j], self._lower_in[0]), self._upper_in[0])
            EC = ca.fmin(ca.fmax(self.kec[j] * ec[j], self._lower_in[1]), self._upper_in[1])
            out = tables[key](ca.vertcat(E, EC))
            cols.append(ca.fmin(ca.fmax(out, ca.DM(self._lo[:, j])), ca.DM(self._hi[:, j])))
        fn = ca.Function("anfis_pid_lookup", [e, ec], [ca.horzcat(*cols)], ["e", "ec"], ["dk"])
        self._lookups[points] = fn
        return fn

    def __call__(self, e: ArrayLike, ec: ArrayLike) -> NDArray[np.float64]:
        """Gain increments (ΔKp, ΔKi, ΔKd) per joint, shape (3, n_joints).

        Parameters
        ----------
        e : array_like, shape (n_joints,)
            Tracking errors (rad).
        ec : array_like, shape (n_joints,)
            Error rates (rad/s).

        Raises
        ------
        ValueError
            Wrong shape or a non-finite value (naming the joint).
        """
        return self.increments(self.quantise(e, ec))

    def __repr__(self) -> str:
        return f"AnfisGainSchedule(source={self.source!r}, n_joints={self.n_joints})"


# ---------------------------------------------------------------------------- persistence


def _network_files(source: str, n_joints: int) -> list[list[str]]:
    if source == "expert":
        return [[f"{name}.json" for name in OUTPUTS]]
    return [[f"joint{j + 1}_{name}.json" for name in OUTPUTS] for j in range(n_joints)]


def save_networks(
    directory: str | os.PathLike[str],
    networks: Sequence[Sequence[Anfis]],
    report: dict[str, Any],
    settings: TrainSettings,
) -> list[Path]:
    """Write networks (JSON, :meth:`Anfis.save`), MATLAB ``.fis`` exports and ``manifest.json``.

    Every file goes through hedgedyn's output helper (:mod:`hedgedyn._io`): atomic, with the
    permissions of the umask, the user's path in every error; the folder is created if
    needed (not its missing parents). The manifest is written last, so a folder with a
    manifest is complete.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = make_output_dir(directory, what="networks folder")
    names = _network_files(report["source"], len(networks))
    written = []
    for row, files in zip(networks, names, strict=True):
        for net, fname in zip(row, files, strict=True):
            path = out / fname
            net.save(path)
            fis_path = path.with_suffix(".fis")
            write_fis(net.to_fis(name=fis_path.stem), fis_path)
            written += [path, fis_path]
    manifest = {
        "format": _FORMAT,
        "version": _FORMAT_VERSION,
        "settings": settings.as_dict(),
        "networks": names,
        "outputs": list(OUTPUTS),
        **report,
    }
    written.append(write_json(out / "manifest.json", manifest, indent=1))
    return written


def load_networks(
    folder: str | os.PathLike[str],
) -> tuple[list[list[Anfis]], dict[str, Any]]:
    """Load networks written by :func:`save_networks` and their manifest.

    Parameters
    ----------
    folder : path
        A folder holding ``manifest.json`` and the networks it lists.

    Returns
    -------
    networks : list (per joint; one entry for shared networks) of [ΔKp, ΔKi, ΔKd]
    manifest : dict

    Raises
    ------
    hedgedyn.errors.DataNotFoundError
        If the folder has no manifest.
    hedgedyn.errors.InputError
        If the manifest is not a hedgedyn ANFIS-PID manifest.
    """
    folder = Path(folder)
    mpath = folder / "manifest.json"
    if not mpath.is_file():
        raise DataNotFoundError(
            f"no trained ANFIS-PID networks in {folder} (no manifest.json); run "
            "`hedgedyn train-anfis --out DIR`"
        )
    try:
        with open(mpath, encoding="utf-8") as fh:
            manifest = json.load(fh)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{mpath} is not a readable JSON manifest: {exc}") from None
    if (
        not isinstance(manifest, dict)
        or manifest.get("format") != _FORMAT
        or manifest.get("version") != _FORMAT_VERSION
    ):
        raise InputError(f"{mpath} is not a {_FORMAT} v{_FORMAT_VERSION} manifest")
    rows = manifest.get("networks")
    if (
        not isinstance(rows, list)
        or not rows
        or not all(isinstance(r, list) and r and all(isinstance(f, str) for f in r) for r in rows)
    ):
        raise InputError(
            f"{mpath}: 'networks' must list the network files of each joint (a list of lists "
            f"of file names), got {rows!r}"
        )
    nets = [[Anfis.load(folder / f) for f in row] for row in manifest["networks"]]
    return nets, manifest
