"""Closed-loop simulation: a sampled controller driving a continuous plant.

:func:`simulate_sampled` reproduces the seed paper's Simulink set-up (section 5): the controller is
sampled every ``dt`` (1 ms) and its output held over the sample (zero-order hold); between
samples the plant is integrated by its own integrator (IDAS for
:class:`hedgedyn.plant.HydraulicArm`). The loop is deterministic: no randomness, no wall clock.

Sample :math:`k` (time :math:`t_k = k\\,dt`, :math:`k = 0, \\dots, K` with
:math:`K = t_{final}/dt`): the controller reads the measured angles :math:`q(t_k)` and the
reference, returns :math:`u_k`; the plant is integrated from :math:`t_k` to :math:`t_{k+1}` with
:math:`u_k` and the disturbance :math:`\\tau_d(t_k)` held. The result holds the :math:`K + 1`
samples; the last :math:`u_K` is computed (and logged) but not applied.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from tqdm import tqdm

from hedgedyn._native import Interrupts, interruptible
from hedgedyn.control import Controller
from hedgedyn.errors import BudgetError, InputError, SimulationError
from hedgedyn.simulation.budget import RunBudget
from hedgedyn.simulation.grid import (
    disturbance_samples,
    first_failure,
    prepare_run,
    unpack_states,
    valid_prefix,
)
from hedgedyn.simulation.result import Reference, SimulationResult

__all__ = ["SampledPlant", "Sampler", "measurement_sample", "simulate_sampled"]


@runtime_checkable
class Sampler(Protocol):
    """Advances a plant over one sample with the input held."""

    def __call__(
        self, t: float, x: NDArray[np.float64], u: NDArray[np.float64], tau_d: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Return the state at ``t + dt``; raise :class:`SimulationError` on failure."""

    def stats(self) -> dict[str, Any]:
        """Accumulated solver statistics since the sampler was made."""


@runtime_checkable
class SampledPlant(Protocol):
    """What the ``"sampled"`` engine needs of a plant (:class:`hedgedyn.plant.HydraulicArm`).

    Controllers read the plant's measured outputs ``y = (q, qd, tau)`` (:meth:`outputs`).
    """

    n_joints: int
    n_states: int

    def outputs(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The measured outputs ``(q, qd, tau)`` of a state, shape (3 n_joints,)."""

    def sampler(self, dt: float) -> Sampler:
        """Return a :class:`Sampler` for the sampling period ``dt`` (s)."""

    def unpack(self, x: NDArray[np.float64]) -> Mapping[str, NDArray[np.float64]]:
        """Split states ``(N, n_states)`` into named ``(N, n_joints)`` arrays.

        Must contain ``"q"`` (rad) and ``"qd"`` (rad/s); may contain ``"tau"`` (N m) and
        ``"p_load"`` (Pa).
        """

    def equilibrium(
        self, q: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return ``(x, u)``: a state at rest at ``q`` and the inputs that hold it."""


def simulate_sampled(
    plant: SampledPlant,
    controller: Controller,
    reference: Reference | Callable[..., Any],
    *,
    t_final: float = 10.0,
    dt: float = 1e-3,
    x0: NDArray[np.float64] | None = None,
    disturbance: Callable[[float], NDArray[np.float64]] | None = None,
    measurement: Callable[[float, NDArray[np.float64]], NDArray[np.float64]] | None = None,
    raise_on_failure: bool = True,
    progress: bool = False,
    options: Any = None,
    max_steps: int | None = None,
    max_wall_time: float | None = None,
) -> SimulationResult:
    """Simulate the sampled closed loop from ``0`` to ``t_final``.

    Parameters
    ----------
    plant : SampledPlant
        E.g. :class:`hedgedyn.plant.HydraulicArm`.
    controller : Controller
        Sampled every ``dt``; it is :meth:`~Controller.reset` first, so runs are repeatable.
        Its ``dt`` must equal ``dt``.
    reference : callable
        ``reference(t) -> (q, qd, qdd)`` vectorised over ``t`` (e.g.
        :class:`hedgedyn.kinematics.QuinticTrajectory`).
    t_final : float
        Simulated time (s); must be a whole number of samples.
    dt : float
        Sampling period (s), 1 ms in the paper.
    x0 : ndarray, shape (n_states,), optional
        Initial plant state; by default the plant's equilibrium at the reference's start
        (at rest, holding pressure).
    disturbance : callable, optional
        ``disturbance(t) -> tau_d`` (N m, shape (n_joints,)), sampled and held like the input.
    measurement : callable, optional
        ``measurement(t, q) -> q_measured``: a sensor model (noise, quantisation) between the
        plant and the controller. The result's ``q`` is the true angle.
    raise_on_failure : bool
        Raise :class:`~hedgedyn.errors.SimulationError` when the plant's integrator fails
        (default); otherwise return the samples up to the failure with ``success=False``.
    progress : bool
        Show a tqdm progress bar.
    options : IdasOptions, optional
        Tolerances of the plant's integrator (:class:`hedgedyn.plant.IdasOptions`).
    max_steps : int, optional
        Integrator steps of the whole run (the sampler's ``nsteps``, summed), checked after
        every sample; default :data:`~hedgedyn.simulation.budget.DEFAULT_STEPS_PER_SAMPLE` per
        sample.
    max_wall_time : float, optional
        Wall-clock seconds the loop may take (no limit by default), checked after every sample.

    Returns
    -------
    SimulationResult

    Raises
    ------
    hedgedyn.errors.InputError
        On inconsistent options, or a non-finite measurement.
    hedgedyn.errors.SimulationError
        If the integrator fails and ``raise_on_failure`` is true; it carries the time and the
        solver's message (:class:`~hedgedyn.errors.BudgetError` for a budget used up). A
        sample that left physics before the failure is reported instead: the first failure.
    KeyboardInterrupt
        On Ctrl-C, as itself (never as a simulation failure).
    """
    with interruptible() as interrupts:
        return _simulate_sampled(
            plant,
            controller,
            reference,
            interrupts,
            t_final=t_final,
            dt=dt,
            x0=x0,
            disturbance=disturbance,
            measurement=measurement,
            raise_on_failure=raise_on_failure,
            progress=progress,
            options=options,
            max_steps=max_steps,
            max_wall_time=max_wall_time,
        )


def _simulate_sampled(
    plant: SampledPlant,
    controller: Controller,
    reference: Reference | Callable[..., Any],
    interrupts: Interrupts,
    *,
    t_final: float,
    dt: float,
    x0: NDArray[np.float64] | None,
    disturbance: Callable[[float], NDArray[np.float64]] | None,
    measurement: Callable[[float, NDArray[np.float64]], NDArray[np.float64]] | None,
    raise_on_failure: bool,
    progress: bool,
    options: Any,
    max_steps: int | None,
    max_wall_time: float | None,
) -> SimulationResult:
    grid = prepare_run(plant, controller, reference, t_final=t_final, dt=dt, x0=x0)
    dt = float(dt)
    t, r, x = grid.t, grid.r, grid.x0
    n = int(plant.n_joints)
    n_steps = t.size - 1
    budget = RunBudget.of(max_steps, max_wall_time, n_steps)
    dist = disturbance_samples(disturbance, t, n)

    sampler = plant.sampler(dt) if options is None else plant.sampler(dt, options=options)
    controller.reset()
    xs = np.empty((n_steps + 1, plant.n_states))
    us = np.empty((n_steps + 1, n))
    logs: dict[str, NDArray[np.float64]] = {}
    name = str(getattr(controller, "name", type(controller).__name__))

    iterator: Any = range(n_steps + 1)
    if progress:
        iterator = tqdm(iterator, desc=name, unit="sample")

    failure: SimulationError | None = None
    last = n_steps
    # x0 itself may leave physics: then it is the first failure, and IDAS is not asked
    start_bad = first_failure(plant, t[:1], x[None, :]) is not None
    budget.start()
    for k in iterator:
        xs[k] = x
        tk = float(t[k])
        y = plant.outputs(x)
        if measurement is not None:
            y[:n] = measurement_sample(measurement, tk, y[:n])
        u = np.asarray(controller.step(tk, r[k], y), dtype=float)
        if u.shape != (n,) or not np.all(np.isfinite(u)):
            raise InputError(
                f"controller {name!r} returned {u!r} at t = {tk:g} s; expected {n} finite voltages"
            )
        us[k] = u
        for key, val in controller.logged().items():
            if key not in logs:
                logs[key] = np.zeros((n_steps + 1, *np.shape(val)))
            logs[key][k] = val
        if k == n_steps:
            continue  # the last input is computed and logged, not applied (the bar completes)
        if start_bad:
            last = 0
            break
        why = budget.exceeded(int(sampler.stats().get("nsteps", 0))) if k else None
        if why is not None:
            failure, last = BudgetError(why, tk), k
            break
        try:
            x = sampler(tk, x, u, dist[k])
        except SimulationError as exc:
            interrupts.check()
            failure, last = exc, k
            break
        interrupts.check()  # a Ctrl-C that IDAS (or the controller's solver) recovered from

    # the first failure: a sample that left physics before the integrator's failure
    keep, bad = valid_prefix(plant, t, xs, last, raise_on_failure)
    success, message = bad is None and failure is None, bad or ""
    if bad is None and failure is not None:
        if raise_on_failure:
            raise failure
        message = str(failure)
    parts = unpack_states(plant, xs[keep], us[keep])
    signals = {key: val for key, val in parts.items() if key not in ("q", "qd")}
    return SimulationResult(
        t=t[keep],
        q=parts["q"],
        qd=parts["qd"],
        q_ref=grid.q_ref[keep],
        qd_ref=grid.qd_ref[keep],
        u=us[keep],
        x=xs[keep],
        logs={key: val[keep] for key, val in logs.items()},
        signals=signals,
        stats={"engine": "sampled", **sampler.stats()},
        success=success,
        message=message,
        controller=name,
    )


def measurement_sample(
    measurement: Callable[[float, NDArray[np.float64]], ArrayLike],
    t: float,
    q: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``measurement(t, q)``, checked: finite, one angle per joint.

    Raises
    ------
    hedgedyn.errors.InputError
        If the sensor model returns another shape or a non-finite angle.
    """
    m = np.asarray(measurement(t, q.copy()), dtype=float)
    if m.shape != q.shape or not np.all(np.isfinite(m)):
        raise InputError(
            f"measurement(t, q) must return {q.size} finite angles; at t = {t:g} s it returned "
            f"{m!r}"
        )
    return m
