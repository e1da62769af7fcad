"""Sweep throughput of the three backends of hedgedyn.studies.sweep, and their overhead per run;
batched throughput on 2 cores against 1 (hedgedyn.studies.batch).

    python benchmarks/sweep_bench.py [--t-final 0.5] [--samples 3] [--workers 2]
    python benchmarks/sweep_bench.py --scaling [--rows 240] [--scaling-t-final 10]

A short horizon (0.5 s of simulated time per run by default, not the paper's 10 s) keeps the
whole benchmark to a few minutes on 2 cores; the per-run simulation cost scales about linearly
with the horizon while the backends' overheads do not, so the overhead figures are the point.

Measured, per backend (``inprocess``, ``process`` pool, Dask ``LocalCluster``; ``--workers``
processes, 1 thread each):

* wall time of the whole sweep from a cold start (pool or cluster start-up, worker imports,
  tuning and JIT compilation in each worker included) and its throughput in runs per minute;
* the overhead per run: ``(wall * workers - sum of warm run times) / n_runs``, where the warm
  run times are measured in this process on a second pass, every cache filled (so the
  overhead holds start-up, worker imports, tuning, task dispatch, serialisation and idle
  workers at the end);
* the dispatch cost alone: a sweep of the same size with a runner that does nothing.

The tables of the three backends are checked to be identical before any time is reported.
Nothing here is asserted about speed (timings vary with the machine's load).

``--scaling`` measures instead the batched throughput of :func:`hedgedyn.studies.batch.run_batch`
on 1 worker and on ``--workers`` workers, one after the other in the same run (so the ratio
holds the machine's load of that moment): ``--rows`` sweep runs of ``--scaling-t-final`` s
(PID and FPID under step disturbances on the nominal arm, the ``"rk4"`` engine, whose loops
are compiled once and loaded by every worker from the disk cache). Reported per pool size:
the wall time including the pool's start (imports, tuning, loading the loops in each worker)
and the *steady* throughput, rows per second from the moment every worker has returned its
first batch to the end. The issue's target is a steady ratio >= 1.7 on 2 cores. The rows of
both pools are checked to be identical before any time is reported.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from hedgedyn.studies import batch, sweep  # noqa: E402


def null_runner(spec: sweep.RunSpec) -> dict:
    """A runner that simulates nothing: measures the backends' dispatch cost."""
    return {"run_id": spec.run_id, **spec.inputs(), "success": True, "error": ""}


def pid_and_row(spec: sweep.RunSpec) -> tuple[int, float, dict]:
    """The worker's process id (to find each worker's first batch), its CPU time after the
    run, and the run's row."""
    row = sweep.run_one(spec)
    return os.getpid(), time.process_time(), row


def _scaling_pass(specs, workers, batch_size):
    """Batched rows on a pool of ``workers``: (wall, steady rows/s, cores the workers got
    in the steady window, rows in row order)."""
    t0 = time.perf_counter()
    first: dict[int, float] = {}
    cpu_first: dict[int, float] = {}
    cpu_last: dict[int, float] = {}
    done: list[tuple[float, int]] = []  # (time, rows) per finished batch after the first
    rows: list = [None] * len(specs)
    finished_batch: dict[int, int] = {}
    for i, (pid, cpu, row) in batch.iter_batches(
        pid_and_row, specs, backend="process", workers=workers, batch_size=batch_size
    ):
        rows[i] = row
        cpu_last[pid] = max(cpu_last.get(pid, 0.0), cpu)
        now = time.perf_counter() - t0
        start = i - i % batch_size
        finished_batch[start] = finished_batch.get(start, 0) + 1
        if finished_batch[start] == min(batch_size, len(specs) - start):  # batch complete
            if pid not in first:
                first[pid] = now
                cpu_first[pid] = cpu_last[pid]
            else:
                done.append((now, finished_batch[start]))
    wall = time.perf_counter() - t0
    if len(first) < workers:
        raise SystemExit(f"only {len(first)} of {workers} workers got a batch: use more --rows")
    t_warm = max(first.values())
    steady = [n for t, n in done if t > t_warm]
    rate = sum(steady) / (wall - t_warm) if wall > t_warm and steady else float("nan")
    # CPU the workers spent after their first batch, over the steady window: how many cores
    # the machine gave them (other jobs on a shared machine take the rest)
    cores = sum(cpu_last[p] - cpu_first[p] for p in first) / max(wall - t_warm, 1e-9)
    return wall, rate, cores, rows


def scaling(args: argparse.Namespace) -> None:
    n_scen = max(1, args.rows // 2)
    specs = sweep.plan_sweep(
        ["PID", "FPID"], ["step"], n_scen, seed=0, t_final=args.scaling_t_final
    )
    bs = args.batch_size or batch.default_batch_size(len(specs), args.workers)
    print(
        f"{len(specs)} runs of {args.scaling_t_final:g} s (PID, FPID; step disturbances, "
        f"nominal arm, rk4), batches of {bs}; cpu_count {os.cpu_count()}"
    )
    results = {}
    for w in (1, args.workers):
        wall, rate, cores, rows = _scaling_pass(specs, w, bs)
        bad = [r["error"] for r in rows if not r["success"]]
        if bad:
            raise SystemExit(f"{len(bad)} runs failed, e.g. {bad[0]}")
        results[w] = (wall, rate, cores, rows)
    if results[1][3] != results[args.workers][3]:
        raise SystemExit("the rows of the two pools differ")
    print("rows identical on both pools: yes\n")
    print(
        f"{'workers':>7} {'wall s':>8} {'runs/s (wall)':>14} {'steady runs/s':>14} "
        f"{'cores used':>11} {'runs/core-s':>12}"
    )
    for w, (wall, rate, cores, _) in results.items():
        print(
            f"{w:>7} {wall:8.1f} {len(specs) / wall:14.2f} {rate:14.2f} {cores:11.2f} "
            f"{rate / cores:12.2f}"
        )
    (w1, r1, c1, _), (wn, rn, cn, _) = results[1], results[args.workers]
    print(
        f"\nratio {args.workers} workers / 1: steady {rn / r1:.2f}x, wall {w1 / wn:.2f}x "
        "(target: steady >= 1.7x on 2 cores); the workers got "
        f"{c1:.2f} and {cn:.2f} cores (load {os.getloadavg()[0]:.1f}): per core-second "
        f"{(rn / cn) / (r1 / c1):.2f}x"
    )


def _time_sweep(specs, backend, workers, runner=sweep.run_one):
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        table = sweep.run_sweep(
            specs,
            Path(d) / "runs.parquet",
            backend=backend,
            workers=workers,
            progress=False,
            runner=runner,
        )
        return time.perf_counter() - t0, table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=0.5, help="simulated s per run")
    ap.add_argument("--samples", type=int, default=3, help="samples per family")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scaling", action="store_true", help="batched throughput, N vs 1 worker")
    ap.add_argument("--rows", type=int, default=240, help="runs of the --scaling measurement")
    ap.add_argument("--scaling-t-final", type=float, default=10.0, help="s per --scaling run")
    ap.add_argument("--batch-size", type=int, default=None, help="rows per batch (--scaling)")
    args = ap.parse_args()
    if args.scaling:
        scaling(args)
        return

    specs = sweep.plan_sweep(
        ["PID", "FPID"],
        ["nominal", "step", "sensor", "parameters"],
        args.samples,
        seed=0,
        t_final=args.t_final,
    )
    n = len(specs)
    print(f"{n} runs of {args.t_final:g} s (PID, FPID; nominal, step, sensor, parameters)")

    # Warm per-run cost: a second pass over the runs, so that every cache is filled (nominal
    # arm, tuning, controllers, and the compiled code of every arm, which hedgedyn caches on
    # disk by source hash); the perturbed arms are still built per run, as in a real sweep.
    for s in specs:
        sweep.run_one(s)
    warm = []
    for s in specs:
        t0 = time.perf_counter()
        row = sweep.run_one(s)
        warm.append(time.perf_counter() - t0)
        if not row["success"]:
            raise SystemExit(f"run {s.run_id} failed: {row['error']}")
    busy = sum(warm)
    print(f"warm in-process cost: {busy:.1f} s in all, {busy / n:.3f} s per run on average")

    results = {}
    for backend in sweep.BACKENDS:
        workers = 1 if backend == "inprocess" else args.workers
        wall, table = _time_sweep(specs, backend, workers)
        null_wall, _ = _time_sweep(specs, backend, workers, runner=null_runner)
        results[backend] = (workers, wall, null_wall, table)

    ref = results["inprocess"][3]
    for backend, (_, _, _, table) in results.items():
        if not table.equals(ref):
            raise SystemExit(f"the {backend} table differs from the in-process one")
    print("tables identical across backends: yes\n")

    print(
        f"{'backend':>10} {'workers':>7} {'wall s':>8} {'runs/min':>9} "
        f"{'overhead s/run':>15} {'null sweep s':>13} {'dispatch ms/run':>16}"
    )
    for backend, (workers, wall, null_wall, _) in results.items():
        overhead = (wall * workers - busy) / n
        print(
            f"{backend:>10} {workers:>7} {wall:8.1f} {60 * n / wall:9.1f} {overhead:15.3f} "
            f"{null_wall:13.2f} {1e3 * null_wall / n:16.1f}"
        )


if __name__ == "__main__":
    main()
