"""Tests of hedgedyn/studies/robustness.py: summaries, paired comparison, degradation, report.

Oracles: a synthetic sweep table whose metrics are set by hand, so that the medians,
quartiles (NumPy's linear percentile definition), ratios and win counts are known exactly;
PNG files are read back with matplotlib.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import raises

from hedgedyn.studies import robustness, sweep


def _table():
    """Two controllers on nominal (1 scenario) and step (4 scenarios, one FPID failure).

    The rows are set by hand and collected by :func:`sweep.run_sweep` with a runner that
    returns them (no simulation)."""
    specs = sweep.plan_sweep(["PID", "FPID"], ["nominal", "step"], 4, t_final=1.0)
    rows = {}
    for s in specs:
        base = 0.01 if s.controller == "PID" else 0.005
        if s.family == "step":
            base *= 1 + s.sample  # errors 1x..4x the nominal one
        ok = not (s.controller == "FPID" and s.family == "step" and s.sample == 3)
        row = {"run_id": s.run_id, **s.inputs(), "success": ok, "error": "" if ok else "E: x"}
        if ok:
            for j in range(1, 5):
                row[f"mae_{j}"] = base * j
                row[f"rmse_{j}"] = 2 * base * j
        rows[s.run_id] = row
    return sweep.run_sweep(
        specs, backend="inprocess", progress=False, runner=lambda s: rows[s.run_id]
    )


def test_summary_counts_and_quantiles() -> None:
    rows = robustness.summarize(_table())
    get = {(r["family"], r["controller"], r["metric"], r["joint"]): r for r in rows}
    r = get[("step", "PID", "mae", 2)]
    assert (r["n_runs"], r["n_failed"]) == (4, 0)
    v = 0.01 * 2 * np.array([1, 2, 3, 4])
    assert r["median"] == pytest.approx(np.median(v))
    assert r["q25"] == pytest.approx(0.02 * 1.75) and r["q75"] == pytest.approx(0.02 * 3.25)
    assert r["max"] == pytest.approx(0.08)
    f = get[("step", "FPID", "rmse", 1)]
    assert (f["n_runs"], f["n_failed"]) == (4, 1)
    assert f["median"] == pytest.approx(2 * 0.005 * 2)  # of 1x, 2x, 3x
    assert get[("nominal", "FPID", "mae", 4)]["median"] == pytest.approx(0.02)
    assert rows[0]["family"] == "nominal"  # FAMILIES order


def test_paired_comparison_uses_common_samples() -> None:
    rows = robustness.paired_comparison(_table(), "FPID", "PID", metric="mae")
    step = next(r for r in rows if r["family"] == "step" and r["joint"] == 3)
    assert step["n_pairs"] == 3  # FPID's sample 3 failed
    assert step["median_ratio"] == pytest.approx(0.5)
    assert step["a_better"] == 1.0
    with raises(ValueError, match="not in the table"):
        robustness.paired_comparison(_table(), "ANFIS-PID", "PID")
    with raises(ValueError, match="metric"):
        robustness.paired_comparison(_table(), "FPID", "PID", metric="itae")


def test_degradation_is_relative_to_own_nominal() -> None:
    rows = robustness.degradation(_table(), metric="rmse")
    get = {(r["family"], r["controller"], r["joint"]): r["ratio"] for r in rows}
    assert get[("nominal", "PID", 1)] == pytest.approx(1.0)
    assert get[("step", "PID", 1)] == pytest.approx(2.5)  # median of 1, 2, 3, 4
    assert get[("step", "FPID", 4)] == pytest.approx(2.0)  # median of 1, 2, 3


def test_degradation_without_nominal_is_nan() -> None:
    t = _table()
    step_only = t.filter(np.array(t.column("family").to_pylist()) == "step")
    assert all(math.isnan(r["ratio"]) for r in robustness.degradation(step_only))


def test_report_text_names_runs_failures_and_ratios() -> None:
    text = robustness.format_report(_table())
    assert "== step" in text and "PID 4 (0), FPID 4 (1)" in text
    assert "FPID  1.000e-02 [ 7.500e-03, 1.250e-02] x2.00  /PID 0.500, better 3/3" in text
    assert "x2.50" in text


@pytest.mark.parametrize("kind", robustness.PLOT_KINDS)
def test_write_report_files(tmp_path, kind) -> None:
    import matplotlib.image as mpimg

    paths = robustness.write_report(_table(), tmp_path, kind=kind)
    names = sorted(p.name for p in paths)
    assert names == ["nominal.png", "report.txt", "step.png", "summary.csv"]
    img = mpimg.imread(tmp_path / "step.png")
    assert img.ndim == 3 and img.shape[0] > 300
    lines = (tmp_path / "summary.csv").read_text().splitlines()
    assert lines[0].startswith("family,controller,metric,joint,n_runs,n_failed,median")
    assert len(lines) == 1 + 2 * 2 * 2 * 4
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*"))


def test_plot_rejects_bad_input(tmp_path) -> None:
    with raises(ValueError, match="kind"):
        robustness.plot_family(_table(), "step", tmp_path / "a.png", kind="bar")
    with raises(ValueError, match="family"):
        robustness.plot_family(_table(), "wind", tmp_path / "a.png")
    with raises(TypeError, match="sweep table"):
        robustness.summarize(42)


# ---------------------------------------------------------------------------- issue 21, item 10
def test_item10_the_report_fits_a_100_column_terminal() -> None:
    # every controller and every family, with the widest numbers the format prints
    from hedgedyn.paper.data import CONTROLLERS
    from hedgedyn.studies.perturbations import FAMILIES

    specs = sweep.plan_sweep(list(CONTROLLERS), list(FAMILIES), 2, t_final=1.0)
    rows = {}
    for i, s in enumerate(specs):
        row = {"run_id": s.run_id, **s.inputs(), "success": True, "error": ""}
        for j in range(1, 5):
            row[f"mae_{j}"] = 1.234e-5 * (1 + i) * j
            row[f"rmse_{j}"] = 2.345e-5 * (1 + i) * j
        rows[s.run_id] = row
    table = sweep.run_sweep(
        specs, backend="inprocess", progress=False, runner=lambda s: rows[s.run_id]
    )
    text = robustness.format_report(table)
    widths = [len(line) for line in text.splitlines()]
    assert max(widths) <= robustness.REPORT_WIDTH == 100
    for name in CONTROLLERS:  # every controller's numbers are still there, one line each
        assert text.count(f"  {name} ") >= 2 * 4 * len(FAMILIES)
    assert "ANFIS-PID" in text and "/PID " in text
