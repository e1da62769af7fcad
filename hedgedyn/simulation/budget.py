"""Budgets of a run and Ctrl-C that stops it: what keeps every engine from hanging.

Every run of :func:`hedgedyn.simulate` has

- a **step budget**, ``max_steps``: the integrator steps of the whole run (IDAS's internal
  steps on the ``"continuous"`` and ``"sampled"`` engines, RK4 steps on ``"rk4"``). By default
  :data:`DEFAULT_STEPS_PER_SAMPLE` per sample of the run, a guard against a run that crawls
  (the 10 s Table 1 runs take 0.7-1.3 steps per sample on ``"continuous"``, 15-19 on
  ``"sampled"``, 2 on ``"rk4"``), not a limit a healthy run meets;
- an optional **wall-clock budget**, ``max_wall_time`` (s): the time the integration may take,
  counted from its first step (building and compiling the loop, done once per plant
  structure, is not counted).

The engines check both between *segments* of the run (:data:`SEGMENT_TIME` of simulated time on
``"continuous"`` and ``"rk4"``, every sample on ``"sampled"``); a run that has used up a budget
stops there with a :class:`~hedgedyn.errors.BudgetError` naming the simulated time it reached
(or, with ``raise_on_failure=False``, returns the samples up to it with ``success=False``).
Within a segment IDAS's own ``max_num_steps`` bounds each output interval
(:class:`hedgedyn.plant.IdasOptions`), so a budget is exceeded by at most one segment's work.

A run with a wall-clock budget depends on the machine's speed and load: without one (the
default) every run is deterministic.

Ctrl-C: CasADi checks for a signal inside IDAS's residual and turns the ``KeyboardInterrupt``
into a solver failure ("the residual function failed unrecoverably"), which an engine would
report as a :class:`~hedgedyn.errors.SimulationError` -- and ``except HedgedynError`` would
swallow the user's Ctrl-C. Every engine runs inside :func:`hedgedyn._native.interruptible`,
which wraps the SIGINT (and a Python SIGTERM)
handler for the duration of a run: the handler records what it raised, and the engine re-raises
exactly that (a :class:`KeyboardInterrupt`) instead of any failure that follows it. IDAS's
diagnostics on the C-level stderr are captured around each call (none reach the terminal):
a failure's message carries the time IDAS reached.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from hedgedyn.errors import BudgetError, InputError, InputTypeError

__all__ = [
    "DEFAULT_STEPS_PER_SAMPLE",
    "SEGMENT_TIME",
    "RunBudget",
]

#: Default step budget per sample of a run (all engines): ``max_steps = 100 * K`` for ``K``
#: samples, 1,000,000 integrator steps for a 10 s run at 1 ms -- 5-7x what the sampled engine
#: takes for a Table 1 run (IDAS restarts at every sample), 75-150x the continuous engine's.
DEFAULT_STEPS_PER_SAMPLE: int = 100

#: Simulated time (s) of one segment of the ``"continuous"`` and ``"rk4"`` engines, between
#: which budgets and Ctrl-C are checked. ``docs/theory/performance.rst`` ("Budgets") measures
#: what the continuous engine's restarts at the segment boundaries cost.
SEGMENT_TIME: float = 1.0


@dataclass(slots=True)
class RunBudget:
    """The step and wall-clock budget of one run, and the check the engines call.

    Parameters
    ----------
    max_steps : int
        Integrator steps the whole run may take.
    max_wall_time : float or None
        Wall-clock seconds the integration may take; None: no limit.
    """

    max_steps: int
    max_wall_time: float | None = None
    started: float = field(default_factory=time.perf_counter)

    @classmethod
    def of(cls, max_steps: object, max_wall_time: object, n_samples: int) -> RunBudget:
        """The budget of a run of ``n_samples`` samples from :func:`hedgedyn.simulate`'s options.

        Parameters
        ----------
        max_steps : int or None
            Total integrator steps; None: :data:`DEFAULT_STEPS_PER_SAMPLE` per sample.
        max_wall_time : float or None
            Seconds of wall-clock time, positive; None: no limit.

        Raises
        ------
        hedgedyn.errors.InputTypeError
            If ``max_steps`` is not an integer (a bool is not).
        hedgedyn.errors.InputError
            If ``max_steps`` is not positive or ``max_wall_time`` not a positive finite number.
        """
        if max_steps is None:
            steps = DEFAULT_STEPS_PER_SAMPLE * max(int(n_samples), 1)
        else:
            if isinstance(max_steps, bool) or not isinstance(max_steps, int):
                raise InputTypeError(
                    f"max_steps must be a positive integer (integrator steps), got {max_steps!r}"
                )
            if max_steps <= 0:
                raise InputError(f"max_steps must be positive, got {max_steps!r}")
            steps = int(max_steps)
        wall: float | None = None
        if max_wall_time is not None:
            if isinstance(max_wall_time, bool):
                raise InputTypeError(
                    f"max_wall_time must be a number of seconds, got {max_wall_time!r}"
                )
            try:
                wall = float(max_wall_time)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                raise InputTypeError(
                    f"max_wall_time must be a number of seconds, got {max_wall_time!r}"
                ) from None
            if not (math.isfinite(wall) and wall > 0):
                raise InputError(
                    f"max_wall_time must be a positive finite number of seconds, got "
                    f"{max_wall_time!r}"
                )
        return cls(steps, wall)

    def start(self) -> None:
        """Start the wall clock (when the integration starts)."""
        self.started = time.perf_counter()

    def elapsed(self) -> float:
        """Wall-clock seconds since :meth:`start`."""
        return time.perf_counter() - self.started

    def exceeded(self, steps: int) -> str | None:
        """Why the run must stop after ``steps`` steps (the message), or None."""
        if steps > self.max_steps:
            return (
                f"step budget used up: {steps:,} integrator steps, more than max_steps = "
                f"{self.max_steps:,}"
            )
        if self.max_wall_time is not None:
            spent = self.elapsed()
            if spent > self.max_wall_time:
                return (
                    f"wall-clock budget used up: {spent:.3g} s, more than max_wall_time = "
                    f"{self.max_wall_time:g} s"
                )
        return None

    def check(self, t_reached: float, steps: int) -> None:
        """Raise :class:`~hedgedyn.errors.BudgetError` at ``t_reached`` (s) if a budget is
        used up."""
        why = self.exceeded(steps)
        if why is not None:
            raise BudgetError(why, t_reached)
