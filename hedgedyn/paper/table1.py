"""The reproduction of the seed paper's Table 1 (and Figures 10-11), from public pieces.

:func:`run_table1` does, for each controller, exactly what a user can do by hand::

    arm = hd.HydraulicArm.default()
    tuned = hd.paper.base_gains(case, arm)
    ctrl = hd.paper.controller(name, arm, case=case, tuned=tuned)
    res = hd.simulate(arm, ctrl, hd.paper.reference(case), t_final=10.0, dt=1e-3,
                      x0=hd.paper.initial_state(case, arm))
    res.metrics().mae, res.metrics().rmse

and :func:`format_table` prints the result in the paper's layout with the paper's values
(:mod:`hedgedyn.paper`) beside ours. A controller whose run fails is reported as ``failed``
with the solver's message; no placeholder numbers are ever shown.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hedgedyn import _io
from hedgedyn._native import interrupts_as_themselves
from hedgedyn.control.anfis_pid import source_folder
from hedgedyn.errors import InputError, InputTypeError, SimulationError
from hedgedyn.paper.anfis import DEFAULT_SOURCE
from hedgedyn.paper.cases import INITIAL_STATES, base_gains, check_case, initial_state, reference
from hedgedyn.paper.controllers import controller
from hedgedyn.paper.data import CONTROLLERS, DT, T_FINAL, TABLE1, TABLE1_RATIOS_TEXT
from hedgedyn.plant import HydraulicArm
from hedgedyn.simulation import DEFAULT_ENGINE, ENGINES, SimulationResult, simulate
from hedgedyn.simulation.accuracy import RTOL, resolve
from hedgedyn.simulation.grid import sample_count

if TYPE_CHECKING:  # pandas is imported by the functions that build frames (import stays fast)
    import pandas as pd

__all__ = [
    "Table1Result",
    "accuracy_lines",
    "accuracy_to_json",
    "format_table",
    "run_table1",
    "timeseries",
    "to_json",
    "write_json",
    "write_timeseries",
]


@dataclass(frozen=True, slots=True)
class Table1Result:
    """The runs behind one Table 1."""

    case: str
    """Trimming case ("top" is the paper's Table 1)."""
    initial: str
    """Initial state kind (:func:`hedgedyn.paper.initial_state`)."""
    runs: dict[str, SimulationResult]
    """Finished runs by controller name."""
    failed: dict[str, str] = field(default_factory=dict)
    """Controllers whose run failed, with the solver's message (no numbers are reported)."""
    gains: dict[str, list[float]] = field(default_factory=dict)
    """Base gains ``kp, ki, kd`` (per joint)."""
    parameters: dict[str, Any] = field(default_factory=dict)
    """Scenario and model settings, for the JSON."""


@interrupts_as_themselves
def run_table1(
    case: str = "top",
    controllers: Sequence[str] = CONTROLLERS,
    *,
    initial: str = "rest",
    plant=None,
    t_final: float = T_FINAL,
    progress: bool = False,
    anfis_source: str | None = None,
    anfis_data_dir: str | None = None,
    engine: str = DEFAULT_ENGINE,
    accuracy: float | None = RTOL,
) -> Table1Result:
    """Simulate the controllers on a case and collect the runs.

    Parameters
    ----------
    case : {"top", "side"}
    controllers : sequence of str
        Names from :data:`hedgedyn.paper.CONTROLLERS`.
    initial : {"rest", "zero"}
        Initial state kind.
    plant : HydraulicArm, optional
        The default arm if omitted.
    t_final : float
        Simulated time (s); the paper's 10 s by default (shorter only for quick checks).
    progress : bool
        Show tqdm progress bars.
    anfis_source, anfis_data_dir : str, optional
        Training source and folder of the ANFIS-PID networks
        (:func:`hedgedyn.paper.controller`).
    engine : {"continuous", "sampled", "rk4"}
        The engine of :func:`hedgedyn.simulate` (:data:`hedgedyn.simulation.ENGINES`; how
        far their Table 1 metrics differ is measured in ``docs/theory/performance.rst``).
    accuracy : float or None
        Target relative integration error of every MAE and RMSE (1 % by default): each run
        is checked by the same run with every tolerance 100x tighter (``"rk4"``: twice the
        substeps) and tightened once more where a metric misses it
        (:func:`hedgedyn.simulation.accuracy.resolve`); the runs carry their
        ``metric_error``. None: the runs at the engine's defaults, unchecked.

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown case, initial state, controller or engine, or a run length that cannot
        be simulated (checked before anything is tuned or run).
    """
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, got {engine!r}")
    check_case(case)
    if initial not in INITIAL_STATES:
        raise InputError(f"initial must be one of {INITIAL_STATES}, got {initial!r}")
    if isinstance(controllers, str) or not isinstance(controllers, Sequence):
        raise InputTypeError(
            f"controllers must be a sequence of names from {CONTROLLERS}, got {controllers!r}"
        )
    for name in controllers:
        if name not in CONTROLLERS:
            raise InputError(f"controller must be one of {CONTROLLERS}, got {name!r}")
    sample_count(t_final, DT)  # a run too short or too long is refused before any tuning
    if accuracy is not None and not (
        isinstance(accuracy, (int, float)) and np.isfinite(accuracy) and 0 < accuracy < 1
    ):
        raise InputError(f"accuracy must be in (0, 1) or None, got {accuracy!r}")
    arm = HydraulicArm.default() if plant is None else plant
    tuned = base_gains(case, arm)
    ref = reference(case)
    x0 = initial_state(case, arm, initial=initial)
    runs: dict[str, SimulationResult] = {}
    failed: dict[str, str] = {}
    sources: dict[str, str] = {}
    folders: dict[str, str] = {}
    for name in controllers:
        ctrl = controller(
            name,
            arm,
            case=case,
            tuned=tuned,
            anfis_source=anfis_source or DEFAULT_SOURCE,
            anfis_data_dir=anfis_data_dir,
        )
        if name == "ANFIS-PID":
            sources[name] = str(getattr(ctrl.schedule, "source", "unknown"))
            if anfis_data_dir is not None:  # None: the networks shipped with hedgedyn
                folders[name] = str(
                    Path(anfis_data_dir) / source_folder(anfis_source or DEFAULT_SOURCE, case)
                )
        options = {"progress": progress} if engine == "sampled" else {}
        run = functools.partial(simulate, arm, ctrl, ref, t_final=t_final, dt=DT, x0=x0)
        try:
            if accuracy is None:
                runs[name] = run(engine=engine, **options)
            else:
                runs[name] = resolve(
                    functools.partial(run, engine=engine),
                    engine=engine,
                    options=options,
                    rtol=accuracy,
                )
        except SimulationError as exc:
            failed[name] = str(exc)
    g = tuned.gains
    return Table1Result(
        case=case,
        initial=initial,
        runs=runs,
        failed=failed,
        gains={"kp": g.kp.tolist(), "ki": g.ki.tolist(), "kd": g.kd.tolist()},
        parameters={
            "dt": DT,
            "t_final": float(t_final),
            "q0": ref.q0.tolist(),
            "qf": ref.qf.tolist(),
            "initial_state": initial,
            "engine": engine,
            "e_max": tuned.e_max.tolist(),
            "ec_max": tuned.ec_max.tolist(),
            "plant": repr(arm),
            "anfis_training_source": sources.get("ANFIS-PID"),
            "anfis_networks": folders.get("ANFIS-PID"),
            "accuracy": accuracy,
        },
    )


def _ratios(result: Table1Result) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    if "ANFIS-PID" not in result.runs:
        return out
    a = result.runs["ANFIS-PID"].metrics()
    for other in ("PID", "FPID"):
        if other in result.runs:
            o = result.runs[other].metrics()
            out[f"mae_vs_{other}"] = (100 * a.mae / o.mae).tolist()
            out[f"rmse_vs_{other}"] = (100 * a.rmse / o.rmse).tolist()
    return out


def to_json(result: Table1Result) -> dict[str, Any]:
    """The results as a JSON-ready dict (deterministic: no timings).

    Keys: one per controller (``{"mae": [4], "rmse": [4], ...}`` or ``{"status": "failed",
    "reason": ...}``), ``"paper"`` (the published Table 1 and ratios with ``"case": "top"``,
    or null for another case: the paper reports none), ``"ratios"`` (ours, in percent),
    ``"scenario"``, ``"parameters"`` and ``"gains"``. Non-finite numbers are written as null
    (strict JSON).
    """
    out: dict[str, Any] = {}
    for name in CONTROLLERS:
        if name in result.runs:
            res = result.runs[name]
            m = res.metrics()
            out[name] = {
                "mae": m.mae.tolist(),
                "rmse": m.rmse.tolist(),
                "max_error": m.max_error.tolist(),
                "overshoot": m.overshoot.tolist(),
                "tracking_time": [float(x) if np.isfinite(x) else None for x in m.tracking_time],
                # None for the compiled RK4 engine, which takes no IDAS steps
                "idas_steps": int(res.stats["nsteps"]) if "nsteps" in res.stats else None,
                **accuracy_to_json(res, rtol=result.parameters.get("accuracy") or RTOL),
            }
            if name == "ANFIS-PID":
                out[name]["training_source"] = result.parameters.get("anfis_training_source")
        elif name in result.failed:
            out[name] = {"status": "failed", "reason": result.failed[name]}
    # The paper reports Table 1 for the "top" case only: another case's JSON has no paper
    # numbers to compare with (null), and the block says which case they are for.
    if result.case == "top":
        out["paper"] = {
            "case": "top",
            **{k: {kk: list(vv) for kk, vv in v.items()} for k, v in TABLE1.items()},
            "ratios": {k: list(v) for k, v in TABLE1_RATIOS_TEXT.items()},
        }
    else:
        out["paper"] = None
    out["ratios"] = _ratios(result)
    out["scenario"] = {"case": result.case, "initial_state": result.initial}
    out["parameters"] = dict(result.parameters)
    out["gains"] = dict(result.gains)
    return out


def write_json(result: Table1Result, path: str | Path) -> Path:
    """Write :func:`to_json` to ``path`` as strict JSON (missing numbers as ``null``),
    atomically, with the permissions of the umask."""
    return _io.write_json(path, to_json(result))


def timeseries(result: Table1Result) -> pd.DataFrame:
    """The time series of every finished run in one tidy :class:`pandas.DataFrame`.

    The rows of each run's :meth:`~hedgedyn.simulation.SimulationResult.to_pandas` (columns
    ``t`` (s), ``signal``, ``joint``, ``value``, ``unit``) with a ``controller`` column in
    front, controllers in Table 1's order. ``df.attrs`` holds the case, the initial state,
    the engine and the units by signal.

    Raises
    ------
    hedgedyn.errors.InputError
        If no controller's run finished (there is no time series).
    """
    import pandas as pd

    names = [n for n in CONTROLLERS if n in result.runs]
    if not names:
        raise InputError(
            f"no controller's run finished (failed: {sorted(result.failed)}): no time series"
        )
    frames, units = [], {}
    for name in names:
        df = result.runs[name].to_pandas()
        units.update(df.attrs.get("units", {}))
        df.insert(0, "controller", name)
        frames.append(df)
    out = pd.concat(frames, ignore_index=True)
    out["controller"] = pd.Categorical(out["controller"], categories=names)
    for col in ("signal", "unit"):  # categories differ between runs: set them again
        out[col] = out[col].astype(str).astype("category")
    out.attrs = {
        "case": result.case,
        "initial_state": result.initial,
        "engine": str(result.parameters.get("engine", "")),
        "units": units,
    }
    return out


def write_timeseries(result: Table1Result, path: str | Path) -> Path:
    """Write :func:`timeseries` to ``path`` as Parquet, atomically, with the permissions of
    the umask (read it back with :func:`pandas.read_parquet`)."""
    df = timeseries(result)
    return _io.atomic_write(path, lambda tmp: df.to_parquet(tmp, index=False))


def accuracy_to_json(res: SimulationResult, *, rtol: float = RTOL) -> dict[str, Any]:
    """A run's integration-error estimate for the JSON of a table.

    Keys ``"integration_error"`` (the estimate per metric and joint, rad, with its method
    and the run's tolerances; null for an unchecked run) and ``"resolved"`` (per joint:
    whether the MAE and RMSE errors are below ``rtol`` of them; null when unchecked).
    """
    err = res.metric_error
    if err is None:
        return {"integration_error": None, "resolved": None}
    return {
        "integration_error": err.as_dict(),
        "resolved": [bool(v) for v in err.resolved(res.metrics(), rtol=rtol)],
    }


def accuracy_lines(runs: Mapping[str, SimulationResult], *, rtol: float = RTOL) -> list[str]:
    """The lines of a table that state its numbers' integration error.

    Per run: the largest relative error of its MAE and of its RMSE over the joints, the
    tolerances of the run and how the error was estimated, and whether every MAE and RMSE
    has an error below ``rtol`` of it (the check passed) or which are bounds only.
    """
    if not runs:
        return []
    checked = {n: (r, r.metric_error) for n, r in runs.items() if r.metric_error is not None}
    if not checked:
        return ["Integration error: not estimated (accuracy=None).", ""]
    method = next(iter(checked.values()))[1].method
    lines = [
        f"Integration error of each MAE and RMSE (estimated: {method}); largest relative "
        f"error over the joints, MAE / RMSE; target below {100 * rtol:g} %:"
    ]
    passed = True
    for n, (r, err) in checked.items():
        m = r.metrics()
        rel_mae, rel_rmse = np.max(err.relative(m, "mae")), np.max(err.relative(m, "rmse"))
        ok = err.resolved(m, rtol=rtol)
        passed &= bool(np.all(ok))
        verdict = (
            "passed"
            if np.all(ok)
            else "bounds only on joint(s) " + ", ".join(str(j + 1) for j in np.flatnonzero(~ok))
        )
        lines.append(f"  {n:>10}: {rel_mae:.1e} / {rel_rmse:.1e} at {err.setting}: {verdict}")
    unchecked = sorted(set(runs) - set(checked))
    if unchecked:
        passed = False
        lines.append(f"  not estimated (the check run failed): {', '.join(unchecked)}")
    lines.append(
        f"  check {'passed' if passed else 'NOT passed'}: every printed MAE and RMSE "
        + ("is resolved to the target" if passed else "marked '<=' is an upper bound")
    )
    lines.append("")
    return lines


def _fmt(x: float) -> str:
    return f"{x:.6f}"


def _cell(res: SimulationResult, key: str, j: int, rtol: float) -> str:
    # a metric whose integration error is not below rtol of it is printed as its bound
    value = float(getattr(res.metrics(), key)[j])
    err = res.metric_error
    if err is None or float(err.relative(res.metrics(), key)[j]) < rtol:
        return _fmt(value)
    return "<=" + _fmt(value + float(getattr(err, key)[j]))


def format_table(result: Table1Result) -> str:
    """Table 1 in the paper's layout, ours beside the paper's, plus the quoted ratios."""
    lines = [
        f"Table 1 -- case {result.case!r}, initial state {result.initial!r}, "
        f"{result.parameters['t_final']:g} s at {DT * 1e3:g} ms, "
        f"engine {result.parameters.get('engine', DEFAULT_ENGINE)!r}",
        "Mean absolute error and root mean square error of trajectory tracking (rad);",
        "each cell: hedgedyn / paper.",
    ]
    if result.case != "top":
        lines.append("The paper reports Table 1 for the 'top' case only: its column reads n/a.")
    source = result.parameters.get("anfis_training_source")
    if source:
        folder = result.parameters.get("anfis_networks")
        where = "the ones shipped with hedgedyn" if folder is None else f"loaded from {folder!r}"
        lines.append(f"ANFIS-PID networks: {where}, trained on the {source!r} source.")
    lines.append("")
    names = CONTROLLERS
    metrics = {n: r.metrics() for n, r in result.runs.items()}
    rtol = result.parameters.get("accuracy") or RTOL
    # one block per metric (the paper's two halves), so that a row fits a terminal
    for key in ("mae", "rmse"):
        head = f"{'joint':>5} | " + " | ".join(f"{key.upper() + ' ' + n:^21}" for n in names)
        lines += [head, "-" * len(head)]
        for j in range(4):
            row = []
            for n in names:
                ours = _cell(result.runs[n], key, j, rtol) if n in metrics else "failed  "
                theirs = _fmt(TABLE1[n][key][j]) if result.case == "top" else "   n/a  "
                row.append(f"{ours:>9} / {theirs}")
            lines.append(f"{j + 1:>5} | " + " | ".join(row))
        lines.append("")
    ratios = _ratios(result)
    lines.append("ANFIS-PID as a percentage of PID and FPID (ours / paper's text):")
    for key, quoted in TABLE1_RATIOS_TEXT.items():
        ours = ratios.get(key)
        ours_s = ", ".join(f"{v:.2f}" for v in ours) if ours else "failed"
        quoted_s = ", ".join(f"{v:.2f}" for v in quoted) if result.case == "top" else "n/a"
        lines.append(f"  {key:>13}: {ours_s:>28} / {quoted_s}")
    for name, reason in result.failed.items():
        lines.append(f"{name}: FAILED -- {reason}")
    lines.append("")
    lines += accuracy_lines(result.runs, rtol=result.parameters.get("accuracy") or RTOL)
    lines.append(
        "Base gains (IAE-optimal under M_s <= 1.7, hedgedyn.control.tuning): "
        + "; ".join(
            f"joint {j + 1}: Kp={result.gains['kp'][j]:.4g} Ki={result.gains['ki'][j]:.4g} "
            f"Kd={result.gains['kd'][j]:.4g}"
            for j in range(4)
        )
    )
    return "\n".join(_io.fit_lines(lines))
