r"""The seed paper's cases, piece by piece, so that Table 1 can be rebuilt by hand.

``reference(case)``
    The joint trajectories of Eq. (6) ("top", the Table 1 case) or Eq. (7) ("side"), with the
    printed typos corrected (:func:`hedgedyn.paper.trajectories.paper_trajectory`).
``initial_state(case, plant, initial=...)``
    The paper does not state the arm's initial state. ``"rest"`` (default): at rest on the
    trajectory's start with the holding pressures (:meth:`HydraulicArm.equilibrium`).
    ``"zero"``: Simulink's default of zero initial integrator states, ``x = 0`` -- the arm
    stretched out horizontally with no pressure, 2.1 rad away from the reference. With the
    cylinder geometry of Eq. (11) this state is outside the cylinders' ranges (J = 0 at
    :math:`\theta = 0`), so the coupled model cannot start there: :func:`hedgedyn.simulate`
    raises a :class:`~hedgedyn.errors.SimulationError` (see the reproduction page).
``base_gains(case, plant)``
    The baseline PID gains of :func:`hedgedyn.control.tuning.tune_pid_gains` on that case, and
    the fuzzy quantisation bounds from the fixed-gain PID's run.

:func:`hedgedyn.paper.controller` builds the Table 1 controllers from these; then
``simulate(plant, controller, reference(case), x0=initial_state(case, plant))`` (10 s, 1 ms)
gives the run, whose :meth:`~hedgedyn.SimulationResult.metrics` are a column of Table 1.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from hedgedyn._io import cache_dir, write_json
from hedgedyn._version import __version__
from hedgedyn.control import PID, PIDGains
from hedgedyn.control.tuning import JointTuning, Tuned, tune_pid_gains
from hedgedyn.errors import HedgedynError, InputError, InputTypeError
from hedgedyn.kinematics import QuinticTrajectory
from hedgedyn.paper.data import CASES, DT, T_FINAL
from hedgedyn.paper.trajectories import paper_trajectory
from hedgedyn.simulation.rk4 import simulate_rk4

__all__ = ["INITIAL_STATES", "Case", "base_gains", "check_case", "initial_state", "reference"]

Case = Literal["top", "side"]
#: Initial-state kinds of :func:`initial_state`.
INITIAL_STATES: tuple[str, ...] = ("rest", "zero")


def check_case(case: object) -> str:
    """``case`` if it is one of :data:`~hedgedyn.paper.data.CASES`, else an InputError."""
    if case not in CASES:
        raise InputError(f"case must be one of {CASES}, got {case!r}")
    return str(case)


def reference(case: Case = "top") -> QuinticTrajectory:
    """The joint reference of the case (Eq. 6 or 7), a callable ``t -> (q, qd, qdd)``."""
    return paper_trajectory(check_case(case))  # type: ignore[arg-type]


def initial_state(
    case: Case, plant: Any, *, initial: Literal["rest", "zero"] = "rest"
) -> NDArray[np.float64]:
    """Initial plant state ``(q, qd, tau)`` for a case (see the module docstring).

    Parameters
    ----------
    case : {"top", "side"}
    plant : HydraulicArm
    initial : {"rest", "zero"}
        ``"rest"``: at rest at the reference's start, holding pressure. ``"zero"``: all
        states zero (Simulink's default initial conditions).
    """
    ref = reference(case)
    if not (hasattr(plant, "equilibrium") and hasattr(plant, "n_states")):
        raise InputTypeError(
            f"plant must be a plant model such as hedgedyn.HydraulicArm, got "
            f"{type(plant).__name__}"
        )
    if initial == "rest":
        x, _ = plant.equilibrium(ref.q0)
        return x
    if initial == "zero":
        return np.zeros(plant.n_states)
    raise InputError(f"initial must be one of {INITIAL_STATES}, got {initial!r}")


#: Version of the tuning procedure in the cache key: bump when base_gains' result changes for
#: the same plant (a cached result of an older procedure is then never used).
_TUNING_VERSION = 1


def _cache_key(case: str, plant: Any) -> str:
    # The plant's fingerprint (its structure: URDF geometry, actuator options; and every
    # parameter value), plus the case and the run's defaults.
    text = "\n".join(
        [
            plant.fingerprint,
            case,
            repr((DT, T_FINAL, _TUNING_VERSION, __version__)),
        ]
    )
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _tuned_to_json(tuned: Tuned) -> dict[str, Any]:
    return {
        "gains": tuned.gains.as_array().tolist(),
        "e_max": tuned.e_max.tolist(),
        "ec_max": tuned.ec_max.tolist(),
        "details": [
            {
                "kp": d.kp,
                "ki": d.ki,
                "kd": d.kd,
                "ms": d.ms,
                "iae": d.iae,
                "plant": [np.asarray(d.plant[0]).tolist(), np.asarray(d.plant[1]).tolist()],
                "e_max": d.e_max,
                "ec_max": d.ec_max,
            }
            for d in tuned.details
        ],
    }


def _tuned_from_json(data: dict[str, Any]) -> Tuned:
    k = np.asarray(data["gains"], dtype=float)
    details = tuple(
        JointTuning(
            kp=float(d["kp"]),
            ki=float(d["ki"]),
            kd=float(d["kd"]),
            ms=float(d["ms"]),
            iae=float(d["iae"]),
            plant=(np.asarray(d["plant"][0], dtype=float), np.asarray(d["plant"][1], dtype=float)),
            e_max=float(d["e_max"]),
            ec_max=float(d["ec_max"]),
        )
        for d in data["details"]
    )
    return Tuned(
        gains=PIDGains(kp=k[0], ki=k[1], kd=k[2]),
        details=details,
        e_max=np.asarray(data["e_max"], dtype=float),
        ec_max=np.asarray(data["ec_max"], dtype=float),
    )


_MEMO: dict[str, Tuned] = {}


def base_gains(case: Case, plant: Any, *, cache: bool = True) -> Tuned:
    """Tune the baseline gains on ``plant`` for ``case`` and size the fuzzy universes.

    The result is deterministic, so it is cached (``cache=True``): in this process, and on
    disk (``~/.cache/hedgedyn/tuning``, :func:`hedgedyn._io.cache_dir`) under a hash of the
    plant's whole DAE, the case and the run's defaults, so ``hedgedyn table1`` does not re-tune
    on every call; any change of a parameter, the URDF or the actuator options is a new key.

    The gains come from :func:`hedgedyn.control.tuning.tune_pid_gains` (deterministic). The
    quantisation bounds ``e_max``, ``ec_max`` are the peaks of the error and of its
    backward-difference rate (the PID's ``D`` term, the fuzzy input ``ec``) in the fixed-gain
    PID's 10 s run on the nonlinear plant from rest, computed with the ``"rk4"`` engine (about
    0.3 s): the rule of
    :meth:`hedgedyn.control.fuzzy_pid.FuzzyGainScheduler.from_error_bounds` that the expected
    signals span the universes. (The linear design's peaks, in ``details``, underestimate the
    error rate by one to two orders of magnitude: friction and the hydraulic resonances are not
    in it.)
    """
    key = _cache_key(check_case(case), plant) if cache else ""
    if cache:
        if key in _MEMO:
            return _MEMO[key]
        folder = cache_dir("tuning")
        path = None if folder is None else folder / f"{key}.json"
        if path is not None and path.is_file():
            try:
                tuned = _tuned_from_json(json.loads(path.read_text(encoding="utf-8")))
            except (OSError, ValueError, KeyError, TypeError):
                tuned = None  # a damaged entry is recomputed and rewritten
            if tuned is not None:
                _MEMO[key] = tuned
                return tuned
    tuned = _tune(case, plant)
    if cache:
        _MEMO[key] = tuned
        if path is not None:
            with contextlib.suppress(HedgedynError):  # an unwritable cache is not an error
                write_json(path, _tuned_to_json(tuned))
    return tuned


def _tune(case: Case, plant: Any) -> Tuned:
    ref = reference(case)
    gains, details = tune_pid_gains(plant, ref, dt=DT, t_final=T_FINAL)
    pid = PID(gains=gains, dt=DT, u_max=plant.rated_voltage, name="PID")
    run = simulate_rk4(plant, pid, ref, t_final=T_FINAL, dt=DT, x0=initial_state(case, plant))
    e = run.error
    ec = np.diff(e, axis=0) / DT
    return Tuned(
        gains=gains,
        details=details,
        e_max=np.max(np.abs(e), axis=0),
        ec_max=np.max(np.abs(ec), axis=0),
    )
