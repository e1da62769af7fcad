"""Tests of the extended Table 1 and the model-error table (hedgedyn/paper/extended.py).

Oracles: the documented perturbation ranges of :data:`hedgedyn.studies.perturbations.FAMILIES`
(the scenarios must sit at their ends), :func:`hedgedyn.studies.perturbations.stall_torque`
and direct :func:`hedgedyn.simulate` runs built by hand (the table must report what the
public pieces give), strict JSON, and issue 13's target (FF+PID >= 100x below the PID).
Runs are short (0.2-0.3 s): the 10 s figures are the benchmark's (benchmarks/model_based.py).
"""

from __future__ import annotations

import json

import numpy as np
from conftest import raises

import hedgedyn as hd
from hedgedyn.cli import main
from hedgedyn.control.feedforward import FeedforwardPID
from hedgedyn.control.mpc import NonlinearMPC
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.paper.extended import (
    MODEL_ERRORS,
    ModelError,
    extended_controller,
    extended_to_json,
    format_extended,
    format_model_error,
    model_error_to_json,
    run_extended,
    run_model_error,
)
from hedgedyn.simulation.signals import StepDisturbance
from hedgedyn.studies.perturbations import FAMILIES, Scenario, perturbed_arm, stall_torque


def _perturbed(calls: list[str]):
    def plant_for(err: ModelError) -> hd.HydraulicArm:
        calls.append(err.name)
        return perturbed_arm(Scenario(**err.plant_scales))

    return plant_for


def test_controllers(arm, tuned) -> None:
    assert isinstance(extended_controller("FF+PID", arm, tuned=tuned), FeedforwardPID)
    assert isinstance(extended_controller("NMPC", arm, tuned=tuned), NonlinearMPC)
    pid = extended_controller("PID", arm, tuned=tuned)
    assert pid.gains == tuned.gains
    # FF+PID's feedback is the tuned PID of the case
    np.testing.assert_array_equal(
        extended_controller("FF+PID", arm, tuned=tuned).pid.gains.as_array(),
        tuned.gains.as_array(),
    )
    with raises(InputError, match="controller"):
        extended_controller("LQR", arm, tuned=tuned)


def test_scenarios_sit_at_the_documented_ends() -> None:
    by_name = {e.name: e for e in MODEL_ERRORS}
    params = FAMILIES["parameters"].ranges
    assert by_name["leakage x0.5"].leakage_scale == params["leakage_scale"].low
    assert by_name["leakage x3"].leakage_scale == params["leakage_scale"].high
    assert by_name["bulk x0.5"].bulk_modulus_scale == params["bulk_modulus_scale"].low
    assert by_name["bulk x2"].bulk_modulus_scale == params["bulk_modulus_scale"].high
    assert by_name["sensor noise"].sensor_noise == FAMILIES["sensor"].ranges["sensor_noise"].high
    step = FAMILIES["step"].ranges
    assert by_name["torque step"].step_level == step["disturbance_level"].high
    assert step["disturbance_time"].low * 10 <= by_name["torque step"].step_time
    assert by_name["torque step"].step_time <= step["disturbance_time"].high * 10
    assert {by_name["mass -20%"].mass_scale, by_name["mass +20%"].mass_scale} == {0.8, 1.2}
    with raises(InputError, match="mass_scale"):
        ModelError("bad", "", mass_scale=0.0)


def test_extended_table(arm) -> None:
    res = run_extended("top", ("PID", "FF+PID", "NMPC"), plant=arm, engine="rk4", t_final=0.2)
    mae = {n: r.metrics().mae for n, r in res.runs.items()}
    assert np.all(100 * mae["FF+PID"] <= mae["PID"])  # issue 13's target
    assert np.all(mae["NMPC"] < mae["PID"])
    assert res.engines == {"PID": "rk4", "FF+PID": "rk4", "NMPC": "sampled"}
    assert res.nmpc_timing["solves"] == 21  # every 10 ms over 0.2 s, both ends
    text = format_extended(res)
    assert "NMPC solve time per step" in text and "FF+PID" in text
    json.dumps(extended_to_json(res), allow_nan=False)
    # the table reports what a run by hand gives
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    by_hand = hd.simulate(
        arm, extended_controller("FF+PID", arm), ref, t_final=0.2, x0=x0, engine="rk4"
    )
    np.testing.assert_array_equal(by_hand.metrics().mae, mae["FF+PID"])


def test_model_error_table(arm) -> None:
    errors = [e for e in MODEL_ERRORS if e.name in ("nominal", "mass +20%")]
    step = ModelError("step", "10 % stall torque at 0.1 s", step_level=0.1, step_time=0.1)
    calls: list[str] = []
    res = run_model_error(
        "top",
        plant_for=_perturbed(calls),
        controllers=("PID", "FF+PID"),
        errors=[*errors, step],
        nominal=arm,
        t_final=0.3,
    )
    assert calls == ["mass +20%"]  # only the perturbed plant is built
    assert not res.failed
    # the perturbed plant's feedforward is wrong: FF+PID degrades, and stays below the PID
    nominal, heavy = res.mae["nominal", "FF+PID"], res.mae["mass +20%", "FF+PID"]
    assert np.all(heavy > 100 * nominal)
    assert np.all(heavy < res.mae["mass +20%", "PID"])
    # the torque step is 10 % of each joint's stall torque (studies.perturbations)
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    dist = StepDisturbance(0.1 * stall_torque(arm, ref.q0), 0.1)
    pid = extended_controller("PID", arm)
    by_hand = hd.simulate(arm, pid, ref, t_final=0.3, x0=x0, disturbance=dist, engine="rk4")
    np.testing.assert_allclose(res.mae["step", "PID"], by_hand.metrics().mae, rtol=1e-12)
    text = format_model_error(res)
    assert "mass +20%" in text and "[" in text
    json.dumps(model_error_to_json(res), allow_nan=False)
    with raises(InputTypeError, match="plant_for"):
        run_model_error("top", plant_for=None, errors=errors)  # type: ignore[arg-type]


def test_cli_extended_prints_both_tables(capsys) -> None:
    # the --extended flag of `hedgedyn table1` (hedgedyn/cli.py) prints this module's tables
    code = main(
        [
            "table1",
            "--extended",
            "--nmpc",
            "none",
            "--t-final",
            "0.05",
            "--engine",
            "rk4",
            "--no-progress",
            "--json",
            "-",
        ]
    )
    captured = capsys.readouterr()
    assert code == 0
    # with --json -, stdout holds only the JSON and the tables go to stderr
    assert "Table 1 extended" in captured.err and "Model-error table" in captured.err
    data = json.loads(captured.out)
    assert set(data) == {"table1_extended", "model_error"}
    assert "NMPC" not in data["table1_extended"]
    assert main(["table1", "--extended", "--initial", "zero"]) == 2


# ---------------------------------------------------------------------------- issue 20, item 5
def test_issue20_ffpid_below_a_hundredth_of_the_pid_on_the_default_engine_with_error_bars(
    arm,
) -> None:
    # Done-when of issue 20: on the default engine, FF+PID's MAE <= 1/100 of the PID's on
    # every joint, top and side, with the reported error bars (a bound where the number is
    # the integrator's: its exact tracking error is zero, tests/test_simulation_accuracy.py).
    for case in ("top", "side"):
        table = run_extended(case, ["PID", "FF+PID"], plant=arm, engine="continuous")
        pid, ff = table.runs["PID"], table.runs["FF+PID"]
        assert pid.metric_error.resolved(pid.metrics()).all()  # the PID's numbers are its own
        ff_bound = ff.metrics().mae + ff.metric_error.mae
        assert np.all(ff_bound <= pid.metrics().mae / 100), (case, ff_bound)
        text = format_extended(table)
        assert "±" in text and "<=" in text and "bounds only" in text
        data = extended_to_json(table)
        assert data["PID"]["resolved"] == [True] * 4
        assert len(data["FF+PID"]["integration_error"]["mae"]) == 4
        json.dumps(data, allow_nan=False)


def test_issue20_unchecked_tables_say_so(arm) -> None:
    table = run_extended("top", ["PID"], plant=arm, engine="rk4", t_final=0.2, accuracy=None)
    assert table.runs["PID"].metric_error is None
    assert "not estimated" in format_extended(table)
    with raises(InputError, match="rtol must be in"):
        run_extended("top", ["PID"], plant=arm, engine="rk4", t_final=0.2, accuracy=5.0)


# ---------------------------------------------------------------------------- issue 21, item 10
def test_item10_extended_and_model_error_reports_fit_100_columns(arm) -> None:
    table = run_extended("top", ("PID", "FF+PID"), plant=arm, engine="rk4", t_final=0.2)
    text = format_extended(table)
    assert max(len(line) for line in text.splitlines()) <= 100
    mae = table.runs["FF+PID"].metrics().mae
    assert all(f"{v:.3e}" in text for v in mae)  # the numbers are all there
    errors = [e for e in MODEL_ERRORS if e.name == "nominal"]
    res = run_model_error(
        "top",
        plant_for=_perturbed([]),
        controllers=("PID", "FF+PID"),
        errors=errors,
        nominal=arm,
        t_final=0.2,
    )
    text = format_model_error(res)
    assert max(len(line) for line in text.splitlines()) <= 100
    for j, v in enumerate(res.mae["nominal", "FF+PID"]):
        assert f"{v:9.2e}" in text and f"joint {j + 1}" in text
