"""One entry point for every closed-loop run: :func:`simulate`, with the engine as an option."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn.errors import InputError, SimulationError
from hedgedyn.simulation.accuracy import estimate_error
from hedgedyn.simulation.continuous import simulate_continuous
from hedgedyn.simulation.result import Reference, SimulationResult
from hedgedyn.simulation.rk4 import simulate_rk4
from hedgedyn.simulation.sampled import simulate_sampled

__all__ = ["DEFAULT_ENGINE", "ENGINES", "simulate"]

#: Engine names, accepted by :func:`simulate`, ``hedgedyn table1 --engine`` and
#: ``hedgedyn sweep --engine``.
ENGINES: tuple[str, ...] = ("continuous", "sampled", "rk4")
#: The engine :func:`simulate` and ``hedgedyn table1`` use unless told otherwise: the whole
#: closed loop in IDAS (one call per 1 s segment), the controller's continuous-time law in the
#: DAE (the paper's Simulink model with continuous PID blocks, and the design card's
#: "integrated by IDAS").
#: Why it, and how far the engines' Table 1 numbers differ: docs/theory/performance.rst.
DEFAULT_ENGINE: str = "continuous"

#: Options that only some engines take (anything else is rejected).
_ENGINE_OPTIONS: dict[str, frozenset[str]] = {
    "sampled": frozenset({"progress", "options"}),
    "rk4": frozenset({"integrator", "substeps", "jit"}),
    "continuous": frozenset({"options", "jit"}),
}


def simulate(
    plant: Any,
    controller: Any,
    reference: Reference | Callable[..., Any],
    *,
    t_final: float = 10.0,
    dt: float = 1e-3,
    x0: ArrayLike | None = None,
    disturbance: Callable[[float], ArrayLike] | None = None,
    measurement: Callable[[float, NDArray[np.float64]], ArrayLike] | None = None,
    engine: Literal["continuous", "sampled", "rk4"] = "continuous",
    raise_on_failure: bool = True,
    max_steps: int | None = None,
    max_wall_time: float | None = None,
    error_estimate: bool = False,
    **options: Any,
) -> SimulationResult:
    """Simulate a controller on a plant from ``0`` to ``t_final``.

    The controller is sampled every ``dt`` and its output held over the sample (zero-order
    hold); it is reset first, so runs are repeatable.

    Parameters
    ----------
    plant : HydraulicArm
        The plant (:class:`hedgedyn.plant.HydraulicArm` or a variant).
    controller : Controller
        Any object implementing :class:`hedgedyn.control.Controller`; the ``"rk4"`` engine
        also needs its ``discrete_law()``.
    reference : callable
        ``reference(t) -> (q, qd, qdd)``, vectorised over ``t``
        (e.g. :class:`hedgedyn.kinematics.QuinticTrajectory`).
    t_final : float
        Simulated time (s), a whole number of samples.
    dt : float
        Sampling period (s).
    x0 : array_like, shape (n_states,), optional
        Initial plant state; the plant's equilibrium at the reference's start by default.
    disturbance : callable, optional
        ``disturbance(t) -> tau_d`` (N m, shape (n_joints,)), sampled and held like the input.
    measurement : callable, optional
        ``measurement(t, q) -> q_measured``: a sensor model between the plant and the
        controller. ``"sampled"``: any callable; ``"rk4"``: one with a CasADi form
        (:class:`~hedgedyn.simulation.signals.SensorModel`); ``"continuous"``: none. The
        result's ``q`` is the true angle.
    engine : {"continuous", "sampled", "rk4"}
        ``"continuous"`` (default): the controller's continuous-time law and the reference
        in the plant's DAE, one IDAS call per 1 s segment (:mod:`~hedgedyn.simulation.continuous`);
        ``"sampled"``: the exact 1 kHz zero-order-hold loop in Python, IDAS between samples
        (:mod:`~hedgedyn.simulation.sampled`; any controller, any sensor model);
        ``"rk4"``: that sampled loop compiled into one CasADi call with RK4 steps
        (:mod:`~hedgedyn.simulation.rk4`; sensor models with a CasADi form).
    raise_on_failure : bool
        Raise :class:`~hedgedyn.errors.SimulationError` when the run fails (default);
        otherwise return what was simulated with ``success=False`` and the message: the
        samples up to the first one that left physics (kept, so the violation shows) or up
        to the last finite one (a result holds no NaN). Its :meth:`~SimulationResult.metrics`
        raise :class:`~hedgedyn.errors.IncompleteRunError` (``metrics(partial=True)`` gives
        those of the samples kept, flagged ``complete=False``).
    max_steps : int, optional
        Step budget of the whole run, every engine: IDAS's internal steps (``"continuous"``,
        ``"sampled"``) or RK4 steps (``"rk4"``, which refuses it with ``integrator="idas"``).
        Default :data:`~hedgedyn.simulation.budget.DEFAULT_STEPS_PER_SAMPLE` (100) per sample,
        a guard against a run that crawls rather than a limit.
    max_wall_time : float, optional
        Wall-clock budget of the integration (s; building and compiling the loop are not
        counted), every engine; none by default (a run with one depends on the machine's
        load). Both budgets are checked between segments of the run (1 s of simulated time
        on ``"continuous"`` and ``"rk4"``, every sample on ``"sampled"``;
        :mod:`~hedgedyn.simulation.budget`); a run that has used one up fails with
        :class:`~hedgedyn.errors.BudgetError` naming the simulated time it reached.
    error_estimate : bool
        Also run the same loop more accurately (every IDAS tolerance 100x tighter;
        ``"rk4"``: twice the substeps, Richardson's estimate) and set the result's
        ``metric_error`` to the estimated numerical error of each metric
        (:mod:`~hedgedyn.simulation.accuracy`). Costs the check run.
    **options
        Engine options: ``progress``, ``options`` (IDAS tolerances, ``"sampled"``);
        ``integrator``, ``substeps``, ``jit`` (``"rk4"``); ``options``, ``jit``
        (``"continuous"``). Unknown options are rejected.

    Returns
    -------
    SimulationResult

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown engine or option, or inconsistent input.
    hedgedyn.errors.UnsupportedControllerError
        If the controller lacks the form the engine needs.
    hedgedyn.errors.SimulationError
        If the run fails and ``raise_on_failure`` is true: the first sample that left physics
        (:class:`~hedgedyn.errors.PhysicsError`; ``t = 0`` for an ``x0`` outside it), whatever
        ``t_final``, or the time IDAS reached and its own words (SUNDIALS prints them to the
        C-level stderr; they are captured and never reach the terminal), or
        :class:`~hedgedyn.errors.BudgetError` for a budget used up.
    KeyboardInterrupt
        On Ctrl-C (SIGINT), from every engine, as itself: never reported as a failed run, nor
        as any other exception native code made of it.
    """
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, got {engine!r}")
    unknown = set(options) - _ENGINE_OPTIONS[engine]
    if unknown:
        raise InputError(
            f"unknown option(s) {sorted(unknown)} for engine {engine!r}; it takes "
            f"{sorted(_ENGINE_OPTIONS[engine]) or 'none'}"
        )
    if error_estimate not in (True, False):
        raise InputError(f"error_estimate must be True or False, got {error_estimate!r}")
    if error_estimate:
        run = functools.partial(
            simulate,
            plant,
            controller,
            reference,
            t_final=t_final,
            dt=dt,
            x0=x0,
            disturbance=disturbance,
            measurement=measurement,
            engine=engine,
            raise_on_failure=raise_on_failure,
            max_steps=max_steps,
            max_wall_time=max_wall_time,
        )
        return estimate_error(run, engine=engine, options=options)
    common: dict[str, Any] = {
        "t_final": t_final,
        "dt": dt,
        "x0": x0,
        "disturbance": disturbance,
        "max_steps": max_steps,
        "max_wall_time": max_wall_time,
    }
    if engine == "sampled":
        return simulate_sampled(
            plant,
            controller,
            reference,
            measurement=measurement,
            raise_on_failure=raise_on_failure,
            **common,
            **options,
        )
    common["raise_on_failure"] = raise_on_failure
    try:
        if engine == "rk4":
            return simulate_rk4(
                plant, controller, reference, measurement=measurement, **common, **options
            )
        if measurement is not None:
            raise InputError(
                "engine 'continuous' has no sensor models (a sampled sensor is a discrete "
                "signal): use engine='rk4' (SensorModel) or 'sampled'"
            )
        return simulate_continuous(plant, controller, reference, **common, **options)
    except SimulationError as exc:
        if raise_on_failure:
            raise
        empty = np.zeros((0, plant.n_joints))
        return SimulationResult(
            t=np.zeros(0),
            q=empty,
            qd=empty,
            q_ref=empty,
            qd_ref=empty,
            u=empty,
            x=np.zeros((0, plant.n_states)),
            # the time it failed at (nothing kept: the run failed before its first output)
            stats={"engine": engine, "t_reached": exc.time},
            success=False,
            message=str(exc),
            controller=str(getattr(controller, "name", type(controller).__name__)),
        )
