"""What the integration-error check of the tables costs, and what it reports (issue 20).

In one process, alternating: :func:`hedgedyn.paper.run_table1` unchecked (``accuracy=None``,
the runs at the engine's defaults) and checked (the default: every run and its check run at
tolerances 100x tighter, :func:`hedgedyn.simulation.accuracy.resolve`), ``--repeats`` times
each; then FF+PID against the PID on the default engine, with the bounds the extended table
prints. Ratios only: the machine is shared.

Run::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/accuracy.py [--case top]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import hedgedyn as hd
from hedgedyn.paper.extended import run_extended


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=hd.paper.CASES, default="top")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    hd.paper.run_table1(args.case, t_final=0.1)  # warm-up: compile and load the loops
    times: dict[str, list[float]] = {"unchecked": [], "checked": []}
    for _ in range(args.repeats):
        for label, acc in (("unchecked", None), ("checked", 0.01)):
            t0 = time.perf_counter()
            result = hd.paper.run_table1(args.case, accuracy=acc)
            times[label].append(time.perf_counter() - t0)
            if result.failed:
                raise RuntimeError(f"failed runs: {result.failed}; no time reported")
    for label, ts in times.items():
        print(f"run_table1 {label:>9}: " + ", ".join(f"{t:.2f}" for t in ts) + " s")
    ratio = min(times["checked"]) / min(times["unchecked"])
    print(f"checked / unchecked (fastest of each): {ratio:.2f}")
    table = run_extended(args.case, ["PID", "FF+PID"], engine="continuous")
    pid, ff = table.runs["PID"], table.runs["FF+PID"]
    bound = ff.metrics().mae + ff.metric_error.mae
    print(f"FF+PID MAE bound (rad, {ff.metric_error.setting}): {np.array2string(bound)}")
    print(f"PID MAE / FF+PID bound: {np.array2string(pid.metrics().mae / bound, precision=3)}")
    ok = bool(np.all(bound <= pid.metrics().mae / 100))
    print(f"FF+PID <= PID / 100 on every joint: {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
