"""The 10 s matrix: every engine x plant model x controller form, top case, with budgets.

The cells of ``tests/test_simulation_matrix.py`` (engines "continuous", "sampled", "rk4";
load-pressure with the linear and the orifice valve, two-chamber with the orifice valve; PID,
FPID, ANFIS-PID, FF+PID, and the PD + gravity law of ``docs/tutorials/custom_controller.rst``)
run over the paper's 10 s top case, with the engines' default options (generated C where a
compiler is present); FF+PID on the two-chamber model is listed as the library refuses it.
Each cell prints whether it succeeded (or why it was refused or failed), the MAE per joint
(rad), the integrator's steps (IDAS's, or RK4's on ``rk4``) and the wall time of the run (s;
the first run of a cell, so it includes building and, the first time on a machine, compiling
its loop: run twice for warm times). Every run has a wall-clock budget (``--max-wall-time``),
so no cell can hang the matrix.

Run (one BLAS thread; best on an otherwise idle machine)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/matrix.py [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))  # the matrix's cells

from test_simulation_matrix import (  # the cells and controllers of the test matrix
    CONTROLLERS,
    ENGINES,
    REF,
    _arm,
    _cells,
    _controller,
)

import hedgedyn as hd

HEADER = (
    f"{'engine':10s} {'plant':24s} {'controller':10s} {'result':8s} "
    f"{'MAE 1':>9s} {'MAE 2':>9s} {'MAE 3':>9s} {'MAE 4':>9s} {'steps':>8s} {'wall s':>7s}"
)


def run_cell(
    engine: str, cylinder: str, valve: str, name: str, t_final: float, max_wall_time: float
) -> dict:
    """One cell: its outcome, MAE per joint (rad), steps and wall time (s)."""
    row: dict = {"engine": engine, "cylinder": cylinder, "valve": valve, "controller": name}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", hd.errors.HedgedynWarning)  # ANFIS nets: nominal
            arm = _arm(cylinder, valve)
            ctrl = _controller(cylinder, valve, name)
        res = hd.simulate(
            arm,
            ctrl,
            REF,
            t_final=t_final,
            x0=hd.paper.initial_state("top", arm),
            engine=engine,
            max_wall_time=max_wall_time,
            raise_on_failure=False,
        )
    except hd.HedgedynError as exc:
        row.update(result="refused", message=f"{type(exc).__name__}: {exc}", mae=None)
        row.update(steps=None, wall_s=time.perf_counter() - t0)
        return row
    row["wall_s"] = time.perf_counter() - t0
    steps = res.stats.get("nsteps", res.stats.get("rk4_steps"))
    row["steps"] = None if steps is None else int(steps)
    if res.success:
        row.update(result="success", message="", mae=res.metrics().mae.tolist())
    else:
        row.update(result="failed", message=res.message, mae=None)
    return row


def _line(row: dict) -> str:
    plant = f"{row['cylinder']}/{row['valve']}"
    mae = row["mae"] or [np.nan] * 4
    steps = "" if row["steps"] is None else f"{row['steps']:,}"
    text = (
        f"{row['engine']:10s} {plant:24s} {row['controller']:10s} {row['result']:8s} "
        + " ".join(f"{v:9.3e}" for v in mae)
        + f" {steps:>8s} {row['wall_s']:7.2f}"
    )
    return text + (f"\n    {row['message']}" if row["message"] else "")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-final", type=float, default=10.0, help="simulated time (s)")
    parser.add_argument(
        "--max-wall-time", type=float, default=600.0, help="wall-clock budget of a run (s)"
    )
    parser.add_argument("--engines", default=",".join(ENGINES), help="comma-separated")
    parser.add_argument("--controllers", default=",".join(CONTROLLERS), help="comma-separated")
    parser.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    args = parser.parse_args(argv)
    engines = args.engines.split(",")
    names = args.controllers.split(",")
    for given, known, what in ((engines, ENGINES, "engine"), (names, CONTROLLERS, "controller")):
        bad = sorted(set(given) - set(known))
        if bad:
            parser.error(f"unknown {what}(s) {bad}; expected some of {list(known)}")
    print(HEADER)
    rows = []
    # the test matrix's cells, and FF+PID on the two-chamber model, which the library refuses
    cells = [tuple(p.values) for p in _cells()]
    cells += [(e, "two-chamber", "orifice", "FF+PID") for e in ENGINES]
    for engine, cylinder, valve, name in cells:
        if engine in engines and name in names:
            row = run_cell(engine, cylinder, valve, name, args.t_final, args.max_wall_time)
            rows.append(row)
            print(_line(row), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"t_final": args.t_final, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
