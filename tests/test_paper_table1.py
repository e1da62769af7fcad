"""Tests of the Table 1 harness (hedgedyn/paper/table1.py); its command is in tests/test_cli.py.

Oracles: the sampled closed loop computed by hand (:func:`conftest.closed_loop_by_hand`: the
PID law and the fuzzy increments of section 4.4.1 written out, the plant's rates integrated by
SciPy at rtol 1e-10) for the PID and FPID columns; the metrics' definitions recomputed from
the runs for the JSON; the paper's printed Table 1 for the layout.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pandas as pd
import pytest
from conftest import closed_loop_by_hand, fuzzy_increments, raises

import hedgedyn as hd
from hedgedyn.errors import InputError, RunLengthError
from hedgedyn.paper import data as paper
from hedgedyn.paper.table1 import (
    format_table,
    run_table1,
    timeseries,
    to_json,
    write_json,
    write_timeseries,
)

T_SHORT = 0.3  # s: enough for the harness logic; the full 10 s runs in the benchmark
# Tolerance of the "sampled" engine (IDAS at rtol 1e-6) against the loop by hand: 1.1e-6 rad
# measured over 0.3 s, 3.4e-6 rad over 2 s (tests/test_simulation_rk4.py). A mean of absolute
# errors moves by at most the largest difference, so the metrics get the same bound.
ATOL_IDAS = 5e-6


@pytest.fixture(scope="module")
def result(arm):
    # the sampled engine: its runs are compared with the discrete loop by hand
    return run_table1("top", plant=arm, t_final=T_SHORT, engine="sampled")


def _strict(text: str):
    def refuse(name):
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("name", ["PID", "FPID"])
def test_columns_equal_the_loop_by_hand(arm, tuned, result, name) -> None:
    # The harness runs the paper's set-up: base gains of the case, 1 ms, rated-voltage
    # saturation, clamping, the reference of Eq. (6) from rest, the fuzzy schedule of 4.4.1.
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    schedule = fuzzy_increments(tuned) if name == "FPID" else None
    truth = closed_loop_by_hand(arm, tuned.gains.as_array(), ref, x0, T_SHORT, schedule=schedule)
    run = result.runs[name]
    np.testing.assert_array_equal(run.t, truth.t)
    np.testing.assert_array_equal(run.q_ref, truth.q_ref)
    np.testing.assert_allclose(run.q, truth.q, rtol=0, atol=ATOL_IDAS)
    m = run.metrics()
    np.testing.assert_allclose(m.mae, truth.mae, rtol=0, atol=ATOL_IDAS)
    np.testing.assert_allclose(m.rmse, truth.rmse, rtol=0, atol=ATOL_IDAS)
    g = tuned.gains
    assert result.gains == {"kp": g.kp.tolist(), "ki": g.ki.tolist(), "kd": g.kd.tolist()}


def test_json_layout(result) -> None:
    data = to_json(result)
    for name in ("PID", "FPID"):
        assert len(data[name]["mae"]) == 4 and len(data[name]["rmse"]) == 4
        assert all(np.isfinite(data[name]["mae"]))
        # the numbers are the metrics' definitions applied to the run
        run = result.runs[name]
        e = run.q_ref - run.q
        np.testing.assert_allclose(data[name]["mae"], np.mean(np.abs(e), axis=0), rtol=1e-12)
        np.testing.assert_allclose(data[name]["rmse"], np.sqrt(np.mean(e**2, axis=0)), rtol=1e-12)
        np.testing.assert_allclose(data[name]["max_error"], np.max(np.abs(e), axis=0))
        assert data[name]["idas_steps"] == run.stats["nsteps"] > 0
    anfis = data["ANFIS-PID"]
    # The shipped networks make the column real (finite numbers, the training source named).
    assert all(np.isfinite(anfis["mae"])) and all(np.isfinite(anfis["rmse"]))
    assert anfis["training_source"] == "optimised"
    assert data["paper"]["PID"]["mae"] == list(paper.TABLE1["PID"]["mae"])
    assert data["paper"]["PID"]["mae"][0] == 0.082699  # as printed
    assert data["scenario"] == {"case": "top", "initial_state": "rest"}
    assert data["parameters"]["t_final"] == T_SHORT
    assert data["parameters"]["engine"] == "sampled" and data["parameters"]["dt"] == 1e-3
    json.dumps(data, allow_nan=False)  # strict JSON


def test_write_json_is_strict_and_finite(tmp_path, result) -> None:
    path = write_json(result, tmp_path / "t.json")
    data = _strict(path.read_text())
    vals = np.array(data["ANFIS-PID"]["mae"] + data["ANFIS-PID"]["rmse"])
    assert vals.shape == (8,) and np.all(np.isfinite(vals))
    np.testing.assert_allclose(vals[:4], result.runs["ANFIS-PID"].metrics().mae, rtol=1e-15)
    assert not list(path.parent.glob(".*"))  # no temporary file left


def test_format_shows_ours_and_paper(result) -> None:
    text = format_table(result)
    mae_pid = result.runs["PID"].metrics().mae[0]
    assert f"{mae_pid:.6f} / 0.082699" in text
    mae_anfis = result.runs["ANFIS-PID"].metrics().mae[3]
    assert f"{mae_anfis:.6f} / 0.000233" in text
    assert "engine 'sampled'" in text


def test_default_engine_is_continuous(arm) -> None:
    # issue 11: `hedgedyn table1` runs the one-IDAS-call engine unless told otherwise
    res = run_table1("top", plant=arm, t_final=0.02, controllers=("PID",))
    assert res.parameters["engine"] == "continuous"
    assert res.runs["PID"].stats["engine"] == "continuous"
    assert "engine 'continuous'" in format_table(res)


def test_failed_runs_are_reported_without_numbers(arm, tmp_path) -> None:
    # Simulink's zero initial state puts joints 2-3 outside their cylinders' strokes.
    res = run_table1("top", plant=arm, initial="zero", t_final=0.01, controllers=("PID",))
    assert not res.runs and "outside its cylinder" in res.failed["PID"]
    data = to_json(res)
    assert data["PID"]["status"] == "failed"
    assert "FAILED" in format_table(res)
    assert _strict(write_json(res, tmp_path / "f.json").read_text())["PID"]["status"] == "failed"


def test_rk4_engine_gives_the_same_table(arm, result) -> None:
    # The compiled RK4 loop against the IDAS loop on the same short run (issue 6
    # equivalence): RK4's error is below 1e-8 rad, IDAS's about 1e-6 rad, on MAEs of 1e-5 to
    # 3e-3 rad over 0.3 s, hence 1e-3 relative.
    fast = run_table1("top", plant=arm, t_final=T_SHORT, engine="rk4")
    assert fast.parameters["engine"] == "rk4"
    # RK4 takes no IDAS steps: the JSON says so instead of reporting 0.
    assert to_json(fast)["PID"]["idas_steps"] is None
    assert to_json(result)["PID"]["idas_steps"] == result.runs["PID"].stats["nsteps"] > 0
    for name, res in result.runs.items():
        np.testing.assert_allclose(
            fast.runs[name].metrics().mae, res.metrics().mae, rtol=1e-3, atol=1e-9
        )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"engine": "warp"}, "engine"),
        ({"engine": "compiled"}, "engine"),  # the name before issue 10
        ({"case": "bottom"}, "case"),
        ({"initial": "random"}, "initial"),
        ({"controllers": ("LQR",)}, "controller"),
    ],
)
def test_bad_options_raise(arm, kwargs, match) -> None:
    with raises(ValueError, match=match):
        run_table1(**{"case": "top", **kwargs}, plant=arm, t_final=0.01)


# ---------------------------------------------------------------------------- issue 16
@pytest.mark.parametrize("t_final", [1e-9, 1e9])
def test_item1_item2_run_lengths_are_refused_before_tuning(arm, t_final, monkeypatch) -> None:
    import hedgedyn.paper.table1 as table1

    def tuned_anyway(*args, **kwargs):
        raise AssertionError("tuned before the run length was checked")

    monkeypatch.setattr(table1, "base_gains", tuned_anyway)
    with raises(RunLengthError):
        run_table1("top", plant=arm, t_final=t_final)


def test_item3_failed_runs_read_failed_not_pending(arm) -> None:
    res = run_table1("top", plant=arm, initial="zero", t_final=0.01)
    assert set(res.failed) == {"PID", "FPID", "ANFIS-PID"} and not res.runs
    text = format_table(res)
    assert "pending" not in text
    for key in paper.TABLE1_RATIOS_TEXT:
        line = next(x for x in text.splitlines() if x.strip().startswith(f"{key}:"))
        assert "failed" in line


def test_item6_the_paper_block_is_tagged_with_its_case(arm, result) -> None:
    top = to_json(result)
    # The published Table 1 (paper, Table 1) and ratios (its section 5 text), for "top"
    assert top["paper"]["case"] == "top"
    for name in paper.CONTROLLERS:
        assert top["paper"][name]["rmse"] == list(paper.TABLE1[name]["rmse"])
    assert top["paper"]["ratios"] == {k: list(v) for k, v in paper.TABLE1_RATIOS_TEXT.items()}
    side = to_json(run_table1("side", plant=arm, t_final=0.01, controllers=("PID",)))
    assert side["scenario"]["case"] == "side"
    assert side["paper"] is None  # the paper reports no Table 1 for the side case


def test_item15_timeseries_is_every_runs_to_pandas_with_a_controller(
    arm, result, tmp_path
) -> None:
    df = timeseries(result)
    assert list(df.columns) == ["controller", "t", "signal", "joint", "value", "unit"]
    for name, run in result.runs.items():
        ours = df[df["controller"] == name].drop(columns="controller").reset_index(drop=True)
        theirs = run.to_pandas()
        pd.testing.assert_frame_equal(
            ours.astype({"signal": str, "unit": str}), theirs.astype({"signal": str, "unit": str})
        )
        # and those are the run's own arrays (values against SimulationResult's fields)
        q = ours[ours["signal"] == "q"].pivot(index="t", columns="joint", values="value")
        np.testing.assert_array_equal(q.to_numpy(), run.q)
    assert df.attrs["case"] == "top" and df.attrs["units"]["u"] == "V"
    saved = os.umask(0o022)
    try:
        path = write_timeseries(result, tmp_path / "ts.parquet")
    finally:
        os.umask(saved)
    assert path.stat().st_mode & 0o777 == 0o644
    back = pd.read_parquet(path)
    pd.testing.assert_frame_equal(back, df, check_categorical=False)
    failed = run_table1("top", plant=arm, initial="zero", t_final=0.01, controllers=("PID",))
    with raises(ValueError, match="no time series"):
        timeseries(failed)


# ---------------------------------------------------------------------------- issue 20, item 5
def test_issue20_table1_carries_the_integration_error(arm) -> None:
    result = run_table1("top", ["PID"], plant=arm, t_final=1.0)
    res = result.runs["PID"]
    # the check run is the same loop with every tolerance 100x tighter (reltol 1e-8)
    assert "IDAS tolerances / 100" in res.metric_error.method
    assert res.metric_error.resolved(res.metrics()).all()
    text = format_table(result)
    assert "check passed" in text and "reltol 1e-06" in text
    data = to_json(result)
    assert data["PID"]["resolved"] == [True] * 4
    assert data["PID"]["integration_error"]["mae"] == res.metric_error.mae.tolist()
    assert data["parameters"]["accuracy"] == 0.01
    plain = run_table1("top", ["PID"], plant=arm, t_final=1.0, accuracy=None)
    # unchecked: the same run at the defaults (the checked table's numbers are that run's)
    np.testing.assert_array_equal(plain.runs["PID"].metrics().mae, res.metrics().mae)
    assert to_json(plain)["PID"]["integration_error"] is None
    with raises(InputError, match="accuracy must be in \\(0, 1\\) or None, got 0"):
        run_table1("top", ["PID"], plant=arm, t_final=1.0, accuracy=0)


# ---------------------------------------------------------------------------- issue 21, item 10
def test_item10_table1_fits_a_100_column_terminal(result) -> None:
    import dataclasses

    text = format_table(result)
    assert max(len(line) for line in text.splitlines()) <= 100
    # the numbers are all still there: ours beside the paper's, MAE block then RMSE block
    m = result.runs["FPID"].metrics()
    for j in range(4):
        assert f"{m.mae[j]:.6f} / {paper.TABLE1['FPID']['mae'][j]:.6f}" in text
        assert f"{m.rmse[j]:.6f} / {paper.TABLE1['FPID']['rmse'][j]:.6f}" in text
    assert text.index("MAE ANFIS-PID") < text.index("RMSE PID")
    # a long networks folder is wrapped, not cut
    long = dataclasses.replace(
        result, parameters={**result.parameters, "anfis_networks": "/x" * 80 + "/optimised_top"}
    )
    text = format_table(long)
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "/x" * 80 + "/optimised_top" in "".join(text.split())  # wrapped, all of it
