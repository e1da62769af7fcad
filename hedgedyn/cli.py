"""The ``hedgedyn`` command line (also ``python -m hedgedyn``): the only module with argparse
and print.

Every hedgedyn error is reported as one line, ``hedgedyn: error: ...``, with exit status 2;
every output path is checked before anything runs; Ctrl-C prints what was kept and how to
resume and exits with 130 (SIGTERM: 143).
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import os
import signal
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

from threadpoolctl import threadpool_limits

from hedgedyn._io import check_output_dir, check_output_path, json_text, make_output_dir
from hedgedyn._io import write_json as write_json_file
from hedgedyn._native import STARTING_INTERRUPTED, interruptible
from hedgedyn._version import __version__
from hedgedyn.control.anfis_pid import OUTPUTS, SOURCES, TrainSettings
from hedgedyn.errors import HedgedynError, InputError
from hedgedyn.fmu import check_fmi_version, export_fmu
from hedgedyn.paper import anfis as paper_anfis
from hedgedyn.paper import calibration
from hedgedyn.paper.animations import ANIMATION_FORMATS, check_animations, save_animations
from hedgedyn.paper.cases import reference
from hedgedyn.paper.data import CASES, CONTROLLERS, DT, T_FINAL
from hedgedyn.paper.extended import (
    EXTENDED_CONTROLLERS,
    extended_to_json,
    format_extended,
    format_model_error,
    model_error_to_json,
    run_extended,
    run_model_error,
)
from hedgedyn.paper.figures import FORMATS, figure_paths, save_figures
from hedgedyn.paper.table1 import (
    format_table,
    run_table1,
    to_json,
    write_json,
    write_timeseries,
)
from hedgedyn.params import load_params
from hedgedyn.plant import HydraulicArm
from hedgedyn.simulation import DEFAULT_ENGINE, ENGINES
from hedgedyn.simulation.accuracy import RTOL
from hedgedyn.simulation.grid import sample_count
from hedgedyn.studies import robustness, sensitivity
from hedgedyn.studies.perturbations import FAMILIES, Scenario, perturbed_arm
from hedgedyn.studies.sweep import (
    BACKENDS,
    DEFAULT_SWEEP_ENGINE,
    PlantSpec,
    SweepInterrupted,
    available_controllers,
    check_plan,
    journal_dir,
    plan_sweep,
    read_table,
    run_sweep,
)

__all__ = ["build_parser", "main", "run"]


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that shows every option's default (not for flags, options without one, or a help
    that states its default itself)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        no_default = action.default is None or action.default is False  # 0 is a default
        if no_default or action.default == argparse.SUPPRESS or "default" in text:
            return text
        return super()._get_help_string(action)


# ---------------------------------------------------------------------------- table1
def _human(args: argparse.Namespace) -> Any:
    """Where the human-readable report goes: stderr when ``--json -`` puts the JSON on stdout
    (stdout then holds only the JSON), stdout otherwise."""
    return sys.stderr if getattr(args, "json", None) == "-" else sys.stdout


def _figure_formats(text: str) -> list[str]:
    return _names(text)


def _check_table1_outputs(args: argparse.Namespace) -> None:
    """Every output path of ``table1``, checked before any tuning or run."""
    if args.json and args.json != "-":
        check_output_path(args.json, what="--json file")
    if args.timeseries is not None:
        if args.timeseries == "-":
            raise InputError("--timeseries is Parquet (binary): give a file name, not '-'")
        check_output_path(args.timeseries, what="--timeseries file")
    if args.figures:
        figure_paths(args.figures, case=args.case, formats=_figure_formats(args.figure_formats))
        check_output_dir(args.figures, what="--figures folder")
    if args.animate:
        check_animations(
            args.animate, case=args.case, controllers=CONTROLLERS, fmt=args.animate_format
        )


def _table1(args: argparse.Namespace) -> int:
    if args.extended:
        return _table1_extended(args)
    if args.nmpc is not None:
        raise InputError(
            f"--nmpc {args.nmpc} needs --extended (Table 1 itself has no NMPC column)"
        )
    _check_table1_outputs(args)
    out = _human(args)
    with contextlib.ExitStack() as stack:
        data_dir = args.anfis_dir
        if args.retrain:
            # removed when the command ends: the retrained networks serve this table only
            data_dir = stack.enter_context(tempfile.TemporaryDirectory(prefix="hedgedyn_anfis_"))
            print(f"retraining the {args.anfis_source!r} ANFIS-PID networks ...", file=out)
            _train(
                data_dir,
                sources=(args.anfis_source,),
                cases=(args.case,),
                settings=TrainSettings(),
                progress=not args.no_progress,
            )
        result = run_table1(
            args.case,
            initial=args.initial,
            t_final=args.t_final,
            progress=not args.no_progress,
            anfis_source=args.anfis_source,
            anfis_data_dir=data_dir,
            engine=args.engine,
            accuracy=None if args.no_error_check else RTOL,
        )
        if args.retrain and result.parameters.get("anfis_networks"):
            result.parameters["anfis_networks"] = "retrained by --retrain, not kept"
    print(format_table(result), file=out)
    if args.json == "-":
        sys.stdout.write(json_text(to_json(result)))
    elif args.json:
        print(f"wrote {write_json(result, args.json)}", file=out)
    if not result.runs and (args.figures or args.timeseries or args.animate):
        print(
            "no figures, time series or animations written: no controller's run succeeded",
            file=sys.stderr,
        )
    elif result.runs:
        if args.timeseries:
            print(f"wrote {write_timeseries(result, args.timeseries)}", file=out)
        if args.figures:
            formats = _figure_formats(args.figure_formats)
            for path in save_figures(result.runs, args.figures, case=args.case, formats=formats):
                print(f"wrote {path}", file=out)
        if args.animate:
            for path in save_animations(
                result.runs, args.animate, case=args.case, fmt=args.animate_format
            ):
                print(f"wrote {path}", file=out)
    return 0 if not result.failed else 1


# ---------------------------------------------------------------------------- calibrate
def _calibrate(args: argparse.Namespace) -> int:
    if args.json and args.json != "-":
        check_output_path(args.json, what="--json file")
    t0 = time.perf_counter()
    family = calibration.DEFAULT_FAMILY
    study = calibration.calibration_study(
        family=family[:1] if args.quick else family,
        optimised=not args.quick,
        equivalents=not args.quick,
    )
    print(calibration.format_report(study), file=_human(args))
    print(f"hedgedyn calibrate: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if args.json == "-":
        sys.stdout.write(json_text(calibration.to_json(study)))
    elif args.json:
        print(f"wrote {write_json_file(args.json, calibration.to_json(study))}", file=_human(args))
    return 0


def _table1_extended(args: argparse.Namespace) -> int:
    for flag, bad in (
        ("--initial zero", args.initial != "rest"),
        ("--figures", args.figures),
        ("--animate", args.animate),
    ):
        if bad:
            raise InputError(f"{flag} is not available with --extended (runs start at rest)")
    if args.retrain:
        raise InputError("--retrain is not available with --extended: use --anfis-dir DIR")
    if args.json and args.json != "-":
        check_output_path(args.json, what="--json file")
    args.nmpc = args.nmpc or "table"
    names = [n for n in EXTENDED_CONTROLLERS if n != "NMPC" or args.nmpc != "none"]
    out = _human(args)

    def report(*what: Any) -> None:
        if not args.no_progress:
            line = f"  ran {' / '.join(map(str, what[:-1]))} in {what[-1]:.1f} s"
            print(line, file=out, flush=True)

    common = {
        "anfis_source": args.anfis_source,
        "anfis_data_dir": args.anfis_dir,
        "accuracy": None if args.no_error_check else RTOL,
    }
    table = run_extended(
        args.case, names, engine=args.engine, t_final=args.t_final, on_run=report, **common
    )
    print(format_extended(table), file=out)
    print(file=out)
    errors = run_model_error(
        args.case,
        plant_for=lambda e: perturbed_arm(Scenario(case=args.case, **e.plant_scales)),
        controllers=[n for n in names if n != "NMPC" or args.nmpc == "all"],
        t_final=args.t_final,
        on_run=report,
        **common,
    )
    print(format_model_error(errors), file=out)
    data = {"table1_extended": extended_to_json(table), "model_error": model_error_to_json(errors)}
    if args.json == "-":
        sys.stdout.write(json_text(data))
    elif args.json:
        print(f"wrote {write_json_file(args.json, data)}", file=out)
    return 0 if not (table.failed or errors.failed) else 1


# ---------------------------------------------------------------------------- train-anfis
def _train(
    out: str,
    *,
    sources: Sequence[str],
    cases: Sequence[str],
    settings: Any,
    progress: bool = True,
) -> None:
    def report(summary: dict[str, Any]) -> None:
        case = summary["case"]
        rep = summary["report"]
        print(
            f"{summary['source']}{'' if case is None else ' ' + case}: wrote "
            f"{summary['folder']} ({summary['seconds']:.1f} s)"
        )
        rows = [rep["fit"]] if summary["source"] == "expert" else rep["fit"]
        for j, fit in enumerate(rows):
            label = "shared" if summary["source"] == "expert" else f"joint {j + 1}"
            print(
                f"  {label}: fit RMSE (validation) "
                + ", ".join(f"{k} {fit[k]['validation_rmse']:.3g}" for k in OUTPUTS)
            )
        if summary["source"] == "optimised":
            o = rep["optimisation"]
            print(
                "  linear-loop IAE base -> optimised (rad s): "
                + ", ".join(
                    f"{a:.4g} -> {b:.4g}"
                    for a, b in zip(o["iae_base"], o["iae_optimised"], strict=True)
                )
            )

    paper_anfis.train_networks(
        out, sources=sources, cases=cases, settings=settings, on_done=report, progress=progress
    )


def _train_anfis(args: argparse.Namespace) -> int:
    settings = TrainSettings(epochs=args.epochs, seed=args.seed)
    check_output_dir(args.out, what="--out folder")
    sources = SOURCES if args.source == "all" else (args.source,)
    cases = CASES if args.case == "all" else (args.case,)
    _train(
        args.out, sources=sources, cases=cases, settings=settings, progress=not args.no_progress
    )
    return 0


# ---------------------------------------------------------------------------- sweep
def _names(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _plant(args: argparse.Namespace) -> PlantSpec:
    """The nominal plant of ``--params``, ``--cylinder-model`` and ``--valve-model``."""
    try:
        return PlantSpec.from_file(
            args.params,
            cylinder_model=args.cylinder_model,
            valve_model=args.valve_model,
            outside_range="warn" if args.allow_outside_range else "error",
        )
    except InputError as exc:  # the API's keyword -> the option
        raise InputError(
            str(exc).replace("pass outside_range='warn'", "pass --allow-outside-range")
        ) from None


def _check_sweep_options(args: argparse.Namespace) -> None:
    """The sweep options of ``sweep`` and ``robustness``, checked in milliseconds (no
    scenario drawn, no controller built; the parameter file read and validated)."""
    _check_workers(args)
    args.plant = _plant(args)
    check_plan(
        _names(args.controllers),
        _names(args.families),
        args.samples,
        seed=args.seed,
        t_final=args.t_final,
        engine=args.engine,
    )


def _run_sweep(args: argparse.Namespace, out: str | Path) -> Any:
    fams = _names(args.families)
    cases = {FAMILIES[f].fixed.get("case", args.case) for f in fams if f in FAMILIES}
    ctrls, pending = available_controllers(
        _names(args.controllers), sorted(cases), plant=args.plant
    )
    for name, reason in pending.items():
        print(f"{name}: pending, skipped -- {reason}", file=sys.stderr)
    if not ctrls:
        raise InputError("no controller left to run")
    specs = plan_sweep(
        ctrls,
        fams,
        args.samples,
        seed=args.seed,
        case=args.case,
        t_final=args.t_final,
        engine=args.engine,
        plant=args.plant,
    )
    return run_sweep(
        specs,
        out,
        backend=args.backend,
        workers=args.workers,
        scheduler=args.scheduler,
        retry_failed=args.retry_failed,
        progress=not args.no_progress,
        batch_size=args.batch_size,
    )


def _check_workers(args: argparse.Namespace) -> None:
    if args.batch_size is not None and args.batch_size < 1:
        raise InputError(f"--batch-size must be a positive number of runs, got {args.batch_size}")
    if args.workers is not None and (args.workers < 1 or args.backend == "inprocess"):
        raise InputError(
            f"--workers {args.workers} needs --backend process or dask with a positive count "
            f"(the {args.backend!r} backend runs in this process)"
            if args.workers >= 1
            else f"--workers must be a positive number of processes, got {args.workers}"
        )


def _check_sweep_out(out: str | Path, what: str) -> None:
    check_output_path(out, what=what)
    if Path(out).suffix.lower() not in (".parquet", ".csv"):
        raise InputError(f"{what} {str(out)!r} must end in .parquet or .csv")
    check_output_dir(journal_dir(out), what=f"the journal folder of {what}")


def _sweep(args: argparse.Namespace) -> int:
    _check_sweep_options(args)
    _check_sweep_out(args.out, "--out file")
    table = _run_sweep(args, args.out)
    n_fail = table.num_rows - sum(bool(v) for v in table.column("success").to_pylist())
    runs = "run" if table.num_rows == 1 else "runs"
    print(f"{table.num_rows} {runs} ({n_fail} failed) written to {args.out}")
    return 0


def _robustness(args: argparse.Namespace) -> int:
    if args.results is None:
        _check_sweep_options(args)
    else:
        _check_workers(args)
    out_dir = check_output_dir(args.out_dir, what="--out-dir folder")
    if args.results is not None:
        table = read_table(args.results)
    else:
        make_output_dir(out_dir, what="--out-dir folder")  # its journal goes inside it
        _check_sweep_out(out_dir / "runs.parquet", "results file")
        table = _run_sweep(args, out_dir / "runs.parquet")
    print(robustness.format_report(table))
    for p in robustness.write_report(table, out_dir, kind=args.plot):
        print(f"wrote {p}")
    return 0


# ---------------------------------------------------------------------------- sensitivity
def _sensitivity(args: argparse.Namespace) -> int:
    # every argument is checked before the first plant runs
    options = {"r": "--morris-r", "n": "--sobol-n", "top": "--top"}
    options |= {"num_resamples": "--num-resamples", "conf_level": "--conf-level"}
    options |= {"workers": "--workers", "batch_size": "--batch-size"}
    try:
        n_plants = sensitivity.check_options(args.morris_r, args.sobol_samples, args.top)
        sensitivity.check_bootstrap(args.num_resamples, args.conf_level)
        runs = sensitivity.Runs(
            backend=args.backend,
            workers=args.workers,
            batch_size=args.batch_size,
            scheduler=args.scheduler,
            tuning=args.tuning,
            engine=args.engine,
            progress=not args.no_progress,
        )
    except InputError as exc:  # the API's argument name -> the option's
        name, sep, rest = str(exc).partition(" must ")
        rest = rest.replace(" or None", "") if name in options else rest
        raise InputError(f"{options.get(name, name)}{sep}{rest}") from None
    if not (args.t_final > 0 and args.t_final < float("inf")):
        raise InputError(f"--t-final must be a positive time in s, got {args.t_final}")
    sample_count(args.t_final, DT)  # a whole number of samples, not too long for memory
    if args.seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {args.seed}")
    if args.workers is not None and args.backend == "inprocess":
        raise InputError(
            f"--workers {args.workers} needs --backend process or dask (the 'inprocess' "
            "backend runs in this process)"
        )
    out = check_output_dir(args.out_dir, what="--out-dir folder")
    if out.is_dir():  # a new folder is made at the end, one level only
        check_output_path(out / "sensitivity.txt", what="--out-dir")
    print(
        f"{n_plants} plant evaluations (design '{args.tuning}', backend {args.backend})",
        file=sys.stderr,
    )
    t0 = time.perf_counter()
    screening, _, _ = sensitivity.morris_screening(
        args.morris_r, case=args.case, t_final=args.t_final, seed=args.seed, runs=runs
    )
    result = screening
    if args.sobol_samples > 0:
        result = sensitivity.sobol_indices(
            screening,
            args.sobol_samples,
            top=args.top,
            case=args.case,
            t_final=args.t_final,
            seed=args.seed,
            runs=runs,
            num_resamples=args.num_resamples,
            conf_level=args.conf_level,
        )
    print(sensitivity.format_report(result))
    print(f"{result.n_evaluations} plants in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    for path in sensitivity.write_report(result, out):
        print(f"wrote {path}")
    return 0


# ---------------------------------------------------------------------------- export-fmu
def _export_fmu(args: argparse.Namespace) -> int:
    check_fmi_version(args.fmi)
    check_output_path(args.out, what="--out FMU file")
    arm = HydraulicArm.default(
        params=None if args.params is None else load_params(args.params),
        cylinder_model=args.cylinder_model,
        valve_model=args.valve_model,
    )
    path = export_fmu(arm, args.out, q0=reference(args.case).q0, fmi_version=args.fmi)
    print(
        f"wrote {path}: FMI 2.0 model exchange, {arm.n_states} states, "
        f"{len(arm.parameter_names)} parameters, at rest at the start of the {args.case} case"
    )
    return 0


# ---------------------------------------------------------------------------- parser
def _add_sweep_arguments(parser: argparse.ArgumentParser, *, with_out: bool = True) -> None:
    parser.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        help="comma-separated controllers (pending ones are skipped)",
    )
    parser.add_argument(
        "--families", default=",".join(FAMILIES), help="comma-separated perturbation families"
    )
    parser.add_argument("--samples", type=int, default=8, help="scenarios per family")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampling and noise")
    parser.add_argument("--case", choices=CASES, default="top", help="case of the families")
    parser.add_argument(
        "--params",
        metavar="FILE.toml",
        default=None,
        help="the nominal plant's hydraulic parameters, a TOML file in the format of the "
        "shipped one (hedgedyn.params.load_params; default: the shipped set); the "
        "controllers are tuned on it and the families perturb it",
    )
    parser.add_argument(
        "--allow-outside-range",
        action="store_true",
        help="accept a --params value outside its declared range, with a warning (by "
        "default it is refused)",
    )
    parser.add_argument(
        "--cylinder-model",
        choices=("load-pressure", "two-chamber"),
        default="load-pressure",
        help="cylinder model of the plant (HydraulicArm.default)",
    )
    parser.add_argument(
        "--valve-model",
        choices=("linear", "orifice"),
        default=None,
        help="valve model of the plant (default: linear for load-pressure, orifice for "
        "two-chamber)",
    )
    parser.add_argument(
        "--t-final", type=float, default=T_FINAL, help="simulated time per run (s)"
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default=DEFAULT_SWEEP_ENGINE,
        help="simulation engine of every run (rk4: compiled, with the sensor models)",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="process",
        help="where the runs execute: this process, a process pool, or Dask",
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: the CPU count)"
    )
    parser.add_argument(
        "--batch-size",
        type=int,
        default=None,
        help="runs per task of the pool or cluster (default: about four batches per worker)",
    )
    parser.add_argument(
        "--scheduler", default=None, help="Dask scheduler address (default: a LocalCluster)"
    )
    if with_out:
        parser.add_argument(
            "--out",
            required=True,
            help="results table, .parquet or .csv (its journal is <out>.parts/)",
        )
    parser.add_argument(
        "--retry-failed", action="store_true", help="run again the runs recorded as failed"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``hedgedyn`` command."""
    parser = argparse.ArgumentParser(
        prog="hedgedyn",
        description="Dynamics and control of a 4-DOF hydraulic hedge-trimming manipulator.",
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"hedgedyn {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser(
        "table1",
        help="reproduce the paper's Table 1 (PID, FPID, ANFIS-PID)",
        formatter_class=_Formatter,
    )
    p.add_argument("--case", choices=CASES, default="top", help="trimming case")
    p.add_argument(
        "--json",
        metavar="PATH",
        help="write the results as JSON ('-': stdout, which then holds only the JSON; the "
        "table goes to stderr)",
    )
    p.add_argument(
        "--timeseries",
        metavar="PATH",
        help="write every run's time series as Parquet (tidy: controller, t, signal, joint, "
        "value, unit)",
    )
    p.add_argument(
        "--figures",
        metavar="DIR",
        help="write Figures 10 and 11 into DIR (files figure10_CASE.FORMAT and "
        "figure11_CASE.FORMAT)",
    )
    p.add_argument(
        "--figure-formats",
        default=",".join(FORMATS),
        metavar="LIST",
        help=f"comma-separated formats of --figures, of {', '.join(FORMATS)}",
    )
    p.add_argument(
        "--animate",
        metavar="DIR",
        help="write an animation of each controller's run into DIR (files "
        "animation_CASE_CONTROLLER.FORMAT: the arm, the reference as a ghost, the errors)",
    )
    p.add_argument(
        "--animate-format",
        choices=ANIMATION_FORMATS,
        default="gif",
        help="format of --animate (mp4 needs ffmpeg on PATH; html: an interactive 3-D view)",
    )
    p.add_argument(
        "--initial",
        choices=("rest", "zero"),
        default="rest",
        help="initial state: at rest on the trajectory's start, or all zero",
    )
    p.add_argument("--t-final", type=float, default=T_FINAL, help="simulated time (s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default=DEFAULT_ENGINE,
        help="simulation engine (hedgedyn.simulate): continuous (IDAS, one call per 1 s "
        "segment), sampled (IDAS between samples), rk4 (the compiled loop)",
    )
    p.add_argument(
        "--anfis-source",
        choices=SOURCES,
        default=paper_anfis.DEFAULT_SOURCE,
        help="training-data source of the ANFIS-PID networks",
    )
    p.add_argument(
        "--anfis-dir",
        metavar="DIR",
        default=None,
        help="ANFIS-PID networks written by 'hedgedyn train-anfis --out DIR' (default: the "
        "shipped ones)",
    )
    p.add_argument(
        "--retrain",
        action="store_true",
        help="retrain the ANFIS-PID networks (minutes) instead of using the shipped ones",
    )
    p.add_argument(
        "--extended",
        action="store_true",
        help="Table 1 with the model-based controllers (FF+PID, NMPC) added, then the "
        "model-error table (hedgedyn.paper.extended)",
    )
    p.add_argument(
        "--nmpc",
        choices=("table", "all", "none"),
        default=None,
        help="with --extended only (refused without it): the NMPC in the extended Table 1 "
        "only (the default, one to two minutes), in the model-error table too (10-20 minutes "
        "more), or not at all",
    )
    p.add_argument(
        "--no-error-check",
        action="store_true",
        help="print the runs at the engine's default tolerances without estimating their "
        "integration error (by default every run is checked by the same run with every "
        "tolerance 100x tighter, and tightened where an MAE or RMSE would carry more than 1 "
        "%% of error)",
    )
    p.set_defaults(func=_table1)

    p = sub.add_parser(
        "calibrate",
        help="fit the paper's unstated PID gains to its PID row, predict its other rows",
        formatter_class=_Formatter,
    )
    p.add_argument(
        "--json",
        metavar="PATH",
        help="write the study as JSON ('-': stdout, which then holds only the JSON; the "
        "report goes to stderr)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="only the reproduction's set-up (start on the trajectory): no family of set-ups, "
        "no optimised ANFIS-PID source, no equivalent-PID diagnostic",
    )
    p.set_defaults(func=_calibrate)

    p = sub.add_parser(
        "sweep",
        help="controllers x perturbations x samples into one table",
        formatter_class=_Formatter,
    )
    _add_sweep_arguments(p)
    p.set_defaults(func=_sweep)

    p = sub.add_parser(
        "robustness",
        help="robustness report: table and box/violin plots",
        formatter_class=_Formatter,
    )
    p.add_argument(
        "--results", default=None, help="an existing sweep table to report (.parquet or .csv)"
    )
    p.add_argument("--out-dir", default="robustness", help="directory of the report")
    p.add_argument("--plot", choices=robustness.PLOT_KINDS, default="box", help="kind of plot")
    _add_sweep_arguments(p, with_out=False)
    p.set_defaults(func=_robustness)

    p = sub.add_parser(
        "sensitivity",
        help="which assumed parameter moves Table 1: Morris screening, then Sobol indices",
        formatter_class=_Formatter,
    )
    p.add_argument("--case", choices=CASES, default="top", help="trimming case")
    p.add_argument("--morris-r", type=int, default=6, help="Morris trajectories")
    p.add_argument(
        "--sobol-samples",
        "--sobol-n",
        dest="sobol_samples",
        type=int,
        default=16,
        help="Saltelli base sample N (power of 2; 0: no Sobol stage); N (top + 2) plants",
    )
    p.add_argument(
        "--top",
        type=int,
        default=3,
        help=f"Sobol factors, by Morris importance (at most {len(sensitivity.FACTORS)})",
    )
    p.add_argument(
        "--tuning",
        choices=sensitivity.TUNINGS,
        default="plant",
        help="controllers re-tuned on each plant (the paper's procedure) or the nominal design",
    )
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default=None,
        help="engine of the runs (default: continuous for --tuning plant, rk4 for nominal)",
    )
    p.add_argument(
        "--num-resamples", type=int, default=100, help="bootstrap resamples of the intervals"
    )
    p.add_argument(
        "--conf-level", type=float, default=0.95, help="confidence level of the intervals"
    )
    p.add_argument("--t-final", type=float, default=T_FINAL, help="simulated time per run (s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampling")
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="process",
        help="where the plants run: this process, a process pool, or Dask",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: the CPU count)"
    )
    p.add_argument(
        "--batch-size",
        type=int,
        default=None,
        help="plants per task (default: about four batches per worker, at most 32)",
    )
    p.add_argument(
        "--scheduler", default=None, help="Dask scheduler address (default: a LocalCluster)"
    )
    p.add_argument("--out-dir", default="sensitivity", help="directory of the report")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_sensitivity)

    d = TrainSettings()
    p = sub.add_parser(
        "train-anfis",
        help="train the ANFIS-PID networks and save them (hedgedyn.paper.anfis)",
        formatter_class=_Formatter,
    )
    p.add_argument("--source", choices=(*SOURCES, "all"), default="all", help="training source")
    p.add_argument(
        "--case", choices=(*CASES, "all"), default="all", help="case(s) of the optimised source"
    )
    p.add_argument(
        "--out",
        default="anfis_networks",
        metavar="DIR",
        help="output folder (use it with 'hedgedyn table1 --anfis-dir DIR')",
    )
    p.add_argument("--epochs", type=int, default=d.epochs, help="hybrid-learning epochs")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of the validation points")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_train_anfis)

    p = sub.add_parser(
        "export-fmu",
        help="write the plant as an FMI 2.0 model-exchange FMU (hedgedyn.fmu)",
        formatter_class=_Formatter,
    )
    p.add_argument("--out", required=True, metavar="PATH", help="the .fmu file to write")
    p.add_argument(
        "--cylinder-model",
        choices=("load-pressure", "two-chamber"),
        default="load-pressure",
        help="actuator model (HydraulicArm.default)",
    )
    p.add_argument(
        "--valve-model",
        choices=("linear", "orifice"),
        default=None,
        help="valve model (default: linear for load-pressure, orifice for two-chamber)",
    )
    p.add_argument(
        "--params", metavar="FILE", default=None, help="hydraulic parameters, a TOML file"
    )
    p.add_argument("--fmi", default="2", metavar="VERSION", help="FMI version (2 only)")
    p.add_argument(
        "--case",
        choices=CASES,
        default="top",
        help="start at rest at the start of this case's trajectory (top: Eq. 6, side: Eq. 7)",
    )
    p.set_defaults(func=_export_fmu)
    return parser


class _Terminated(KeyboardInterrupt):
    """SIGTERM (a batch system's kill), handled as Ctrl-C: the same clean-up and report."""


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into :class:`_Terminated` while a command runs (main thread only)."""

    def handler(signum: int, frame: Any) -> None:
        raise _Terminated

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


_KEPT = {
    "table1": "nothing was written (the outputs are written at the end)",
    "train-anfis": "the network sets reported as written are complete; the others are not",
    "robustness": "",
    "sweep": "",
}


def _terminated(exc: BaseException | None) -> bool:
    """Whether ``exc`` is SIGTERM's interrupt, or one raised in its place (a sweep's)."""
    seen = 0
    while exc is not None and seen < 8:
        if isinstance(exc, _Terminated):
            return True
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return False


def _interrupted(command: str, exc: KeyboardInterrupt) -> int:
    terminated = _terminated(exc)
    what = "terminated" if terminated else "interrupted"
    if isinstance(exc, SweepInterrupted):
        line = exc.message.replace("sweep interrupted", what, 1)
        line = line.replace("run the same sweep again", "run the same command again")
    else:
        kept = _KEPT.get(command) or "nothing was kept"
        line = f"{what}; {kept}; run the same command again to start over"
    print(f"hedgedyn {command}: {line}", file=sys.stderr)
    return 128 + (signal.SIGTERM if terminated else signal.SIGINT)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``hedgedyn`` command and return its exit status.

    0 on success; 1 when a Table 1 controller's run failed; 2 on a hedgedyn error (one line
    on stderr); 130 on Ctrl-C and 143 on SIGTERM, after one line on stderr saying what was
    kept (a sweep: how many runs its journal holds) and how to resume.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        # One BLAS thread: on the 2-core machines this runs on, threaded BLAS on the small
        # least-squares problems of ANFIS training and tuning was measured ~40x slower, and
        # bit-for-bit reproducibility of training depends on the thread count.
        # interruptible(): a Ctrl-C that native code (CasADi, IDAS) turned into an error or a
        # failed run, anywhere in the command, is the interrupt -- never a result
        with _sigterm_as_interrupt(), interruptible(), threadpool_limits(limits=1):
            return int(args.func(args))
    except HedgedynError as exc:
        print(f"hedgedyn: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        return _interrupted(args.command, exc)


def run() -> NoReturn:
    """The ``hedgedyn`` command: :func:`main` with ``sys.argv``, then exit with its status.

    A Ctrl-C before :func:`main` reports (while the parser is built, or a second one while the
    first is reported) exits with 130 after one line. Once the command has finished, SIGINT
    and SIGTERM are ignored: the interpreter's shutdown restores the default handlers, and a
    signal then would kill the process with 130 after its outputs were written and reported.
    An interrupted command exits at once after its report, without the interpreter's
    teardown.
    """
    try:
        code = main()
    except KeyboardInterrupt:  # before main's own handling (building the parser)
        print(STARTING_INTERRUPTED, file=sys.stderr)
        code = 128 + signal.SIGINT
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    if code in (128 + signal.SIGINT, 128 + signal.SIGTERM):
        # stop now: the interpreter's teardown (garbage-collecting CasADi's Functions and the
        # compiled loops' caches) took 0.9-1.7 s after a sensitivity study's report. The exit
        # handlers still run (multiprocessing releases the pool's semaphores, temporary
        # folders go); every output is written atomically, the workers are stopped already.
        with contextlib.suppress(Exception):
            atexit._run_exitfuncs()
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()
