"""Tests of benchmarks/harness.py (the performance suite): its baselines and its reporting.

The harness is a script module of ``benchmarks/`` (not part of hedgedyn), imported here with
that folder on ``sys.path``. No timing assertions (speed is what the suite reports, not what
the tests check). Oracles: the ``"sampled"`` closed loop (IDAS) for the SciPy baseline,
SciPy's DOP853 at tight tolerance for the rigid-arm runs, and hand-made rows for the report.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hedgedyn as hd
from hedgedyn.simulation import continuous

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
if str(BENCHMARKS) not in sys.path:
    sys.path.insert(0, str(BENCHMARKS))

import continuous_segments  # noqa: E402
import harness as bench  # noqa: E402 (benchmarks/ is on sys.path from here)
import matrix  # noqa: E402


def test_scipy_baseline_matches_the_idas_loop(arm, tuned) -> None:
    ctrl = hd.paper.controller("PID", arm, tuned=tuned)
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    t, xs, nsteps, nfev = bench.scipy_loop(arm, ctrl, ref, x0, 0.05, 1e-3)
    oracle = hd.simulate(arm, ctrl, ref, t_final=0.05, x0=x0, engine="sampled")
    np.testing.assert_allclose(t, oracle.t)
    # both integrate the same equations at rtol 1e-6: agree within a few tolerances
    assert np.max(np.abs(xs[:, :4] - oracle.q)) < 1e-6
    assert nsteps >= 50 and nfev >= nsteps


def test_rigid_runs_match_a_tight_dop853(arm) -> None:
    ref, kp, kd = bench.rigid_problem(arm)
    assert np.all(kp > 0) and np.all(kd > 0)
    T = 0.2
    ours = bench.rigid_compiled(arm, ref, kp, kd, T, 1e-3)()
    py_run, f = bench.rigid_python_rk4(arm, ref, kp, kd, T, 1e-3)
    t = np.arange(ours.shape[0]) * 1e-3
    sol = solve_ivp(f, (0, T), ours[0], method="DOP853", rtol=1e-11, atol=1e-12, t_eval=t)
    assert np.max(np.abs(ours[:, :4] - sol.y[:4].T)) < 1e-8  # RK4 at 1 ms, O(h^4)
    np.testing.assert_allclose(py_run(), ours, rtol=0, atol=1e-10)  # same method, Pinocchio
    assert np.ptp(ours[:, :4], axis=0).max() > 1e-4  # the arm moved


def _row(engine: str, wall: float, **kw) -> bench.Row:
    return bench.Row(
        "closed loop", kw.pop("case", "PID"), engine, [wall * 0.9, wall, wall * 1.1], **kw
    )


def test_report_and_targets() -> None:
    rows = [
        _row("compiled + RK4 (C, JIT)", 0.1, simulated_s=10.0, counters={"rhs_evals": 80000}),
        _row("compiled + RK4 (CasADi VM)", 0.3, simulated_s=10.0),
        _row("compiled + RK4 (C, JIT)", 0.25, case="FPID", simulated_s=10.0),
        bench.Row("rigid PD", "rigid arm", "roboticstoolbox fdyn", [2.0], 0.1, 10.0),
        bench.Row("rigid PD", "rigid arm", "hedgedyn compiled RK4", [0.01], 10.0),
    ]
    r = rows[3].as_dict()
    assert r["wall_s_median"] == pytest.approx(200.0) and r["sim_s_per_wall_s"] == 0.05
    extra = {
        "floor": {
            "rates_eval_us": 0.4,
            "fis_eval_us_c": 1.0,
            "fis_eval_us_vm_vector_form": 9.0,
            "PID": {
                "rhs_evals": 80000,
                "fis_evals": 0,
                "floor_s": 0.032,
                "wall_s": 0.1,
                "wall_over_floor": 3.1,
            },
        }
    }
    t = bench.targets(rows, extra)
    assert t[0].endswith("**not met**") and "FPID 250.0 ms" in t[0]  # the slowest decides
    assert "800x" in t[1] and t[1].endswith("**met**")  # 200 s / 0.25 s
    assert "3.1x" in t[2]
    md = bench.markdown(
        rows,
        extra,
        {
            "cpu": "x",
            "nproc": 2,
            "load_average_at_start": None,
            "python": "3",
            "casadi": "3",
            "pinocchio": "4",
            "numpy": "2",
        },
    )
    assert md.count("\n| closed loop |") == 3 and "(from 0.1 s, scaled)" in md


def test_issue11_targets() -> None:
    rows = [
        _row("continuous (one IDAS call, default engine)", 0.025, simulated_s=10.0),
        _row("continuous (one IDAS call, default engine)", 0.049, case="FPID", simulated_s=10.0),
        bench.Row("table1", "fresh process", "continuous (table1, default engine)", [1.6]),
    ]
    extra = {
        "continuous_vs_sampled_max_rel": {"PID": 0.0015, "FPID": 0.002},
        "sweep_runs_per_minute": 900.0,
    }
    t = bench.targets(rows, extra)
    loop = next(x for x in t if x.startswith("10 s Table 1 loop on the default engine"))
    assert "PID 25.0 ms" in loop and "FPID 49.0 ms" in loop and loop.endswith("**met**")
    agree = next(x for x in t if x.startswith("engines agree"))
    assert "0.20 %" in agree and agree.endswith("**met**")
    end = next(x for x in t if x.startswith("hedgedyn table1 end to end <= 1.5 s"))
    assert end.endswith("**not met**")
    assert any(x.startswith("sweep") and x.endswith("**met**") for x in t)
    # PID's own bound is 30 ms: 31 ms fails although it is under 50 ms
    slow = [_row("continuous (one IDAS call, default engine)", 0.031, simulated_s=10.0)]
    assert bench.targets(slow, {})[-1].endswith("**not met**")


def test_bench_command_writes_json_and_markdown(tmp_path, monkeypatch) -> None:
    parser = argparse.ArgumentParser()
    bench.add_bench_arguments(parser)
    args = parser.parse_args(
        [
            "--sections",
            "rigid",
            "--repeats",
            "1",
            "--slow-repeats",
            "1",
            "--t-final",
            "0.05",
            "--rtb-window",
            "0.01",
            "--json",
            str(tmp_path / "b.json"),
            "--markdown",
            str(tmp_path / "b.md"),
        ]
    )
    args.rtb_python = None
    monkeypatch.setattr(bench, "rtb_python", lambda a: None)  # the peer is optional
    assert bench.bench_command(args) == 0
    data = json.loads((tmp_path / "b.json").read_text())
    engines = [r["engine"] for r in data["rows"]]
    assert engines == ["hedgedyn compiled RK4 (C, JIT)", "Python RK4 over Pinocchio aba"]
    assert all(r["check"] for r in data["rows"]) and data["machine"]["nproc"] >= 1
    assert data["extra"]["rtb"].startswith("skipped")
    assert "| rigid PD |" in (tmp_path / "b.md").read_text()


def test_bad_repeats_are_rejected(tmp_path) -> None:
    parser = argparse.ArgumentParser()
    bench.add_bench_arguments(parser)
    args = parser.parse_args(["--repeats", "0", "--json", str(tmp_path / "x.json")])
    with pytest.raises(ValueError, match="repeats"):
        bench.bench_command(args)


def test_failed_check_raises() -> None:
    with pytest.raises(bench.BenchmarkError, match="differs"):
        bench.require(False, "result differs")


@pytest.mark.parametrize(
    "script",
    ["perf.py", "fuzzy_bench.py", "anfis_bench.py", "matrix.py", "continuous_segments.py"],
)
def test_scripts_run_from_any_folder(script, tmp_path) -> None:
    # run as the docs say, from another working directory: each finds its sibling harness
    proc = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), "--help"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage:")


def test_parametric_benchmark_runs_and_checks_its_runs() -> None:
    import parametric  # benchmarks/parametric.py

    row = parametric.run("rk4", repeats=1, t_final=0.05)
    assert row["engine"] == "rk4" and row["new_plant_s"] >= row["new_plant_build_s"] > 0
    arm = hd.HydraulicArm.default()
    changes = parametric.draw_changes(arm, np.random.default_rng(1))
    # every draw is a valid plant of the same structure, inside the declared ranges
    plant = arm.with_parameters(changes)
    assert plant.structure is arm.structure
    for name, value in changes.items():
        if name in arm.params.ranges:
            lo, hi = arm.params.ranges[name]
            assert lo <= value <= hi or name.endswith("coulomb")


@pytest.mark.timeout(120)
def test_matrix_prints_every_cell_of_the_test_matrix(tmp_path, capsys) -> None:
    out = tmp_path / "m.json"
    argv = ["--t-final", "0.02", "--engines", "rk4", "--controllers", "PID,FF+PID"]
    assert matrix.main([*argv, "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    # three plant models; FF+PID refused on the two-chamber model, the rest succeed
    assert [(r["cylinder"], r["valve"], r["controller"]) for r in rows] == [
        ("load-pressure", "linear", "PID"),
        ("load-pressure", "linear", "FF+PID"),
        ("load-pressure", "orifice", "PID"),
        ("load-pressure", "orifice", "FF+PID"),
        ("two-chamber", "orifice", "PID"),
        ("two-chamber", "orifice", "FF+PID"),
    ]
    assert [r["result"] for r in rows] == ["success"] * 5 + ["refused"]
    assert "load-pressure model" in rows[-1]["message"]
    for r in rows[:5]:
        assert len(r["mae"]) == 4 and r["steps"] == 2 * 20  # 2 RK4 steps per 1 ms sample
    text = capsys.readouterr().out
    assert text.startswith(matrix.HEADER) and text.count("\nrk4 ") == 6


def test_matrix_refuses_an_unknown_engine() -> None:
    with pytest.raises(SystemExit):
        matrix.main(["--engines", "euler"])


def test_continuous_segments_reports_both_variants(capsys) -> None:
    before = continuous.SEGMENT_TIME
    assert continuous_segments.main(["--repeats", "1", "--cases", "top", "--t-final", "2"]) == 0
    assert before == continuous.SEGMENT_TIME  # restored
    lines = capsys.readouterr().out.splitlines()[1:]
    assert [line.split()[1] for line in lines] == list(hd.paper.CONTROLLERS)
    for line in lines:
        seg_steps, one_steps = map(int, line.split()[2:4])
        assert seg_steps > 0 and one_steps > 0  # a restart need not cost steps on 2 s
        # the two variants differ by the integration error: 1.2e-3 relative each at most
        # against rtol 1e-10 (hedgedyn.simulation.continuous.DEFAULT_OPTIONS)
        assert float(line.split()[-1]) < 2.4e-3


def test_parametric_sweep_rates_check_their_rows() -> None:
    import parametric  # benchmarks/parametric.py

    rows = parametric.sweep_rates(samples=2, repeats=1, t_final=0.05)
    assert len(rows) == 1 and rows[0]["ratio"] > 0
    assert rows[0]["parameters_per_min"] > 0 and rows[0]["step_per_min"] > 0
