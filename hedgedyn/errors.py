"""The exceptions and warnings hedgedyn raises: one family, each also the builtin it means.

Every exception raised by hedgedyn's public API derives from :class:`HedgedynError`, so
``except hedgedyn.HedgedynError`` catches all of ours; each also derives from the builtin
exception it means, so ``except ValueError`` (bad input), ``except TypeError`` (wrong kind of
object), ``except RuntimeError`` (a solver or compiler failed), ``except FileNotFoundError``
and ``except ImportError`` keep working::

    HedgedynError
    ├── InputError (ValueError)              a value is out of its domain, has the wrong shape,
    │   ├── UnreachableError                 is not finite, or a file's content is malformed
    │   ├── UnsupportedModelError
    │   ├── FisFormatError
    │   └── RunLengthError                   a run too short or too long to be simulated
    ├── InputTypeError (TypeError)           an argument of the wrong kind
    │   └── UnsupportedControllerError       a controller lacks the form an engine needs
    ├── SolverError (RuntimeError)           a numerical solver or evaluation failed
    │   ├── SimulationError                  an integration failed (time, solver's message)
    │   │   ├── PhysicsError                 the run left the model's physical domain
    │   │   ├── BudgetError                  the run used up its step or wall-clock budget
    │   │   └── IncompleteRunError           metrics asked of a run that did not finish
    │   └── TuningError                      no controller design meets its constraints
    ├── NumericalError (FloatingPointError)  a computation became non-finite
    ├── CompilerError (RuntimeError)         no C compiler, or compiling failed
    ├── SweepError (RuntimeError)            runs of a study failed
    ├── DataNotFoundError (FileNotFoundError)
    └── MissingDependencyError (ImportError) an optional dependency is not installed

The subclasses that belong to one module are defined there:
:class:`hedgedyn.kinematics.UnreachableError`, :class:`hedgedyn.dynamics.UnsupportedModelError`
and :class:`hedgedyn.fuzzy.FisFormatError`.
"""

from __future__ import annotations

__all__ = [
    "BudgetError",
    "CompilerError",
    "DataNotFoundError",
    "HedgedynError",
    "HedgedynWarning",
    "IncompleteRunError",
    "InputError",
    "InputTypeError",
    "MissingDependencyError",
    "NumericalError",
    "PhysicsError",
    "RunLengthError",
    "SimulationError",
    "SolverError",
    "SweepError",
    "TuningError",
    "UnsupportedControllerError",
]


class HedgedynError(Exception):
    """Base class of every exception hedgedyn raises."""


class HedgedynWarning(UserWarning):
    """Base class of hedgedyn's warnings."""


class InputError(HedgedynError, ValueError):
    """An argument's value is invalid: out of range, wrong shape, not finite, malformed."""


class InputTypeError(HedgedynError, TypeError):
    """An argument is of the wrong type."""


class UnsupportedControllerError(InputTypeError):
    """A controller does not provide the form (sampled step, discrete or continuous CasADi law)
    that the requested simulation engine needs."""


class RunLengthError(InputError):
    """A run's length or sampling cannot be simulated (shorter than one sample, too many
    samples for the memory it would need, ...)."""


class SolverError(HedgedynError, RuntimeError):
    """A numerical solver (integrator, optimiser) or a CasADi evaluation failed.

    Attributes
    ----------
    stats : dict
        The solver's statistics where they could be read (e.g. IDAS's ``tcur``, the time it
        reached), else empty.
    partial : tuple
        Outputs written before the failure, where the evaluation had any.
    """

    stats: dict = {}  # noqa: RUF012 (instances set their own)
    partial: tuple = ()


class TuningError(SolverError):
    """A controller design found no solution within its constraints (e.g. no gain meets the
    robustness bound)."""


class SimulationError(SolverError):
    """An integration failed.

    Parameters
    ----------
    message : str
        The solver's message.
    time : float
        The simulated time (s) at which the solver gave up.
    """

    def __init__(self, message: str, time: float) -> None:
        self.time = float(time)
        self.solver_message = message
        super().__init__(f"simulation failed at t = {self.time:.6g} s: {message}")

    def __reduce__(self) -> tuple[type, tuple[str, float]]:
        # Picklable with its two arguments (process-pool sweeps send failures back).
        return (type(self), (self.solver_message, self.time))


class PhysicsError(SimulationError):
    """The run left the model's physical domain (a cylinder beyond its stroke, a pressure
    beyond the supply pressure, ...): the numbers after that time mean nothing."""


class BudgetError(SimulationError):
    """A run used up its budget (``max_steps`` integrator steps or ``max_wall_time`` seconds of
    wall-clock time, :func:`hedgedyn.simulate`) before its final time; ``time`` is the
    simulated time (s) it reached."""


class IncompleteRunError(SimulationError):
    """Tracking metrics were asked of a run that did not reach its final time
    (:meth:`hedgedyn.SimulationResult.metrics`): over the part that was simulated they would
    read as the controller's performance. ``time`` is the simulated time (s) reached; the
    message is the whole explanation (it carries the run's own failure message)."""

    def __init__(self, message: str, time: float) -> None:
        self.time = float(time)
        self.solver_message = message
        SolverError.__init__(self, message)


class NumericalError(HedgedynError, FloatingPointError):
    """A computation became non-finite or a linear-algebra routine failed."""


class CompilerError(HedgedynError, RuntimeError):
    """No C compiler is available, or compiling generated code failed."""


class SweepError(HedgedynError, RuntimeError):
    """A sweep or study could not be completed."""


class DataNotFoundError(HedgedynError, FileNotFoundError):
    """A data file (URDF, parameters, trained networks, results) does not exist."""


class MissingDependencyError(HedgedynError, ImportError):
    """An optional dependency needed for this feature is not installed."""
