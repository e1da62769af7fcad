"""The controllers of the paper's Table 1, configured as the paper does."""

from __future__ import annotations

import os
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from hedgedyn.control import PID
from hedgedyn.control.fuzzy_pid import FuzzyGainScheduler
from hedgedyn.control.tuning import Tuned
from hedgedyn.errors import InputError
from hedgedyn.paper.anfis import DEFAULT_SOURCE, anfis_pid_schedule
from hedgedyn.paper.cases import Case, base_gains
from hedgedyn.paper.data import CONTROLLERS, DT

__all__ = ["SCHEDULE_FORMS", "controller"]

#: CasADi forms of the fuzzy gain schedule (:func:`controller`'s ``schedule_form``).
SCHEDULE_FORMS: tuple[str, ...] = ("lookup", "exact")


def controller(
    name: str,
    plant: Any,
    *,
    case: Case = "top",
    tuned: Tuned | None = None,
    anfis_source: str = DEFAULT_SOURCE,
    anfis_data_dir: str | os.PathLike[str] | None = None,
    schedule_form: str = "lookup",
) -> PID:
    """A controller of Table 1, configured as the paper does.

    One controller per joint, sampled at 1 ms, output saturated at the valves' rated voltage,
    and the same base gains for all three.

    Parameters
    ----------
    name : {"PID", "FPID", "ANFIS-PID"}
    plant : HydraulicArm
        Supplies the valves' rated voltages (the output limits).
    case : {"top", "side"}
        The case the base gains are tuned on.
    tuned : Tuned, optional
        Precomputed :func:`~hedgedyn.paper.base_gains` (to tune once for several
        controllers).
    anfis_source : {"optimised", "expert"}
        Training-data source of the ANFIS-PID networks (ANFIS-PID only).
    anfis_data_dir : path, optional
        Folder of trained networks (``hedgedyn train-anfis --out DIR``); default the ones
        shipped with hedgedyn.
    schedule_form : {"lookup", "exact"}
        The CasADi form of the FPID's and ANFIS-PID's gain schedules, used by the
        ``"continuous"`` and ``"rk4"`` engines (the ``"sampled"`` engine always evaluates
        exactly in NumPy): ``"lookup"`` (default), 97 x 97 tables -- the FPID's
        interpolated linearly (:meth:`hedgedyn.fuzzy.Fis.to_lookup`, within 0.7 % of each
        increment's range, see
        :meth:`~hedgedyn.control.fuzzy_pid.FuzzyGainScheduler.casadi_function`), the
        ANFIS-PID's networks by cubic B-splines (within 1e-5 of each increment's spread:
        the networks are smooth) -- or ``"exact"`` inference (Mamdani, or the networks'
        layers: several times slower in the continuous engine). How far the two move
        Table 1 is measured in ``docs/theory/performance.rst``.

    Returns
    -------
    PID
        The discrete PID law of :mod:`hedgedyn.control.pid`; FPID and ANFIS-PID carry their
        gain schedules.

    Raises
    ------
    hedgedyn.errors.InputError
        For an unknown controller name.
    """
    if name not in CONTROLLERS:
        raise InputError(f"controller must be one of {CONTROLLERS}, got {name!r}")
    if schedule_form not in SCHEDULE_FORMS:
        raise InputError(f"schedule_form must be one of {SCHEDULE_FORMS}, got {schedule_form!r}")
    tuned = base_gains(case, plant) if tuned is None else tuned
    common = {"gains": tuned.gains, "dt": DT, "u_max": plant.rated_voltage, "name": name}
    if name == "PID":
        return PID(**common)
    if name == "FPID":
        scheduler = FuzzyGainScheduler.from_error_bounds(tuned.e_max, tuned.ec_max)

        def schedule(e: NDArray[np.float64], ec: NDArray[np.float64]) -> NDArray[np.float64]:
            return scheduler(e, ec).T

        n = plant.n_joints
        e_s, ec_s = ca.SX.sym("e", n), ca.SX.sym("ec", n)
        dk = scheduler.casadi_function(n, lookup=schedule_form == "lookup")(e_s, ec_s).T
        symbolic = ca.Function("fpid_schedule", [e_s, ec_s], [dk], ["e", "ec"], ["dk"])
        return PID(**common, schedule=schedule, schedule_casadi=symbolic)
    schedule = anfis_pid_schedule(
        plant, case=case, tuned=tuned, source=anfis_source, data_dir=anfis_data_dir
    )
    return PID(
        **common,
        schedule=schedule,
        schedule_casadi=schedule.casadi_function(lookup=schedule_form == "lookup"),
    )
