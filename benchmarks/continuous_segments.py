"""What the ``"continuous"`` engine's segments cost against one IDAS call over the run.

The engine integrates a run in segments of
:data:`hedgedyn.simulation.budget.SEGMENT_TIME` (1 s) of simulated time so that budgets and
Ctrl-C are checked between them; each boundary restarts IDAS (order 1, a small first step).
For every Table 1 controller and case: IDAS steps and the median wall time of ``--repeats``
warm 10 s runs in 1 s segments and in one call (the segment set to the whole run), measured
interleaved in the same process, their ratios, and the largest relative difference of the four
joints' MAE and RMSE between the two.

Run (one BLAS thread; best on an otherwise idle machine)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/continuous_segments.py
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

import hedgedyn as hd
from hedgedyn.simulation import continuous


def _rel(a, b) -> float:
    ma, mb = a.metrics(), b.metrics()
    return float(max(np.max(np.abs(ma.mae / mb.mae - 1)), np.max(np.abs(ma.rmse / mb.rmse - 1))))


def _run(segment: float, *args, **kwargs):
    continuous.SEGMENT_TIME = segment
    t0 = time.perf_counter()
    res = hd.simulate(*args, **kwargs)
    return res, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per variant")
    parser.add_argument("--cases", default="top,side", help="comma-separated cases")
    parser.add_argument("--t-final", type=float, default=10.0, help="simulated time (s)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    default = continuous.SEGMENT_TIME
    arm = hd.HydraulicArm.default()
    print("case controller  steps seg/one        wall ms seg/one       ratios   MAE/RMSE diff")
    try:
        for case in args.cases.split(","):
            ref, x0 = hd.paper.reference(case), hd.paper.initial_state(case, arm)
            tuned = hd.paper.base_gains(case, arm)
            for name in hd.paper.CONTROLLERS:
                ctrl = hd.paper.controller(name, arm, case=case, tuned=tuned)
                kw = {"t_final": args.t_final, "x0": x0}
                variants = {"seg": default, "one": 10 * args.t_final}
                runs = {k: _run(v, arm, ctrl, ref, **kw)[0] for k, v in variants.items()}
                times: dict[str, list[float]] = {k: [] for k in variants}
                for _ in range(args.repeats):  # interleaved: the same load on both
                    for k, v in variants.items():
                        times[k].append(_run(v, arm, ctrl, ref, **kw)[1])
                steps = {k: r.stats["nsteps"] for k, r in runs.items()}
                wall = {k: 1e3 * statistics.median(v) for k, v in times.items()}
                print(
                    f"{case:4s} {name:10s} {steps['seg']:6d} {steps['one']:6d}  "
                    f"{wall['seg']:8.1f} {wall['one']:8.1f}   "
                    f"{steps['seg'] / steps['one']:5.2f} {wall['seg'] / wall['one']:5.2f}   "
                    f"{_rel(runs['seg'], runs['one']):.1e}",
                    flush=True,
                )
    finally:
        continuous.SEGMENT_TIME = default
    return 0


if __name__ == "__main__":
    sys.exit(main())
