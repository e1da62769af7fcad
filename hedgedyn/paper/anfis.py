"""The ANFIS-PID of the paper's Table 1: its shipped networks, and how they were trained.

The general machinery (training data, the offline optimisation, the schedule and its files)
is :mod:`hedgedyn.control.anfis_pid`; this module binds it to the paper's cases: the networks
shipped in ``hedgedyn/paper/networks`` (written by ``hedgedyn train-anfis --out
hedgedyn/paper/networks`` with the default settings; nothing is retrained at run time), the
optimised source trained on a case's reference, and :func:`train_networks`, what
``hedgedyn train-anfis`` runs.
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from hedgedyn._io import check_output_dir, make_output_dir
from hedgedyn._native import interrupts_as_themselves
from hedgedyn.anfis.network import Anfis
from hedgedyn.control.anfis_pid import (
    E_RANGE,
    EC_RANGE,
    MS_MAX_OPTIMISED,
    OUTPUTS,
    SOURCES,
    AnfisGainSchedule,
    OptimisedSchedule,
    TrainSettings,
    fit_network,
    load_networks,
    optimise_schedule,
    save_networks,
    source_folder,
    table_network,
    train_expert,
    training_inputs,
)
from hedgedyn.control.tuning import Tuned
from hedgedyn.errors import HedgedynWarning, InputError
from hedgedyn.paper.cases import base_gains, reference
from hedgedyn.paper.data import CASES, DT, T_FINAL
from hedgedyn.plant import HydraulicArm

__all__ = [
    "DEFAULT_SETTINGS",
    "DEFAULT_SOURCE",
    "anfis_pid_schedule",
    "default_data_dir",
    "train_networks",
    "train_optimised",
]

#: Source used by Table 1's ANFIS-PID column. "optimised": the expert source only imitates
#: the fuzzy PID (its Table 1 column equals FPID's to the fit error), so it cannot show what
#: the paper claims for ANFIS-PID, a schedule learned from data that does better than the
#: expert table; see docs/theory/anfis_pid.rst for both sources' numbers.
DEFAULT_SOURCE: str = "optimised"
#: The shipped networks' training settings (:class:`~hedgedyn.control.anfis_pid.TrainSettings`).
DEFAULT_SETTINGS: TrainSettings = TrainSettings()


def default_data_dir() -> Path:
    """Folder of the shipped networks (package data ``hedgedyn/paper/networks``)."""
    return Path(str(resources.files("hedgedyn.paper") / "networks"))


def _check_case(case: str) -> str:
    if case not in CASES:
        raise InputError(f"case must be one of {CASES}, got {case!r}")
    return case


def _check_source(source: str) -> str:
    if source not in SOURCES:
        raise InputError(f"source must be one of {SOURCES}, got {source!r}")
    return source


@interrupts_as_themselves
def train_optimised(
    plant: Any,
    case: str = "top",
    settings: TrainSettings = DEFAULT_SETTINGS,
    *,
    tuned: Tuned | None = None,
    schedule: OptimisedSchedule | None = None,
    on_step: Callable[[str], None] | None = None,
) -> tuple[list[list[Anfis]], dict[str, Any]]:
    """Optimise the schedule of ``case`` and fit the per-joint networks to it.

    Parameters
    ----------
    plant : HydraulicArm
    case : {"top", "side"}
    settings : TrainSettings
    tuned : Tuned, optional
        :func:`hedgedyn.paper.base_gains` of the case (computed if omitted).
    schedule : OptimisedSchedule, optional
        A finished optimisation (skips it; used to check the fitting step alone).
    on_step : callable, optional
        Called with a label when each step is done: each joint's optimisation, then each of
        the ``3 n_joints`` network fits (:func:`train_networks` drives a progress bar with it).

    Returns
    -------
    networks : list (per joint) of lists (ΔKp, ΔKi, ΔKd) of Anfis
    report : dict
        Optimisation result, fit RMSE per joint and output, base gains; the manifest.
    """
    _check_case(case)
    tuned = base_gains(case, plant) if tuned is None else tuned
    if schedule is None:
        schedule = optimise_schedule(
            tuned,
            reference(case),
            dt=DT,
            t_final=T_FINAL,
            max_iter=settings.max_iter,
            on_step=on_step,
        )
    X, Xv = training_inputs(settings)
    nets: list[list[Anfis]] = []
    fits: list[dict[str, Any]] = []
    for j in range(schedule.tables.shape[0]):
        row, fit_j = [], {}
        for k, name in enumerate(OUTPUTS):
            target = table_network(schedule.tables[j, :, k], name)
            net, fit = fit_network(
                X, target.predict(X), Xv, target.predict(Xv), name, settings.epochs
            )
            row.append(net)
            fit_j[name] = fit
            if on_step is not None:
                on_step(f"joint {j + 1} {name} fit")
        nets.append(row)
        fits.append(fit_j)
    report = {
        "source": "optimised",
        "case": case,
        "shared_across_joints": False,
        "ms_max": MS_MAX_OPTIMISED,
        "bounds": [[[-b, b] for b in bj] for bj in schedule.bounds.tolist()],
        "optimisation": schedule.as_dict(),
        "fit": fits,
        "base_gains": tuned.gains.as_array().tolist(),
        "e_max": tuned.e_max.tolist(),
        "ec_max": tuned.ec_max.tolist(),
    }
    return nets, report


def anfis_pid_schedule(
    plant: Any,
    *,
    case: str = "top",
    tuned: Tuned | None = None,
    source: str = DEFAULT_SOURCE,
    data_dir: str | os.PathLike[str] | None = None,
) -> AnfisGainSchedule:
    """The ANFIS-PID gain schedule of Table 1 (shipped networks; no retraining).

    Parameters
    ----------
    plant : HydraulicArm
        Used only to tune the base gains when ``tuned`` is omitted.
    case : {"top", "side"}
        The case (quantisation bounds; the optimised source's networks).
    tuned : Tuned, optional
        Base gains and error bounds: ``ke = 6 / e_max``, ``kec = 3 / ec_max`` as the FPID.
    source : {"expert", "optimised"}
        Training-data source (default :data:`DEFAULT_SOURCE`).
    data_dir : path, optional
        Networks written by ``hedgedyn train-anfis --out DIR`` instead of the shipped ones.

    Returns
    -------
    AnfisGainSchedule
        ``(e, ec) -> (3, n_joints)`` increments for :class:`hedgedyn.control.PID`.

    Warns
    -----
    HedgedynWarning
        If the optimised networks were trained for other base gains or error bounds than
        ``tuned`` (another plant): their increments are then not optimised for it.
    """
    _check_source(source)
    _check_case(case)
    if tuned is None:
        tuned = base_gains(case, plant)
    base = default_data_dir() if data_dir is None else Path(data_dir)
    nets, manifest = load_networks(base / source_folder(source, case))
    n = tuned.gains.n
    if source == "expert":
        networks = [nets[0]] * n
        bounds = np.broadcast_to(np.array(manifest["bounds"], dtype=np.float64), (n, 3, 2))
    else:
        networks = nets
        bounds = np.array(manifest["bounds"], dtype=np.float64)
        if len(nets) != n:
            raise InputError(f"the optimised networks are for {len(nets)} joints, not {n}")
        same = np.allclose(manifest["base_gains"], tuned.gains.as_array(), rtol=1e-3) and (
            np.allclose(manifest["e_max"], tuned.e_max, rtol=1e-3)
            and np.allclose(manifest["ec_max"], tuned.ec_max, rtol=1e-3)
        )
        if not same:
            warnings.warn(
                "the optimised ANFIS-PID networks were trained for other base gains or error "
                "bounds than the given ones; retrain with `hedgedyn train-anfis --source "
                "optimised` for this plant",
                HedgedynWarning,
                stacklevel=2,
            )
    ke = E_RANGE[1] / tuned.e_max
    kec = EC_RANGE[1] / tuned.ec_max
    return AnfisGainSchedule(networks, ke, kec, bounds, source=source)


@interrupts_as_themselves
def train_networks(
    out: str | os.PathLike[str],
    *,
    sources: Sequence[str] = SOURCES,
    cases: Sequence[str] = CASES,
    settings: TrainSettings = DEFAULT_SETTINGS,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """Train the requested sources (and cases of the optimised one) and save them under ``out``.

    What ``hedgedyn train-anfis`` runs. The expert source is one shared set; the optimised
    source one set per case, trained on the default arm.

    Parameters
    ----------
    out : path
        Output folder; each set goes to its :func:`~hedgedyn.control.anfis_pid.source_folder`.
    sources, cases : sequences of str
    settings : TrainSettings
    on_done : callable, optional
        Called with each set's summary when it is written (for progress output).
    progress : bool
        Show a tqdm progress bar per set (on standard error), one step per joint
        optimisation and per network fit: 3 steps for the expert set, ``4 n_joints`` for an
        optimised one (16 for the paper's arm, about 50 s).

    Returns
    -------
    list of dict
        Per set: ``source``, ``case`` (None for expert), ``folder``, ``seconds`` and the
        training ``report``.

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown source or case, or an ``out`` that cannot be written (checked before
        any training).
    """
    for s in sources:
        _check_source(s)
    for c in cases:
        _check_case(c)
    root = check_output_dir(out, what="networks folder")  # before minutes of training
    done: list[dict[str, Any]] = []
    arm = HydraulicArm.default() if "optimised" in sources else None
    for source in sources:
        todo: list[str | None] = [None] if source == "expert" else list(cases)
        for case in todo:
            t0 = time.perf_counter()
            steps = len(OUTPUTS) if arm is None or case is None else 4 * arm.n_joints
            label = source if case is None else f"{source} {case}"
            with tqdm(total=steps, desc=label, unit="step", disable=not progress) as bar:

                def step(what: str, bar: Any = bar) -> None:
                    bar.set_postfix_str(what, refresh=False)
                    bar.update(1)

                if case is None:
                    shared, report = train_expert(settings, on_step=step)
                    nets = [shared]
                    folder = root / source_folder(source, "top")
                else:
                    nets, report = train_optimised(arm, case, settings, on_step=step)
                    folder = root / source_folder(source, case)
            make_output_dir(root, what="networks folder")
            save_networks(folder, nets, report, settings)
            summary = {
                "source": source,
                "case": case,
                "folder": folder,
                "seconds": time.perf_counter() - t0,
                "report": report,
            }
            done.append(summary)
            if on_done is not None:
                on_done(summary)
    return done
