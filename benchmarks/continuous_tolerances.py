"""How the ``"continuous"`` engine's tolerance on the accelerations moves its answer and its cost.

For every Table 1 controller and case, the continuous engine at its default options
(:data:`hedgedyn.simulation.continuous.DEFAULT_OPTIONS`, ``atol_acceleration`` 1e-3 rad/s^2)
and at :class:`~hedgedyn.plant.IdasOptions`'s plain defaults (1e-5 rad/s^2), each against the
same continuous loop at rtol 1e-10 (its own integration error), and the tight continuous loop
against the tight sampled loop (what the loops themselves differ by: no 1 ms hold, exact error
rate). Reported: IDAS steps, error-test failures, the median wall time of ``--repeats`` warm
runs and the largest relative difference of the four joints' MAE and RMSE.

Run (one BLAS thread; best on an otherwise idle machine)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/continuous_tolerances.py
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/: its sibling modules

from engines import TIGHT  # the reference tolerances of benchmarks/engines.py

import hedgedyn as hd
from hedgedyn.plant import IdasOptions
from hedgedyn.simulation.continuous import DEFAULT_OPTIONS

VARIANTS = (("default (1e-3 rad/s^2)", DEFAULT_OPTIONS), ("IdasOptions() (1e-5)", IdasOptions()))


def _rel(a, b) -> float:
    ma, mb = a.metrics(), b.metrics()
    return float(max(np.max(np.abs(ma.mae / mb.mae - 1)), np.max(np.abs(ma.rmse / mb.rmse - 1))))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per row")
    parser.add_argument("--cases", default="top,side", help="comma-separated cases")
    args = parser.parse_args(argv)
    arm = hd.HydraulicArm.default()
    print("case controller options                steps  etf    wall ms  vs tight continuous")
    for case in args.cases.split(","):
        ref, x0 = hd.paper.reference(case), hd.paper.initial_state(case, arm)
        tuned = hd.paper.base_gains(case, arm)
        for name in hd.paper.CONTROLLERS:
            ctrl = hd.paper.controller(name, arm, case=case, tuned=tuned)
            tight = hd.simulate(arm, ctrl, ref, x0=x0, options=TIGHT)
            sampled = hd.simulate(arm, ctrl, ref, x0=x0, engine="sampled", options=TIGHT)
            for label, opts in VARIANTS:
                res = hd.simulate(arm, ctrl, ref, x0=x0, options=opts)  # warm
                times = []
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    res = hd.simulate(arm, ctrl, ref, x0=x0, options=opts)
                    times.append(time.perf_counter() - t0)
                st = res.stats
                print(
                    f"{case:4s} {name:10s} {label:22s} {st['nsteps']:6d} {st['netfails']:4d} "
                    f"{1e3 * statistics.median(times):9.1f}  {_rel(res, tight):.1e}"
                )
            d = _rel(tight, sampled)
            print(f"{case:4s} {name:10s} tight continuous vs tight sampled: {d:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
