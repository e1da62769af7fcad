"""The sample grid of a run and the checks of its options, shared by every engine.

:func:`prepare_run` is the one place where ``t_final``, ``dt``, the reference, the initial
state and the controller's sampling period are checked, so that every engine, command and
sweep rejects the same bad input with the same message.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._checks import float_array
from hedgedyn.errors import InputError, InputTypeError, RunLengthError, SimulationError

__all__ = [
    "MAX_SAMPLES",
    "RunGrid",
    "check_positive",
    "disturbance_samples",
    "first_failure",
    "kept_rows",
    "prepare_run",
    "sample_count",
    "unpack_states",
    "valid_prefix",
]

#: Largest number of samples of one run. A 10 s run at 1 ms has 10,001; the limit (1e4 s at
#: 1 ms) keeps the stored arrays of a four-joint run (about 0.5 kB per sample with the logs)
#: below about 2.5 GB. Longer studies should be split into several runs.
MAX_SAMPLES: int = 5_000_000


def check_positive(name: str, value: object) -> float:
    """``value`` as a positive finite float, or :class:`~hedgedyn.errors.InputError` naming it."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{name} must be positive and finite, got {value!r}")
    return v


def sample_count(t_final: object, dt: object) -> int:
    """Number of sample intervals ``K = t_final / dt`` of a run, checked.

    Raises
    ------
    hedgedyn.errors.InputError
        If ``t_final`` or ``dt`` is not positive and finite.
    hedgedyn.errors.RunLengthError
        If the run is shorter than one sample, is not a whole number of samples, or has more
        than :data:`MAX_SAMPLES` samples (with the memory it would need).
    """
    dt_v = check_positive("dt", dt)
    tf = check_positive("t_final", t_final)
    ratio = tf / dt_v
    if ratio < 1.0 - 1e-9:
        raise RunLengthError(
            f"t_final = {tf:g} s is shorter than one sample of dt = {dt_v:g} s: nothing would "
            "be simulated"
        )
    if ratio > MAX_SAMPLES:
        gib = ratio * 512 / 2**30
        raise RunLengthError(
            f"t_final = {tf:g} s at dt = {dt_v:g} s is {ratio:.3g} samples, more than the limit "
            f"of {MAX_SAMPLES:,} (it would need about {gib:.3g} GiB); split the run"
        )
    n = round(ratio)
    if abs(n * dt_v - tf) > 1e-9 * max(1.0, tf):
        raise RunLengthError(f"t_final = {tf} s is not a whole number of samples of dt = {dt_v} s")
    return int(n)


@dataclass(frozen=True, slots=True)
class RunGrid:
    """The checked sample grid of a run."""

    t: NDArray[np.float64]
    """Sample times (s), shape (K+1,)."""
    q_ref: NDArray[np.float64]
    """Reference angles (rad) at the samples, shape (K+1, n)."""
    qd_ref: NDArray[np.float64]
    """Reference velocities (rad/s)."""
    qdd_ref: NDArray[np.float64]
    """Reference accelerations (rad/s^2)."""
    x0: NDArray[np.float64]
    """The initial plant state, shape (n_states,)."""

    @property
    def r(self) -> NDArray[np.float64]:
        """The reference samples as the controllers' ``r`` input, shape (K+1, 3n)."""
        return np.hstack([self.q_ref, self.qd_ref, self.qdd_ref])


def _reference_part(value: object, name: str, rows: int, n: int) -> NDArray[np.float64]:
    arr = float_array(value, f"reference(t)'s {name}", finite=False)
    if arr.ndim == 1 and n == 1:
        arr = arr[:, None]
    if arr.shape != (rows, n):
        raise InputError(
            f"reference(t) must return {name} of shape ({rows}, {n}) for {rows} sample times "
            f"and a {n}-joint plant, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        k = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise InputError(f"reference(t) returned a non-finite {name} at sample {k}")
    return arr


def prepare_run(
    plant: Any,
    controller: Any,
    reference: Callable[..., Any],
    *,
    t_final: object,
    dt: object,
    x0: ArrayLike | None,
) -> RunGrid:
    """Check a run's options and sample its reference.

    Parameters
    ----------
    plant
        The plant (``n_joints``, ``n_states``, ``equilibrium``).
    controller
        The controller (``dt``, ``n_joints``), or None for an open-loop run.
    reference : callable
        ``reference(t) -> (q, qd[, qdd])``, vectorised over ``t``.
    t_final, dt : float
        Simulated time and sampling period (s).
    x0 : array_like, optional
        The initial state; the plant's equilibrium at the reference's start by default.

    Raises
    ------
    hedgedyn.errors.InputError
        On any inconsistent option, naming it (see also :func:`sample_count`).
    """
    n_steps = sample_count(t_final, dt)
    dt_v = float(dt)  # type: ignore[arg-type]
    for attr in ("n_joints", "n_states", "equilibrium"):
        if not hasattr(plant, attr):
            raise InputTypeError(
                f"plant must be a plant model such as hedgedyn.HydraulicArm (it has no "
                f"{attr!r}), got {type(plant).__name__}"
            )
    n = int(plant.n_joints)
    if controller is not None:
        for attr in ("dt", "n_joints", "step", "reset"):
            if not hasattr(controller, attr):
                raise InputTypeError(
                    f"controller must implement hedgedyn.control.Controller (it has no "
                    f"{attr!r}), got {type(controller).__name__}"
                )
    if controller is not None:
        if not math.isclose(float(controller.dt), dt_v, rel_tol=1e-12):
            raise InputError(f"controller samples every {controller.dt} s but dt = {dt_v} s")
        if int(controller.n_joints) != n:
            raise InputError(f"controller has {controller.n_joints} joints, the plant has {n}")
    t = np.arange(n_steps + 1) * dt_v
    if not callable(reference):
        raise InputError(f"reference must be callable as reference(t), got {reference!r}")
    ref = reference(t)
    if not isinstance(ref, (tuple, list)) or len(ref) < 2:
        raise InputError("reference(t) must return a tuple (q, qd) or (q, qd, qdd)")
    rows = n_steps + 1
    q_ref = _reference_part(ref[0], "q", rows, n)
    qd_ref = _reference_part(ref[1], "qd", rows, n)
    qdd_ref = _reference_part(ref[2], "qdd", rows, n) if len(ref) > 2 else np.zeros((rows, n))
    if x0 is None:
        x, _ = plant.equilibrium(q_ref[0])
    else:
        x = float_array(x0, "x0", finite=False).copy()
        if x.shape != (plant.n_states,):
            raise InputError(f"x0 must have shape ({plant.n_states},), got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            bad = np.flatnonzero(~np.isfinite(x)).tolist()
            raise InputError(f"x0 must be finite; entries {bad} are not: {x.tolist()}")
    return RunGrid(t=t, q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref, x0=x)


def disturbance_samples(
    disturbance: Callable[[float], ArrayLike] | None, t: NDArray[np.float64], n: int
) -> NDArray[np.float64]:
    """The disturbance torques on the sample grid, shape (len(t), n), checked.

    A disturbance with a vectorised ``samples(t)`` method (the signals of
    :mod:`hedgedyn.simulation.signals`) is sampled in one call; any other callable per sample.

    Raises
    ------
    hedgedyn.errors.InputError
        If ``disturbance(t)`` does not return ``n`` finite torques at a sample (naming it).
    """
    out = np.zeros((t.size, n))
    if disturbance is None:
        return out
    vectorised = getattr(disturbance, "samples", None)
    if vectorised is not None:
        d = np.asarray(vectorised(t), dtype=float)
        if d.shape != (t.size, n) or not np.all(np.isfinite(d)):
            raise InputError(
                f"disturbance.samples(t) must return finite torques of shape ({t.size}, {n}), "
                f"got shape {d.shape}"
            )
        return d
    for k, tk in enumerate(t):
        d = np.asarray(disturbance(float(tk)), dtype=float)
        if d.shape != (n,):
            raise InputError(
                f"disturbance(t) must return {n} torques (N m), shape ({n},); at t = {tk:g} s "
                f"it returned shape {d.shape}"
            )
        if not np.all(np.isfinite(d)):
            raise InputError(f"disturbance(t) returned a non-finite torque at t = {tk:g} s: {d}")
        out[k] = d
    return out


def first_failure(
    plant: Any, t: NDArray[np.float64], xs: NDArray[np.float64]
) -> tuple[int, SimulationError] | None:
    """The first sample of a run that is not a valid state, and the error that says why.

    Checked on every sample: all states finite, then the plant's physical domain
    (``plant.physics_violation``: pressures within their bounds -- :math:`|P_L| \\le P_s`,
    :math:`0 \\le P_{1,2} \\le P_s` -- and each cylinder inside its stroke). A run that
    leaves physics is not a success, whatever the integrator says.

    Returns
    -------
    (index, error) or None
        The row of the first offending sample and a :class:`~hedgedyn.errors.SimulationError`
        (:class:`~hedgedyn.errors.PhysicsError` for a physical limit) naming the joint, the
        time and the value.
    """
    finite = np.all(np.isfinite(xs), axis=1)
    k_bad = int(np.argmin(finite)) if not np.all(finite) else xs.shape[0]
    check = getattr(plant, "physics_violation", None)
    violation = None if check is None or k_bad == 0 else check(t[:k_bad], xs[:k_bad])
    if violation is not None:
        return violation.index, violation.error()
    if k_bad < xs.shape[0]:
        return k_bad, SimulationError("the state became non-finite", float(t[k_bad]))
    return None


def kept_rows(xs: NDArray[np.float64], k: int) -> slice:
    """The rows a failed run keeps, its first offending sample ``k`` being the last of them --
    unless that sample is not finite: then it ends just before (a result holds no NaN)."""
    return slice(0, k + 1) if bool(np.all(np.isfinite(xs[k]))) else slice(0, k)


def valid_prefix(
    plant: Any,
    t: NDArray[np.float64],
    xs: NDArray[np.float64],
    last: int,
    raise_on_failure: bool,
) -> tuple[slice, str | None]:
    """The rows of a stepped run (up to ``last``) that are valid states, by :func:`first_failure`.

    Returns
    -------
    (keep, message)
        The slice of rows to keep and, when a sample left physics, the error's message
        (``None`` otherwise). With ``raise_on_failure`` the error is raised instead.
    """
    keep = slice(0, last + 1)
    fail = first_failure(plant, t[keep], xs[keep])
    if fail is None:
        return keep, None
    k, err = fail
    if raise_on_failure:
        raise err
    return kept_rows(xs, k), str(err)


def unpack_states(
    plant: Any, xs: NDArray[np.float64], u: NDArray[np.float64] | None = None
) -> dict[str, NDArray[np.float64]]:
    """``plant.unpack(xs, u)``: the named signals of a run (pressures, and with ``u`` the valve
    flows), evaluated by the plant in one mapped call."""
    try:
        return dict(plant.unpack(xs, u))
    except TypeError:  # a plant whose unpack takes the states only
        return dict(plant.unpack(xs))
