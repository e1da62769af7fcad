r"""Numbers that carry their error: the integration error of a run's tracking metrics.

A run's metrics (:meth:`~hedgedyn.simulation.SimulationResult.metrics`) are those of the
*integrated* loop. Where the controller tracks to a few micro-radians -- a model-based
controller on the nominal model -- the integrator's error can be all of it: we measured
the flatness feedforward + PID at an MAE of 1.5e-4 rad on the ``"continuous"`` engine where
the same loop at tighter tolerances gives 3e-6, then 2e-8 (its exact tracking error is zero).
This module estimates that error by a *check run*, the same loop integrated more accurately:

``"continuous"``, ``"sampled"``
    Every IDAS tolerance divided by :data:`ERROR_FACTOR` (100): ``reltol`` and the absolute
    tolerance of every kind of state, the algebraic accelerations' included, so their ratios
    (and the ``"continuous"`` engine's looser acceleration tolerance) are kept
    (:func:`tightened`). The check run's error is about 100 times smaller, so the error of
    each metric is :math:`|m - m_c|`. A controller's own states keep the tolerances it gives
    them (``atol`` of :class:`hedgedyn.control.ContinuousLaw`), tightened relatively by ``reltol``.
``"rk4"``
    Twice the RK4 substeps per sample, and Richardson's estimate for a method of order 4:
    :math:`|m - m_c|\, 2^4 / (2^4 - 1)`. The ``"idas"`` integrator of that engine takes no
    tolerances: it is refused (run the same loop on ``engine="sampled"``).

:func:`estimate_error` makes one check run (``hd.simulate(..., error_estimate=True)`` calls
it); :func:`resolve` tightens until every MAE and RMSE has an error below 1 % of it, or a
number of tightenings is reached -- the numbers then are upper bounds, and
:attr:`~hedgedyn.simulation.metrics.MetricError.resolved` says so. The tables of
:mod:`hedgedyn.paper` print through :func:`resolve`.

Both take a *runner*: a function of the engine's options that makes the run, e.g.
``functools.partial(hd.simulate, arm, ctrl, ref, x0=x0, engine="continuous")``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.plant import IdasOptions
from hedgedyn.simulation.continuous import DEFAULT_OPTIONS
from hedgedyn.simulation.metrics import MetricError, metric_error
from hedgedyn.simulation.result import SimulationResult

__all__ = [
    "ERROR_FACTOR",
    "MAX_TIGHTENINGS",
    "RK4_ORDER",
    "RK4_REFINEMENT",
    "RTOL",
    "check_options",
    "estimate_error",
    "format_metric",
    "resolve",
    "tightened",
]

#: How much tighter the check run of an IDAS engine is: every tolerance divided by 100.
ERROR_FACTOR: float = 100.0
#: The order of the classical Runge-Kutta method (Richardson's estimate on ``"rk4"``).
RK4_ORDER: int = 4
#: How many times more RK4 substeps the check run of the ``"rk4"`` engine takes.
RK4_REFINEMENT: int = 2
#: The target of the tables: a printed metric's relative error below 1 %.
RTOL: float = 0.01
#: How many times :func:`resolve` tightens by default: once, so that the check runs of the
#: IDAS engines stay at or above ``reltol`` 1e-10 (their defaults' 1e-6 / 100 / 100), where
#: IDAS still converges on these plants (``benchmarks/engines.py``'s reference tolerances).
MAX_TIGHTENINGS: int = 1

_TOLERANCES = (
    "reltol",
    "atol_angle",
    "atol_velocity",
    "atol_torque",
    "atol_acceleration",
    "atol_pressure",
)

Runner = Callable[..., SimulationResult]


def tightened(options: IdasOptions, factor: float = ERROR_FACTOR) -> IdasOptions:
    """``options`` with every tolerance divided by ``factor`` (their ratios kept).

    Parameters
    ----------
    options : IdasOptions
    factor : float
        Greater than 1.

    Raises
    ------
    hedgedyn.errors.InputTypeError
        If ``options`` is not an :class:`~hedgedyn.plant.IdasOptions`.
    hedgedyn.errors.InputError
        If ``factor`` is not a finite number above 1.
    """
    if not isinstance(options, IdasOptions):
        raise InputTypeError(
            f"options must be a hedgedyn.plant.IdasOptions, got {type(options).__name__}"
        )
    _check_factor(factor)
    return dataclasses.replace(
        options, **{name: getattr(options, name) / factor for name in _TOLERANCES}
    )


def _check_factor(factor: float) -> None:
    if isinstance(factor, bool) or not isinstance(factor, (int, float)):
        raise InputTypeError(f"factor must be a number, got {factor!r}")
    if not (math.isfinite(factor) and factor > 1):
        raise InputError(f"factor must be a finite number above 1, got {factor!r}")


def _idas_options(engine: str, options: Mapping[str, Any]) -> IdasOptions:
    given = options.get("options")
    if given is None:
        return DEFAULT_OPTIONS if engine == "continuous" else IdasOptions()
    if not isinstance(given, IdasOptions):
        raise InputTypeError(
            f"options['options'] must be a hedgedyn.plant.IdasOptions, got {type(given).__name__}"
        )
    return given


def _setting(engine: str, options: Mapping[str, Any], result: SimulationResult | None) -> str:
    if engine == "rk4":
        steps = result.stats.get("substeps") if result is not None else options.get("substeps")
        return f"{steps} RK4 substeps per sample"
    o = _idas_options(engine, options)
    return (
        f"IDAS reltol {o.reltol:.0e}, atol_angle {o.atol_angle:.0e} rad, "
        f"atol_acceleration {o.atol_acceleration:.0e} rad/s^2"
    )


def check_options(
    engine: str,
    options: Mapping[str, Any],
    result: SimulationResult,
    *,
    factor: float = ERROR_FACTOR,
) -> dict[str, Any]:
    """The engine options of the check run of ``result`` (made with ``options``).

    Parameters
    ----------
    engine : {"continuous", "sampled", "rk4"}
    options : mapping
        The engine options ``result`` was made with (as given to :func:`hedgedyn.simulate`).
    result : SimulationResult
        The run (``"rk4"``: its ``stats["substeps"]`` are doubled).
    factor : float
        Tolerance factor of the IDAS engines (:func:`tightened`).

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown engine, or ``"rk4"`` with ``integrator="idas"`` (no tolerances to
        tighten).
    """
    _check_engine(engine, options)
    out = dict(options)
    if engine in ("continuous", "sampled"):
        out["options"] = tightened(_idas_options(engine, options), factor)
        return out
    steps = result.stats.get("substeps")
    if not isinstance(steps, int) or steps < 1:
        raise InputError(f"the rk4 run reports no substeps (stats: {dict(result.stats)})")
    out["substeps"] = RK4_REFINEMENT * steps
    return out


def _check_engine(engine: str, options: Mapping[str, Any]) -> None:
    # refused before any run (check_options would refuse it after the first)
    if engine not in ("continuous", "sampled", "rk4"):
        raise InputError(f"engine must be 'continuous', 'sampled' or 'rk4', got {engine!r}")
    if engine == "rk4" and options.get("integrator", "rk4") != "rk4":
        raise InputError(
            "the error estimate of engine 'rk4' refines its RK4 substeps; "
            f"integrator={options.get('integrator')!r} has none (the same sampled loop with "
            "IDAS tolerances: engine='sampled')"
        )
    if engine != "rk4":
        _idas_options(engine, options)


def _with_error(
    engine: str,
    options: Mapping[str, Any],
    result: SimulationResult,
    check: SimulationResult,
    factor: float,
) -> SimulationResult:
    if engine == "rk4":
        steps = int(result.stats["substeps"])
        method = (
            f"Richardson, RK4 substeps {steps} -> {RK4_REFINEMENT * steps} (order {RK4_ORDER})"
        )
        richardson: tuple[float, int] | None = (float(RK4_REFINEMENT), RK4_ORDER)
    else:
        method, richardson = f"same loop, IDAS tolerances / {factor:g}", None
    if check.t.shape != result.t.shape:
        raise InputError(
            f"the check run has {check.t.size} samples, the run {result.t.size}: not the same loop"
        )
    err = metric_error(
        result.metrics(),
        check.metrics(),
        method=method,
        setting=_setting(engine, options, result),
        richardson=richardson,
    )
    return dataclasses.replace(result, metric_error=err)


def estimate_error(
    run: Runner,
    *,
    engine: str,
    options: Mapping[str, Any] | None = None,
    factor: float = ERROR_FACTOR,
) -> SimulationResult:
    """Make a run and its check run; return the run with its :class:`MetricError`.

    Parameters
    ----------
    run : callable
        ``run(**options) -> SimulationResult``: the loop, given its engine options (e.g.
        ``functools.partial(hd.simulate, arm, ctrl, ref, engine=engine)``).
    engine : {"continuous", "sampled", "rk4"}
        The engine ``run`` uses.
    options : mapping, optional
        Engine options of the run.
    factor : float
        Tolerance factor of the IDAS engines' check run (default 100).

    Returns
    -------
    SimulationResult
        The run with ``metric_error`` set. A failed run (``success`` false, with a runner
        that does not raise) is returned as it is, and so is a run whose check run failed:
        without an estimate (``metric_error`` None).

    Raises
    ------
    hedgedyn.errors.InputError
        If the engine's options cannot be tightened (:func:`check_options`).
    hedgedyn.errors.SimulationError
        If either run fails and the runner raises on failure.
    """
    if not callable(run):
        raise InputTypeError(f"run must be callable, got {type(run).__name__}")
    _check_factor(factor)
    opts = dict(options or {})
    _check_engine(engine, opts)
    result = run(**opts)
    if not result.success:
        return result
    check = run(**check_options(engine, opts, result, factor=factor))
    if not check.success:
        return result
    return _with_error(engine, opts, result, check, factor)


def resolve(
    run: Runner,
    *,
    engine: str,
    options: Mapping[str, Any] | None = None,
    rtol: float = RTOL,
    factor: float = ERROR_FACTOR,
    max_tightenings: int = MAX_TIGHTENINGS,
) -> SimulationResult:
    """Tighten the run until every MAE and RMSE has an estimated error below ``rtol`` of it.

    The run at the given options is checked (:func:`estimate_error`); where a joint's MAE
    or RMSE is not resolved, the check run becomes the run and is checked in turn, at most
    ``max_tightenings`` times. So a loop that its engine's defaults resolve costs two runs,
    one that needs one tightening three.

    Parameters
    ----------
    run : callable
        ``run(**options) -> SimulationResult`` (:func:`estimate_error`).
    engine : {"continuous", "sampled", "rk4"}
    options : mapping, optional
        Engine options of the first run.
    rtol : float
        Target relative error of every MAE and RMSE, in (0, 1); 1 % by default.
    factor : float
        Tolerance factor per tightening of the IDAS engines (``"rk4"``: substeps x 2).
    max_tightenings : int
        At most this many tightenings (default :data:`MAX_TIGHTENINGS`).

    Returns
    -------
    SimulationResult
        The last run, with its ``metric_error`` (``metric_error.resolved(res.metrics())``
        says, per joint, whether the target was met; where not, the metric is known only to
        within its error: print it as a bound). A failed run is returned without an estimate.

    Raises
    ------
    hedgedyn.errors.InputError
        On a bad ``rtol`` or ``max_tightenings``, or options that cannot be tightened.
    hedgedyn.errors.SimulationError
        If a run fails and the runner raises on failure.
    """
    if not callable(run):
        raise InputTypeError(f"run must be callable, got {type(run).__name__}")
    if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and 0 < rtol < 1):
        raise InputError(f"rtol must be in (0, 1), got {rtol!r}")
    if isinstance(max_tightenings, bool) or not isinstance(max_tightenings, (int, np.integer)):
        raise InputTypeError(f"max_tightenings must be an integer, got {max_tightenings!r}")
    if max_tightenings < 0:
        raise InputError(f"max_tightenings must be >= 0, got {max_tightenings!r}")
    _check_factor(factor)
    opts = dict(options or {})
    _check_engine(engine, opts)
    result = run(**opts)
    level = 0
    while result.success:
        next_opts = check_options(engine, opts, result, factor=factor)
        check = run(**next_opts)
        if not check.success:
            break
        checked = _with_error(engine, opts, result, check, factor)
        err: MetricError = checked.metric_error  # type: ignore[assignment]
        if level == max_tightenings or bool(np.all(err.resolved(checked.metrics(), rtol=rtol))):
            return checked
        result, opts, level = check, next_opts, level + 1
    return result


def format_metric(value: float, error: float, *, rtol: float = RTOL) -> str:
    """A metric with its error bar for a table: ``"1.208e-02 ±2e-07"`` when the error is
    below ``rtol`` of the value, else the bound ``"<= 6.452e-06"`` (value plus error: the
    value itself is not resolved).

    Raises
    ------
    hedgedyn.errors.InputError
        If the value or the error is negative or not finite.
    """
    v, e = float(value), float(error)
    if not (math.isfinite(v) and math.isfinite(e) and v >= 0 and e >= 0):
        raise InputError(
            f"a metric and its error must be finite and >= 0, got {value!r}, {error!r}"
        )
    if e < rtol * v:
        return f"{v:.3e} ±{e:.0e}"
    return f"<= {v + e:.3e}"
