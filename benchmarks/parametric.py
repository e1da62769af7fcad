"""A perturbed plant against the nominal one: what does the first run of a new plant cost?

Every numeric parameter of the plant is an input of its compiled loop
(:class:`hedgedyn.plant.PlantStructure`), so a plant of the same structure with other values
should cost what a warm run of the nominal plant costs. Measured in one process, one after the
other, per engine (10 s, top case, the paper's PID with its tuned gains, default options):

``warm nominal``
    a fresh controller (``hd.paper.controller("PID", arm, tuned=...)``) on the nominal arm,
    after one warm-up run of that engine;
``new plant``
    ``arm.with_parameters(draw)`` with a draw of every ranged hydraulic parameter and the link
    masses from their declared ranges (a new plant each repeat), its equilibrium, a fresh
    controller, and the run; ``build`` is the plant and its initial state alone;
``warm same plant``
    a second run of that perturbed plant (fresh controller): what the plant's own dynamics
    cost once nothing is new. On ``"rk4"`` a stiffer draw takes more RK4 substeps per sample
    (:func:`hedgedyn.simulation.rk4.stable_substeps`, reported per draw); the count is an input
    of the compiled loop, so that is arithmetic, not a compile.

Each run's result is checked (success, MAE finite, and for the new plant different from the
nominal's) before its time is reported. Times are medians of ``--repeats``.

``--sweep`` measures instead what a study sees: the in-process sweep rate (10 s runs per
minute, :func:`hedgedyn.studies.sweep.run_one`, the PID, the ``"rk4"`` engine of the sweeps)
over the ``parameters`` family (a new plant per run) against the same number of runs over the
``step`` family (the nominal plant, a step disturbance), the two interleaved ``--repeats``
times after one warm-up run of each; every row must succeed.

Run: ``OMP_NUM_THREADS=1 python benchmarks/parametric.py [--repeats 5] [--json out.json]`` or
``OMP_NUM_THREADS=1 python benchmarks/parametric.py --sweep [--samples 30] [--repeats 2]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import numpy as np

import hedgedyn as hd

ENGINES = ("continuous", "rk4", "sampled")


def draw_changes(arm: Any, rng: np.random.Generator) -> dict[str, float]:
    """A random plant: every hydraulic parameter with a range, uniform in it (Coulomb
    friction capped at the static level), and the link masses within +-20 %."""
    hp = arm.params
    changes = {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in hp.ranges.items() if hi > lo}
    for j in range(1, arm.n_joints + 1):
        c, s = f"joint{j}.friction.coulomb", f"joint{j}.friction.static"
        changes[c] = min(changes.get(c, hp.value(c)), changes.get(s, hp.value(s)))
    values = arm.parameter_values()
    for j in range(1, arm.n_joints + 1):
        name = f"link{j}.mass"
        changes[name] = values[name] * float(rng.uniform(0.8, 1.2))
    return changes


def run(engine: str, repeats: int, t_final: float, seed: int = 0) -> dict[str, Any]:
    """Time the warm nominal run and the first run of new plants on ``engine``."""
    arm = hd.HydraulicArm.default()
    tuned = hd.paper.base_gains("top", arm)
    ref = hd.paper.reference("top")
    x0 = hd.paper.initial_state("top", arm)

    def one(plant: Any, start: Any) -> Any:
        ctrl = hd.paper.controller("PID", plant, tuned=tuned)
        res = hd.simulate(plant, ctrl, ref, t_final=t_final, x0=start, engine=engine)
        if not (res.success and np.all(np.isfinite(res.metrics().mae))):
            raise RuntimeError(f"{engine}: run failed: {res.message}")
        return res

    nominal = one(arm, x0)  # warm-up: builds (and on first use compiles) the loop
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        one(arm, x0)
        warm.append(time.perf_counter() - t0)
    rng = np.random.default_rng(seed)
    first, build, again, counts = [], [], [], []
    for _ in range(repeats):
        changes = draw_changes(arm, rng)
        t0 = time.perf_counter()
        plant = arm.with_parameters(changes)
        start = hd.paper.initial_state("top", plant)
        t1 = time.perf_counter()
        res = one(plant, start)
        t2 = time.perf_counter()
        one(plant, start)
        again.append(time.perf_counter() - t2)
        counts.append(res.stats.get("substeps"))
        if plant.structure is not arm.structure:
            raise RuntimeError("the perturbed plant has another structure")
        if np.allclose(res.metrics().mae, nominal.metrics().mae, rtol=1e-6):
            raise RuntimeError("the perturbed plant tracked exactly as the nominal one")
        build.append(t1 - t0)
        first.append(t2 - t0)
    w, f, b, a = (statistics.median(v) for v in (warm, first, build, again))
    ratios_same = [fi / ai for fi, ai in zip(first, again, strict=True)]
    return {
        "engine": engine,
        "warm_nominal_s": w,
        "new_plant_s": f,
        "new_plant_build_s": b,
        "ratio_new_over_warm": f / w,
        "ratio_run_only": (f - b) / w,
        "warm_same_plant_s": a,
        "ratio_new_over_warm_same": statistics.median(ratios_same),
        "substeps_per_draw": counts,
    }


def sweep_rates(samples: int, repeats: int, t_final: float = 10.0) -> list[dict[str, Any]]:
    """Runs per minute of the ``parameters`` and ``step`` families, interleaved."""
    from hedgedyn.studies import sweep

    plans = {
        fam: sweep.plan_sweep(["PID"], [fam], samples, t_final=t_final, engine="rk4")
        for fam in ("parameters", "step")
    }
    for plan in plans.values():  # warm-up: tuning, the compiled loop, the rows' functions
        sweep.run_one(plan[0])
    out = []
    for rep in range(repeats):
        rates = {}
        for fam, plan in plans.items():
            t0 = time.perf_counter()
            rows = [sweep.run_one(spec) for spec in plan]
            wall = time.perf_counter() - t0
            bad = [r["error"] for r in rows if not r["success"]]
            if bad:
                raise RuntimeError(f"{fam}: {len(bad)} runs failed, e.g. {bad[0]}")
            rates[fam] = len(rows) * 60.0 / wall
        out.append(
            {
                "repeat": rep,
                "parameters_per_min": rates["parameters"],
                "step_per_min": rates["step"],
                "ratio": rates["parameters"] / rates["step"],
            }
        )
    return out


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--t-final", type=float, default=10.0)
    parser.add_argument("--engines", nargs="+", default=list(ENGINES), choices=ENGINES)
    parser.add_argument("--json", default=None)
    parser.add_argument("--sweep", action="store_true", help="sweep rates of two families")
    parser.add_argument("--samples", type=int, default=30, help="runs per family (--sweep)")
    args = parser.parse_args(argv)
    if args.sweep:
        rows = sweep_rates(args.samples, args.repeats, args.t_final)
        print(f"{'repeat':<7} {'parameters/min':>15} {'step/min':>9} {'ratio':>6}")
        for r in rows:
            print(
                f"{r['repeat']:<7} {r['parameters_per_min']:>15.0f} {r['step_per_min']:>9.0f} "
                f"{r['ratio']:>6.2f}"
            )
        if args.json:
            with open(args.json, "w", encoding="utf-8") as fh:
                json.dump(rows, fh, indent=2)
        return rows
    rows = [run(e, args.repeats, args.t_final) for e in args.engines]
    print(
        f"{'engine':<11} {'warm nominal':>13} {'new plant':>10} {'(build)':>8} {'ratio':>6} "
        f"{'warm same plant':>16} {'ratio':>6}  substeps"
    )
    for r in rows:
        print(
            f"{r['engine']:<11} {r['warm_nominal_s']:>12.3f}s {r['new_plant_s']:>9.3f}s "
            f"{r['new_plant_build_s']:>7.3f}s {r['ratio_new_over_warm']:>6.2f} "
            f"{r['warm_same_plant_s']:>15.3f}s {r['ratio_new_over_warm_same']:>6.2f}  "
            f"{r['substeps_per_draw']}"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)
    return rows


if __name__ == "__main__":
    main()
