"""Open-loop runs: given valve voltages held over each sample, integrate the plant."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from hedgedyn._checks import float_array
from hedgedyn._native import interrupts_as_themselves
from hedgedyn.errors import InputError, SimulationError
from hedgedyn.simulation.grid import unpack_states, valid_prefix
from hedgedyn.simulation.result import SimulationResult

__all__ = ["simulate_open_loop"]


@interrupts_as_themselves
def simulate_open_loop(
    plant: Any,
    t: ArrayLike,
    u: ArrayLike,
    *,
    x0: ArrayLike,
    disturbance: ArrayLike | None = None,
    options: Any = None,
    raise_on_failure: bool = True,
) -> SimulationResult:
    """Integrate the plant with the valve voltages ``u[k]`` held over ``[t[k], t[k+1])``.

    Parameters
    ----------
    plant : HydraulicArm
    t : array_like, shape (N,)
        Sample times (s), uniformly spaced and increasing, N >= 2.
    u : array_like, shape (N, n) or (N - 1, n)
        Valve voltages (V); a last row is not applied.
    x0 : array_like, shape (n_states,)
        Initial state (keyword-only).
    disturbance : array_like, shape (N, n) or (n,), optional
        Disturbance torques (N m), held like ``u``.
    options : IdasOptions, optional
        IDAS tolerances.
    raise_on_failure : bool
        Raise :class:`~hedgedyn.errors.SimulationError` on a failure (default); otherwise
        return the samples up to it with ``success=False``.

    Returns
    -------
    SimulationResult
        With ``q_ref = qd_ref = None`` and no logs; ``u`` has N rows (the last one repeated
        if ``u`` had N - 1).

    Raises
    ------
    hedgedyn.errors.InputError
        On a malformed time grid, input, disturbance or initial state (naming it).
    hedgedyn.errors.SimulationError
        If IDAS fails (time and message) and ``raise_on_failure`` is true.
    """
    n = int(plant.n_joints)
    t_arr = float_array(t, "t", finite=False)
    if t_arr.ndim != 1 or t_arr.size < 2:
        raise InputError(f"t must be a 1-D array of at least 2 times, got shape {t_arr.shape}")
    if not np.all(np.isfinite(t_arr)):
        raise InputError("t must be finite")
    steps = np.diff(t_arr)
    if np.any(steps <= 0) or np.ptp(steps) > 1e-9 * max(1.0, float(steps.max())):
        raise InputError("t must be uniformly spaced and increasing")
    u_arr = float_array(u, "u", finite=False)
    if (
        u_arr.ndim != 2
        or u_arr.shape[1] != n
        or u_arr.shape[0] not in (t_arr.size - 1, t_arr.size)
    ):
        raise InputError(
            f"u must have shape ({t_arr.size - 1} or {t_arr.size}, {n}), got {u_arr.shape}"
        )
    if not np.all(np.isfinite(u_arr)):
        raise InputError("u must be finite")
    if u_arr.shape[0] == t_arr.size - 1:
        u_arr = np.vstack([u_arr, u_arr[-1]])
    if disturbance is None:
        d_arr = np.zeros((t_arr.size, n))
    else:
        d_in = float_array(disturbance, "disturbance", finite=False)
        if d_in.shape not in ((n,), (t_arr.size, n)):
            raise InputError(
                f"disturbance must have shape ({n},) or ({t_arr.size}, {n}), got {d_in.shape}"
            )
        if not np.all(np.isfinite(d_in)):
            raise InputError("disturbance must be finite")
        d_arr = np.broadcast_to(d_in, (t_arr.size, n))
    x_start = float_array(x0, "x0", finite=False)
    if x_start.shape != (plant.n_states,) or not np.all(np.isfinite(x_start)):
        raise InputError(
            f"x0 must be a finite state of shape ({plant.n_states},), got {x_start.tolist()}"
        )
    sampler = plant.sampler(float(steps[0]), options=options)
    xs = np.empty((t_arr.size, plant.n_states))
    xs[0] = x_start
    success, message, last = True, "", t_arr.size - 1
    for k in range(t_arr.size - 1):
        try:
            xs[k + 1] = sampler(float(t_arr[k]), xs[k], u_arr[k], d_arr[k])
        except SimulationError as exc:
            if raise_on_failure:
                raise
            success, message, last = False, str(exc), k
            break
    keep, bad = valid_prefix(plant, t_arr, xs, last, raise_on_failure)
    if bad is not None:
        success, message = False, bad
    parts = unpack_states(plant, xs[keep], u_arr[keep])
    return SimulationResult(
        t=t_arr[keep],
        q=parts["q"],
        qd=parts["qd"],
        q_ref=None,
        qd_ref=None,
        u=u_arr[keep],
        x=xs[keep],
        signals={key: val for key, val in parts.items() if key not in ("q", "qd")},
        stats={"engine": "open-loop", **sampler.stats()},
        success=success,
        message=message,
    )
