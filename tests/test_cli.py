"""Tests of the ``hedgedyn`` command line (hedgedyn/cli.py): its parser, exit statuses and
each command end to end on short runs.

Oracles: the sampled closed loop computed by hand (:func:`conftest.closed_loop_by_hand`) for
the numbers ``table1 --json`` writes; the files each command says it wrote, read back.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import closed_loop_by_hand

import hedgedyn as hd
from hedgedyn import cli
from hedgedyn.anfis import Anfis
from hedgedyn.cli import build_parser, main
from hedgedyn.control.anfis_pid import TrainSettings
from hedgedyn.fuzzy import read_fis
from hedgedyn.paper import anfis as paper_anfis
from hedgedyn.paper.data import TABLE1
from hedgedyn.studies import sweep

T_SWEEP = 0.05


def _strict(text: str):
    def refuse(name):
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


# ---------------------------------------------------------------------------- parser
def test_help_lists_subcommands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for command in ("table1", "sweep", "robustness", "train-anfis"):
        assert command in out


def test_unknown_subcommand_is_rejected(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["no-such-command"])
    assert exc.value.code == 2
    assert "no-such-command" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["table1", "--case", "bottom"],
        ["table1", "--engine", "compiled"],  # the engine's name before issue 10
        ["table1", "--initial", "random"],
        ["train-anfis", "--source", "oracle"],
        ["sweep"],  # --out is required
        ["bench"],  # moved to benchmarks/perf.py
    ],
)
def test_bad_arguments_are_rejected_by_the_parser(argv) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(argv)
    assert exc.value.code == 2


@pytest.mark.parametrize("module", ["hedgedyn", "hedgedyn.cli"])
def test_console_script_runs_as_module(module) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", module, "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "table1" in proc.stdout


# ---------------------------------------------------------------------------- table1
def test_table1_json_equals_the_loop_by_hand_and_is_reproducible(
    tmp_path, capsys, arm, tuned
) -> None:
    paths = [tmp_path / "a.json", tmp_path / "b.json"]
    for p in paths:
        args = ["table1", "--t-final", "0.05", "--json", str(p), "--no-progress"]
        assert main([*args, "--engine", "sampled"]) == 0  # the discrete loop the oracle is
    # The runs are deterministic: the same bytes twice.
    assert paths[0].read_bytes() == paths[1].read_bytes()
    out = capsys.readouterr().out
    assert "Table 1" in out and "wrote" in out
    data = _strict(paths[0].read_text())
    # Oracle: the PID loop by hand; IDAS at rtol 1e-6 (1e-7 rad measured over 50 ms).
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    truth = closed_loop_by_hand(arm, tuned.gains.as_array(), ref, x0, 0.05)
    np.testing.assert_allclose(data["PID"]["mae"], truth.mae, rtol=0, atol=1e-6)
    np.testing.assert_allclose(data["PID"]["rmse"], truth.rmse, rtol=0, atol=1e-6)
    assert data["gains"]["kp"] == tuned.gains.kp.tolist()
    assert data["parameters"]["t_final"] == 0.05 and data["parameters"]["engine"] == "sampled"


def test_table1_json_to_stdout(capsys) -> None:
    assert main(["table1", "--t-final", "0.01", "--json", "-", "--no-progress"]) == 0
    data = _strict(capsys.readouterr().out)  # stdout holds only the JSON
    assert set(data["PID"]) >= {"mae", "rmse"} and data["scenario"]["case"] == "top"


def test_table1_rk4_engine(capsys) -> None:
    argv = ["table1", "--t-final", "0.01", "--engine", "rk4", "--no-progress"]
    assert main(argv) == 0
    assert "engine 'rk4'" in capsys.readouterr().out


def test_table1_writes_figures(tmp_path) -> None:
    args = ["table1", "--t-final", "0.02", "--figures", str(tmp_path), "--no-progress"]
    assert main([*args, "--figure-formats", "png"]) == 0
    for name in ("figure10_top.png", "figure11_top.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_table1_writes_one_animation_per_controller(tmp_path, monkeypatch, capsys) -> None:
    from PIL import Image

    from hedgedyn.paper.data import CONTROLLERS
    from hedgedyn.simulation import animation

    out = tmp_path / "anim"  # created
    args = ["table1", "--t-final", "0.06", "--no-progress", "--no-error-check"]
    assert main([*args, "--animate", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in CONTROLLERS:
        path = out / f"animation_top_{name}.gif"
        assert f"wrote {path}" in printed
        with Image.open(path) as im:  # 0.06 s at 20 frames per second: 2 frames
            assert im.format == "GIF" and im.n_frames == 2
    assert main([*args, "--case", "side", "--animate", str(out), "--animate-format", "html"]) == 0
    html = sorted(p.name for p in out.glob("*.html"))
    assert html == sorted(f"animation_side_{name}.html" for name in CONTROLLERS)
    # MP4 without ffmpeg: refused before anything runs, in one line
    monkeypatch.setattr(animation.shutil, "which", lambda name: None)
    _refuse_to_run(monkeypatch)
    assert main([*args, "--animate", str(out), "--animate-format", "mp4"]) == 2
    assert "needs the ffmpeg program on PATH" in _one_error_line(capsys.readouterr().err)


def test_table1_failed_runs_exit_with_status_one(tmp_path, capsys) -> None:
    # The zero initial state is outside the cylinders' strokes: every run fails (status 1).
    assert main(["table1", "--initial", "zero", "--t-final", "0.01", "--no-progress"]) == 1
    assert "FAILED" in capsys.readouterr().out
    # ... and then there is nothing to plot: said on stderr, still status 1.
    args = ["table1", "--initial", "zero", "--t-final", "0.01", "--figures", str(tmp_path)]
    assert main([*args, "--no-progress"]) == 1
    assert "no figures, time series or animations written" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_table1_errors_exit_with_status_two(tmp_path, capsys) -> None:
    # A --json path that cannot be written is refused before anything runs: a hedgedyn
    # error, one line, status 2.
    assert main(["table1", "--json", str(tmp_path), "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("hedgedyn: error:") and "is a directory" in captured.err
    assert "Table 1" not in captured.out


# ---------------------------------------------------------------------------- train-anfis
def test_train_anfis_writes_networks(tmp_path, capsys) -> None:
    argv = ["train-anfis", "--source", "expert", "--out", str(tmp_path), "--epochs", "3"]
    assert main(argv) == 0
    assert "expert: wrote" in capsys.readouterr().out
    folder = tmp_path / "expert"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["settings"]["epochs"] == 3
    net = Anfis.load(folder / "dKi.json")
    X = np.random.default_rng(5).uniform([-6, -3], [6, 3], size=(50, 2))
    np.testing.assert_allclose(
        read_fis(folder / "dKi.fis").evaluate(X).ravel(), net.predict(X), rtol=0, atol=1e-12
    )


def test_train_anfis_bad_settings_exit_with_status_two(tmp_path, capsys) -> None:
    argv = ["train-anfis", "--source", "expert", "--out", str(tmp_path), "--epochs", "0"]
    assert main(argv) == 2
    assert "hedgedyn: error: epochs must be a positive integer" in capsys.readouterr().err


# ---------------------------------------------------------------------------- sweep
def test_sweep_writes_the_table(tmp_path, capsys) -> None:
    out = tmp_path / "runs.parquet"
    argv = [
        "sweep",
        "--controllers",
        "PID",
        "--families",
        "nominal,offset",
        "--samples",
        "1",
        "--t-final",
        str(T_SWEEP),
        "--backend",
        "inprocess",
        "--out",
        str(out),
        "--no-progress",
    ]
    assert main(argv) == 0
    table = sweep.read_table(out)
    assert table.num_rows == 2 and all(table.column("success").to_pylist())
    assert "2 runs (0 failed)" in capsys.readouterr().out


def test_sweep_reports_bad_arguments(tmp_path, capsys) -> None:
    argv = [
        "sweep",
        "--controllers",
        "PIDX",
        "--out",
        str(tmp_path / "r.parquet"),
        "--t-final",
        str(T_SWEEP),
        "--no-progress",
    ]
    assert main(argv) == 2
    assert "unknown controller 'PIDX'" in capsys.readouterr().err
    argv = ["sweep", "--out", str(tmp_path), "--no-progress"]
    assert main(argv) == 2  # a directory, refused before any run
    assert "is a directory" in capsys.readouterr().err


# ---------------------------------------------------------------------------- robustness
def _robustness(argv):
    return main(["robustness", *argv, "--no-progress"])


def _fake_table(path):
    specs = sweep.plan_sweep(["PID", "FPID"], ["nominal", "step"], 2, t_final=1.0)

    def row(spec):
        r = {"run_id": spec.run_id, **spec.inputs(), "success": True, "error": ""}
        r.update(
            {
                f"{m}_{j}": 0.01 * (1 + spec.sample) * j
                for m in ("mae", "rmse")
                for j in range(1, 5)
            }
        )
        return r

    return sweep.run_sweep(specs, path, backend="inprocess", progress=False, runner=row)


def test_robustness_reports_an_existing_table(tmp_path, capsys) -> None:
    _fake_table(tmp_path / "runs.csv")
    argv = [
        "--results",
        str(tmp_path / "runs.csv"),
        "--out-dir",
        str(tmp_path / "rep"),
        "--plot",
        "violin",
    ]
    assert _robustness(argv) == 0
    out = capsys.readouterr().out
    assert "== nominal" in out and (tmp_path / "rep" / "step.png").is_file()


def test_robustness_runs_the_sweep(tmp_path, capsys) -> None:
    argv = [
        "--controllers",
        "PID",
        "--families",
        "nominal",
        "--t-final",
        str(T_SWEEP),
        "--backend",
        "inprocess",
        "--out-dir",
        str(tmp_path),
    ]
    assert _robustness(argv) == 0
    table = sweep.read_table(tmp_path / "runs.parquet")
    assert table.num_rows == 1 and table.column("success").to_pylist() == [True]
    assert (tmp_path / "nominal.png").is_file()


def test_robustness_missing_results(tmp_path, capsys) -> None:
    argv = ["--results", str(tmp_path / "none.parquet"), "--out-dir", str(tmp_path)]
    assert _robustness(argv) == 2
    assert "does not exist" in capsys.readouterr().err


# ---------------------------------------------------------------------------- issue 16
def _flat(text: str) -> str:
    """Help text with argparse's line wrapping undone."""
    return " ".join(text.split())


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hedgedyn: error: "), err
    assert "Traceback" not in err
    return lines[0]


def test_item1_a_run_shorter_than_one_sample_is_an_error(tmp_path, capsys) -> None:
    out = tmp_path / "t.json"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning (0/0 ratios) either
        assert main(["table1", "--t-final", "1e-9", "--json", str(out), "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert "shorter than one sample" in _one_error_line(captured.err)
    assert captured.out == "" and not out.exists()
    argv = ["sweep", "--t-final", "1e-9", "--out", str(tmp_path / "r.csv"), "--no-progress"]
    assert main(argv) == 2
    assert "shorter than one sample" in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("t_final", ["1e9", "1e300"])
def test_item2_a_run_too_long_for_memory_is_an_error(t_final, capsys) -> None:
    assert main(["table1", "--t-final", t_final, "--no-progress"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    # The documented limit and a memory estimate, not numpy's _ArrayMemoryError
    assert "more than the limit of 5,000,000" in line and "GiB" in line
    assert "split the run" in line


def test_item3_every_controller_failing_reads_failed_and_exits_one(tmp_path, capsys) -> None:
    out = tmp_path / "t.json"
    argv = ["table1", "--initial", "zero", "--t-final", "0.01", "--no-progress"]
    assert main([*argv, "--json", str(out)]) == 1
    text = capsys.readouterr().out
    assert "pending" not in text
    ratio_rows = [line for line in text.splitlines() if "_vs_" in line]
    assert len(ratio_rows) == 4 and all("failed" in row for row in ratio_rows)
    data = _strict(out.read_text())
    assert {data[n]["status"] for n in ("PID", "FPID", "ANFIS-PID")} == {"failed"}
    assert main([*argv, "--figures", str(tmp_path / "figs")]) == 1  # not "results is empty"
    assert "no controller's run succeeded" in capsys.readouterr().err
    assert not (tmp_path / "figs").exists()


def _modes(root: Path) -> dict[str, int]:
    return {
        str(p.relative_to(root)): p.stat().st_mode & 0o777 for p in root.rglob("*") if p.is_file()
    }


def test_item4_every_command_writes_files_with_the_umasks_permissions(tmp_path, capsys) -> None:
    saved = os.umask(0o027)  # POSIX open(2): new files get 0666 & ~umask = 0640
    try:
        t1 = ["table1", "--t-final", "0.01", "--no-progress", "--json", str(tmp_path / "t.json")]
        t1 += ["--figures", str(tmp_path / "figs"), "--timeseries", str(tmp_path / "ts.parquet")]
        assert main(t1) == 0
        sw = ["sweep", "--controllers", "PID", "--families", "nominal", "--samples", "1"]
        sw += ["--t-final", str(T_SWEEP), "--backend", "inprocess", "--no-progress"]
        assert main([*sw, "--out", str(tmp_path / "runs.parquet")]) == 0
        assert main([*sw, "--out", str(tmp_path / "runs.csv")]) == 0
        rb = ["robustness", "--results", str(tmp_path / "runs.csv"), "--no-progress"]
        assert main([*rb, "--out-dir", str(tmp_path / "rep")]) == 0
        tr = ["train-anfis", "--source", "expert", "--epochs", "2", "--no-progress"]
        assert main([*tr, "--out", str(tmp_path / "nets")]) == 0
    finally:
        os.umask(saved)
    modes = _modes(tmp_path)
    kinds = {Path(name).suffix for name in modes}
    assert kinds >= {".json", ".parquet", ".csv", ".png", ".svg", ".pdf", ".txt", ".fis"}
    assert "nets/expert/manifest.json" in modes and "rep/report.txt" in modes
    assert any(name.startswith("runs.parquet.parts/") for name in modes)
    assert {name: m for name, m in modes.items() if m != 0o640} == {}


def _refuse_to_run(monkeypatch) -> None:
    """Make every long step of the commands fail loudly if it is ever reached."""

    def reached(*args, **kwargs):
        raise AssertionError("a long step ran before the output paths were checked")

    monkeypatch.setattr(cli, "run_table1", reached)
    monkeypatch.setattr(cli, "run_sweep", reached)
    monkeypatch.setattr(cli, "available_controllers", reached)
    monkeypatch.setattr(paper_anfis, "train_expert", reached)
    monkeypatch.setattr(paper_anfis, "train_optimised", reached)


@pytest.mark.parametrize(
    ("argv", "bad"),
    [
        (["table1", "--json", "{proc}/t.json"], "{proc}/t.json"),
        (["table1", "--json", "{dir}"], "{dir}"),
        (["table1", "--timeseries", "{file}/ts.parquet"], "{file}/ts.parquet"),
        (["table1", "--figures", "{file}"], "{file}"),
        (["table1", "--figures", "{proc}/figs"], "{proc}/figs"),
        (["table1", "--animate", "{file}"], "{file}"),
        (["table1", "--animate", "{proc}/anim"], "{proc}/anim"),
        (["train-anfis", "--out", "{file}"], "{file}"),
        (["train-anfis", "--out", "{proc}/nets"], "{proc}/nets"),
        (["sweep", "--out", "{proc}/r.parquet"], "{proc}/r.parquet"),
        (["sweep", "--out", "{file}/r.parquet"], "{file}/r.parquet"),
        (["sweep", "--out", "{dir}/blocked.csv"], "{dir}/blocked.csv.parts"),
        (["robustness", "--out-dir", "{file}"], "{file}"),
    ],
)
def test_item5_output_paths_are_checked_before_anything_runs(
    argv, bad, tmp_path, monkeypatch, capsys
) -> None:
    (tmp_path / "a_file").write_text("not a folder")
    (tmp_path / "blocked.csv.parts").write_text("a file where the journal folder goes")
    names = {"proc": "/proc", "dir": str(tmp_path), "file": str(tmp_path / "a_file")}
    _refuse_to_run(monkeypatch)
    assert main([a.format(**names) for a in argv] + ["--no-progress"]) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured.err)
    assert repr(bad.format(**names)) in line  # the user's path ...
    assert ".tmp" not in line  # ... never a temporary file's
    assert captured.out == ""


def test_item5_json_dash_is_standard_output(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["table1", "--t-final", "0.01", "--json", "-", "--no-progress"]) == 0
    assert _strict(capsys.readouterr().out)["scenario"]["case"] == "top"
    assert list(tmp_path.iterdir()) == []  # no file named '-'
    assert main(["table1", "--timeseries", "-", "--no-progress"]) == 2  # Parquet is binary
    assert "give a file name" in _one_error_line(capsys.readouterr().err)


def test_item6_side_json_has_no_top_numbers(tmp_path) -> None:
    for case in ("top", "side"):
        path = tmp_path / f"{case}.json"
        argv = ["table1", "--case", case, "--t-final", "0.01", "--json", str(path)]
        assert main([*argv, "--no-progress"]) == 0
        data = _strict(path.read_text())
        assert data["scenario"]["case"] == case
        if case == "top":  # the published Table 1 (paper, Table 1), tagged with its case
            assert data["paper"]["case"] == "top"
            assert data["paper"]["PID"]["mae"] == list(TABLE1["PID"]["mae"])
        else:  # the paper reports no Table 1 for the side case
            assert data["paper"] is None


def test_item7_table1_figures_carry_the_case(tmp_path, capsys) -> None:
    argv = ["table1", "--case", "side", "--t-final", "0.01", "--no-progress"]
    assert main([*argv, "--figures", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(f"figure{n}_side.{e}" for n in (10, 11) for e in ("png", "svg", "pdf"))
    assert f"wrote {tmp_path / 'figure10_side.pdf'}" in capsys.readouterr().out
    assert main([*argv, "--figures", str(tmp_path), "--figure-formats", "tiff"]) == 2
    assert "figure format must be one of" in _one_error_line(capsys.readouterr().err)


def test_item7_readme_attaches_the_figures_to_the_top_case() -> None:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    line = next(x for x in readme.splitlines() if "--figures" in x)
    assert "top" in line and "figure10_top" in line
    assert not any("--case side" in x and "Figure" in x for x in readme.splitlines())


def test_item8_train_anfis_networks_are_used_by_table1(tmp_path, capsys, arm, tuned) -> None:
    nets = tmp_path / "nets"
    tr = ["train-anfis", "--source", "expert", "--epochs", "1", "--out", str(nets)]
    assert main([*tr]) == 0
    err = capsys.readouterr().err
    assert "3/3" in err  # the progress bar of the three fits, complete
    t1 = ["table1", "--t-final", "0.05", "--anfis-source", "expert", "--no-progress"]
    t1 += ["--engine", "sampled"]  # the oracle below runs the sampled loop
    assert main([*t1, "--anfis-dir", str(nets), "--json", str(tmp_path / "a.json")]) == 0
    assert main([*t1, "--json", str(tmp_path / "b.json")]) == 0
    ours = _strict((tmp_path / "a.json").read_text())["ANFIS-PID"]["mae"]
    shipped = _strict((tmp_path / "b.json").read_text())["ANFIS-PID"]["mae"]
    # Oracle: the same networks loaded by hand through the public API (one epoch of
    # training differs from the shipped hundred, so the columns differ).
    ctrl = hd.paper.controller(
        "ANFIS-PID", arm, tuned=tuned, anfis_source="expert", anfis_data_dir=nets
    )
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    res = hd.simulate(arm, ctrl, ref, t_final=0.05, dt=1e-3, x0=x0, engine="sampled")
    np.testing.assert_allclose(ours, res.metrics().mae, rtol=0, atol=1e-12)
    assert not np.allclose(ours, shipped, rtol=0, atol=1e-12)


def test_item8_retrain_leaves_no_temporary_folder(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(cli, "TrainSettings", lambda: TrainSettings(epochs=1))
    argv = ["table1", "--t-final", "0.01", "--anfis-source", "expert", "--retrain"]
    assert main([*argv, "--no-progress"]) == 0
    assert "retraining" in capsys.readouterr().out
    assert list(tmp_path.glob("hedgedyn_anfis_*")) == []  # the retrained networks are gone


def test_item9_ctrl_c_of_a_sweep_says_what_was_kept_and_resumes(
    tmp_path, monkeypatch, capsys
) -> None:
    out = tmp_path / "runs.parquet"
    argv = ["sweep", "--controllers", "PID", "--families", "step", "--samples", "4"]
    argv += ["--t-final", str(T_SWEEP), "--backend", "inprocess", "--out", str(out)]
    argv += ["--no-progress"]
    real = sweep.simulate
    calls = []

    def ctrl_c_at_the_third_run(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(sweep, "simulate", ctrl_c_at_the_third_run)
    assert main(argv) == 130
    err = capsys.readouterr().err
    parts = sweep.journal_dir(out)
    assert err.strip().splitlines() == [
        f"hedgedyn sweep: interrupted: 2 of 4 runs kept in {str(parts)!r}; run the same "
        "command again to resume (the kept runs are not redone)"
    ]
    calls.clear()
    monkeypatch.setattr(sweep, "simulate", lambda *a, **k: calls.append(1) or real(*a, **k))
    assert main(argv) == 0
    assert len(calls) == 2  # only the two runs that were not kept
    assert "4 runs (0 failed)" in capsys.readouterr().out


def test_item9_ctrl_c_and_sigterm_of_table1(monkeypatch, capsys) -> None:
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "run_table1", interrupted)
    assert main(["table1", "--no-progress"]) == 130
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        "hedgedyn table1: interrupted; nothing was written (the outputs are written at the end); "
        "run the same command again to start over"
    ]

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends
        raise AssertionError("SIGTERM was not handled")

    monkeypatch.setattr(cli, "run_table1", terminated)
    assert main(["table1", "--no-progress"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err.startswith("hedgedyn table1: terminated;")
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored


def _help(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    return _flat(capsys.readouterr().out)


def test_item14_help_shows_defaults_and_explains_every_option(capsys) -> None:
    text = _help(["sweep"], capsys)
    assert "--samples SAMPLES scenarios per family (default: 8)" in text
    assert "--seed SEED seed of the sampling and noise (default: 0)" in text
    assert "--backend {inprocess,process,dask} where the runs execute" in text
    assert "(default: process)" in text and "(default: None)" not in text
    text = _help(["train-anfis"], capsys)
    assert "hedgedyn/anfis/data" not in text
    assert "(default: anfis_networks)" in text
    assert f"--epochs EPOCHS hybrid-learning epochs (default: {TrainSettings().epochs})" in text
    assert "--no-progress no progress bars" in text and "(default: False)" not in text


def test_item14_bad_option_values_are_one_line_errors(tmp_path, capsys) -> None:
    argv = ["train-anfis", "--source", "expert", "--out", str(tmp_path), "--epochs", "0"]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "epochs must be a positive integer" in _one_error_line(captured.err)
    sw = ["sweep", "--out", str(tmp_path / "r.csv"), "--t-final", str(T_SWEEP), "--no-progress"]
    assert main([*sw, "--backend", "inprocess", "--workers", "2"]) == 2
    assert "needs --backend process or dask" in _one_error_line(capsys.readouterr().err)
    assert main([*sw, "--samples", "-1", "--controllers", "PID"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "samples must be a positive integer" in line and "got -1" in line


def test_item14_one_run_is_one_run(tmp_path, capsys) -> None:
    argv = ["sweep", "--controllers", "PID", "--families", "nominal", "--t-final", str(T_SWEEP)]
    argv += ["--backend", "inprocess", "--out", str(tmp_path / "r.csv"), "--no-progress"]
    assert main(argv) == 0
    assert f"1 run (0 failed) written to {tmp_path / 'r.csv'}" in capsys.readouterr().out


def test_item15_timeseries_is_the_runs_tidy_frames(tmp_path, capsys, arm, tuned) -> None:
    path = tmp_path / "ts.parquet"
    argv = ["table1", "--t-final", "0.05", "--timeseries", str(path), "--no-progress"]
    assert main(argv) == 0
    assert f"wrote {path}" in capsys.readouterr().out
    df = pd.read_parquet(path)
    assert list(df.columns) == ["controller", "t", "signal", "joint", "value", "unit"]
    assert list(df["controller"].cat.categories) == ["PID", "FPID", "ANFIS-PID"]
    assert df.attrs["case"] == "top" and df.attrs["units"]["q"] == "rad"
    # Oracle: the PID loop by hand (as the JSON test); IDAS at rtol 1e-6.
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    truth = closed_loop_by_hand(arm, tuned.gains.as_array(), ref, x0, 0.05)
    q = df[(df["controller"] == "PID") & (df["signal"] == "q")]
    assert set(q["unit"]) == {"rad"}
    wide = q.pivot(index="t", columns="joint", values="value")
    np.testing.assert_allclose(wide.index, truth.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(wide.to_numpy(), truth.x[:, :4], rtol=0, atol=1e-6)


# ---------------------------------------------------------------------------- issue 20, item 3
def _linear_study(u):
    # a stand-in for sensitivity.evaluate with known indices: y = 4 u1 + 2 u2 in every column
    from hedgedyn.studies import sensitivity

    return np.full(len(sensitivity.OUTPUTS), 4.0 * u[0] + 2.0 * u[1])


def test_sensitivity_writes_the_report_with_intervals(tmp_path, capsys, monkeypatch) -> None:
    from hedgedyn.studies import sensitivity

    monkeypatch.setattr(sensitivity, "evaluate", lambda u, **kw: _linear_study(u))
    argv = ["sensitivity", "--morris-r", "2", "--sobol-samples", "64", "--top", "3"]
    argv += ["--backend", "inprocess", "--num-resamples", "20", "--conf-level", "0.9"]
    assert main([*argv, "--out-dir", str(tmp_path / "s"), "--no-progress"]) == 0
    out = capsys.readouterr()
    assert "90 % bootstrap intervals (20 resamples)" in out.out
    assert "346 plant evaluations" in out.err  # 2 (12 + 1) Morris + 64 (3 + 2) Saltelli
    data = _strict((tmp_path / "s" / "sensitivity.json").read_text())
    assert data["sobol"]["N"] == 64 and data["sobol"]["conf_level"] == 0.9
    # u1 and u2 move y, the third factor of the Sobol stage does not: resolved, resolved, not
    sob = data["sobol"]
    resolved = {f: r[0] for f, r in zip(sob["factors"], sob["S1_resolved"], strict=True)}
    names = [f.name for f in sensitivity.FACTORS]
    assert resolved[names[0]] and resolved[names[1]]
    assert not any(v for k, v in resolved.items() if k not in names[:2])


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--sobol-samples", "500"], "power of 2"),
        (["--top", "13"], "--top must be"),
        (["--morris-r", "1"], "--morris-r must be"),
        (["--conf-level", "1.5"], "--conf-level must"),
        (["--num-resamples", "1"], "--num-resamples must"),
        (["--workers", "0"], "workers"),
        (["--workers", "2", "--backend", "inprocess"], "needs --backend process or dask"),
        (["--batch-size", "0"], "--batch-size must be a positive integer, got 0"),
        (["--scheduler", "tcp://h:1"], "needs backend='dask'"),
        (["--t-final", "-1"], "--t-final"),
    ],
)
def test_sensitivity_checks_its_arguments_before_running(
    extra, match, tmp_path, capsys, monkeypatch
) -> None:
    from hedgedyn.studies import sensitivity

    def reached(*args, **kwargs):
        raise AssertionError("a plant was evaluated before the arguments were checked")

    monkeypatch.setattr(sensitivity, "evaluate", reached)
    monkeypatch.setattr(sensitivity, "morris_screening", reached)
    argv = ["sensitivity", "--out-dir", str(tmp_path / "s"), "--no-progress", *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("hedgedyn: error:") and match in err


# ---------------------------------------------------------------------------- issue 21
def test_item3_json_stdout_is_only_json(capsys, monkeypatch) -> None:
    # a real run: stdout parses as JSON from its first character; the table is on stderr
    assert main(["table1", "--t-final", "0.01", "--json", "-", "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["scenario"]["case"] == "top"
    assert "Table 1" in captured.err and "Table 1" not in captured.out
    # without --json -, the table stays on stdout
    assert main(["table1", "--t-final", "0.01", "--no-progress"]) == 0
    assert "Table 1" in capsys.readouterr().out
    # calibrate and table1 --extended: their studies replaced by stand-ins (minutes each);
    # what is tested is where the CLI sends the report and the JSON
    from hedgedyn.paper import calibration

    monkeypatch.setattr(calibration, "calibration_study", lambda **kw: "study")
    monkeypatch.setattr(calibration, "format_report", lambda study: "HUMAN REPORT")
    monkeypatch.setattr(calibration, "to_json", lambda study: {"study": study})
    assert main(["calibrate", "--quick", "--json", "-"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out) == {"study": "study"} and "HUMAN REPORT" in captured.err

    class Done:
        failed = False

    for name in ("run_extended", "run_model_error"):
        monkeypatch.setattr(cli, name, lambda *a, **k: Done())
    for name in ("format_extended", "format_model_error"):
        monkeypatch.setattr(cli, name, lambda table: "HUMAN TABLE")
    for name in ("extended_to_json", "model_error_to_json"):
        monkeypatch.setattr(cli, name, lambda table: {"n": 1})
    assert main(["table1", "--extended", "--json", "-", "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out) == {"model_error": {"n": 1}, "table1_extended": {"n": 1}}
    assert "HUMAN TABLE" in captured.err


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["sensitivity", "--t-final", "-1"], "--t-final must be a positive time"),
        (["sensitivity", "--t-final", "1e-9"], "shorter than one sample"),
        (["sensitivity", "--t-final", "1e9"], "more than the limit"),
        (["sensitivity", "--t-final", "0.0015"], "not a whole number of samples"),
        (["sensitivity", "--sobol-n", "3"], "--sobol-n must be 0 (no Sobol stage) or a power"),
        (["sensitivity", "--sobol-n", "-4"], "--sobol-n must be"),
        (["sensitivity", "--top", "0"], "--top must be an integer in 1..12"),
        (["sensitivity", "--morris-r", "0"], "--morris-r must be"),
        (["sensitivity", "--seed", "-1"], "--seed must be a non-negative integer"),
        (["sensitivity", "--workers", "0"], "--workers must be"),
        (["sweep", "--out", "{tmp}/r.parquet", "--seed", "-1"], "seed must be a non-negative"),
        (["sweep", "--out", "{tmp}/r.parquet", "--samples", "0"], "samples must be a positive"),
        (["sweep", "--out", "{tmp}/r.parquet", "--t-final", "1e9"], "more than the limit"),
        (["sweep", "--out", "{tmp}/r.parquet", "--families", "step,foo"], "unknown perturbation"),
        (["sweep", "--out", "{tmp}/r.parquet", "--controllers", "PID,foo"], "unknown controller"),
        (["robustness", "--out-dir", "{tmp}/rep", "--seed", "-1"], "seed must be a non-negative"),
        (["robustness", "--out-dir", "{tmp}/rep", "--t-final", "0"], "t_final must be positive"),
        (["train-anfis", "--out", "{tmp}/nets", "--epochs", "0"], "epochs must be a positive"),
        (["train-anfis", "--out", "{tmp}/nets", "--seed", "-1"], "seed must be a non-negative"),
        (["table1", "--nmpc", "all"], "--nmpc all needs --extended"),
    ],
)
def test_item4_every_option_is_checked_before_any_work(
    argv, match, tmp_path, monkeypatch, capsys
) -> None:
    from hedgedyn.paper import table1
    from hedgedyn.studies import perturbations, sensitivity

    def reached(*args, **kwargs):
        raise AssertionError("work started before every option was checked")

    _refuse_to_run(monkeypatch)
    for module, name in [
        (sensitivity, "evaluate"),
        (sensitivity, "morris_screening"),
        (sweep, "sample_family"),
        (perturbations, "sample_family"),
        (table1, "run_table1"),
    ]:
        monkeypatch.setattr(module, name, reached)
    argv = [a.format(tmp=tmp_path) for a in argv]
    if argv[0] == "sensitivity":
        argv += ["--out-dir", str(tmp_path / "s")]
    t0 = time.perf_counter()
    assert main([*argv, "--no-progress"]) == 2
    assert time.perf_counter() - t0 < 1.0  # the imports done, checking takes milliseconds
    captured = capsys.readouterr()
    assert match in _one_error_line(captured.err) and captured.out == ""
    assert list(tmp_path.iterdir()) == []  # nothing written, no folder made


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["table1", "--json", "{tmp}/nonexistent/dir/t.json"], "{tmp}/nonexistent/dir"),
        (["table1", "--timeseries", "{tmp}/no/t.parquet"], "{tmp}/no"),
        (["table1", "--figures", "{tmp}/no/figs"], "{tmp}/no"),
        (["calibrate", "--json", "{tmp}/no/c.json"], "{tmp}/no"),
        (["sweep", "--out", "{tmp}/no/r.parquet"], "{tmp}/no"),
        (["robustness", "--out-dir", "{tmp}/no/rep"], "{tmp}/no"),
        (["sensitivity", "--out-dir", "{tmp}/no/sens"], "{tmp}/no"),
        (["train-anfis", "--out", "{tmp}/no/nets"], "{tmp}/no"),
    ],
)
def test_item6_a_missing_output_folder_is_an_error_naming_it(
    argv, named, tmp_path, monkeypatch, capsys
) -> None:
    from hedgedyn.paper import calibration

    _refuse_to_run(monkeypatch)
    monkeypatch.setattr(calibration, "calibration_study", lambda **kw: 1 / 0)
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert main([*argv, "--no-progress"] if argv[0] != "calibrate" else argv) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert repr(named.format(tmp=tmp_path)) in line and "does not exist" in line
    assert list(tmp_path.iterdir()) == []  # no folder created


def test_item6_an_output_folder_option_creates_that_one_folder(tmp_path, capsys) -> None:
    # the figures folder does not exist, its parent does: made, and the figures written in it
    argv = ["table1", "--t-final", "0.01", "--figures", str(tmp_path / "figs")]
    assert main([*argv, "--figure-formats", "png", "--no-progress"]) == 0
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == [
        "figure10_top.png",
        "figure11_top.png",
    ]


def _corrupt_inputs(tmp: Path) -> dict[str, Path]:
    """Input files a new user may hand a command by mistake, by name."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng(0)
    files = {
        "random.parquet": rng.bytes(100),
        "truncated.parquet": b"PAR1garbagePAR1",
        "binary.csv": rng.bytes(300),
        "header.csv": b"a,b\n1,2\n",
        "empty.csv": b"",
    }
    out = {}
    for name, data in files.items():
        (tmp / name).write_bytes(data)
        out[name] = tmp / name
    pq.write_table(pa.table({"a": [1]}), tmp / "other.parquet")
    out["other.parquet"] = tmp / "other.parquet"
    (tmp / "folder.parquet").mkdir()
    out["folder.parquet"] = tmp / "folder.parquet"
    out["missing.parquet"] = tmp / "missing.parquet"
    return out


def _broken_networks(tmp: Path, how: str) -> Path:
    import shutil

    root = tmp / f"nets_{how}"
    shutil.copytree(paper_anfis.default_data_dir(), root)
    folder = root / "optimised_top"
    manifest = folder / "manifest.json"
    first = folder / json.loads(manifest.read_text())["networks"][0][0]
    if how == "network-json":
        first.write_text("{bad")
    elif how == "network-missing":
        first.unlink()
    elif how == "network-format":
        first.write_text('{"format": "x"}')
    elif how in ("manifest-networks", "manifest-no-networks"):
        data = json.loads(manifest.read_text())
        if how == "manifest-networks":
            data["networks"] = 5
        else:
            del data["networks"]
        manifest.write_text(json.dumps(data))
    elif how == "manifest-json":
        manifest.write_bytes(b"\x00\x01")
    return root


@pytest.mark.parametrize(
    "name",
    [
        "random.parquet",
        "truncated.parquet",
        "binary.csv",
        "header.csv",
        "empty.csv",
        "other.parquet",
        "folder.parquet",
        "missing.parquet",
    ],
)
def test_item5_every_input_file_gets_one_line_naming_it(name, tmp_path, capsys) -> None:
    path = _corrupt_inputs(tmp_path)[name]
    argv = ["robustness", "--results", str(path), "--out-dir", str(tmp_path / "rep")]
    assert main(argv) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured.err)
    assert repr(str(path)) in line and line.isprintable() and len(line) < 400
    assert not (tmp_path / "rep").exists()  # nothing written for a bad input


@pytest.mark.parametrize(
    "how",
    [
        "network-json",
        "network-missing",
        "network-format",
        "manifest-networks",
        "manifest-no-networks",
        "manifest-json",
    ],
)
def test_item5_a_broken_anfis_dir_is_one_line_naming_the_file(how, tmp_path, capsys) -> None:
    root = _broken_networks(tmp_path, how)
    argv = ["table1", "--t-final", "0.01", "--anfis-dir", str(root), "--no-progress"]
    assert main(argv) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert str(root / "optimised_top") in line


def test_item9_table1_names_the_networks_folder_it_loaded(tmp_path, capsys) -> None:
    import shutil

    nets = tmp_path / "nets"
    shutil.copytree(paper_anfis.default_data_dir(), nets)
    argv = ["table1", "--t-final", "0.01", "--no-progress", "--json", str(tmp_path / "t.json")]
    assert main([*argv, "--anfis-dir", str(nets)]) == 0
    out = " ".join(capsys.readouterr().out.split())  # a long line is wrapped at 100 columns
    folder = str(nets / "optimised_top")
    assert f"ANFIS-PID networks: loaded from {folder!r}, trained on the 'optimised'" in out
    assert _strict((tmp_path / "t.json").read_text())["parameters"]["anfis_networks"] == folder
    assert main(argv) == 0  # the shipped ones
    assert "ANFIS-PID networks: the ones shipped with hedgedyn" in capsys.readouterr().out


@pytest.mark.parametrize("nmpc", ["all", "none", "table"])
def test_item9_nmpc_without_extended_is_refused(nmpc, monkeypatch, capsys) -> None:
    _refuse_to_run(monkeypatch)
    assert main(["table1", "--nmpc", nmpc, "--no-progress"]) == 2
    assert f"--nmpc {nmpc} needs --extended" in _one_error_line(capsys.readouterr().err)


def _stiff_params_file(tmp: Path) -> Path:
    """The shipped parameter file with a bulk modulus of 1.3 GPa (inside its range)."""
    from hedgedyn.params import default_params_path

    text = default_params_path().read_text()
    edited = text.replace("bulk_modulus = { value = 690000000.0", "bulk_modulus = { value = 1.3e9")
    assert edited != text
    path = tmp / "stiff.toml"
    path.write_text(edited)
    return path


def test_item7_sweep_and_robustness_take_a_users_plant(tmp_path, capsys) -> None:
    from hedgedyn.params import load_params

    params = _stiff_params_file(tmp_path)
    argv = ["--controllers", "PID", "--families", "nominal", "--samples", "1"]
    argv += ["--t-final", "0.05", "--backend", "inprocess", "--no-progress"]
    out_user, out_default = tmp_path / "user.parquet", tmp_path / "default.parquet"
    assert main(["sweep", *argv, "--out", str(out_user), "--params", str(params)]) == 0
    assert main(["sweep", *argv, "--out", str(out_default)]) == 0
    user = sweep.read_table(out_user).to_pylist()[0]
    default = sweep.read_table(out_default).to_pylist()[0]
    assert user["success"] and user["params"].startswith(f"{params} (sha256 ")
    assert (user["cylinder_model"], user["valve_model"]) == ("load-pressure", "linear")
    assert default["params"] == "" and user["run_id"] != default["run_id"]
    # Oracle: the user's plant by hand through the public API, the PID tuned on it
    arm = hd.HydraulicArm.default(params=load_params(params))
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    res = hd.simulate(arm, hd.paper.controller("PID", arm), ref, t_final=0.05, x0=x0, engine="rk4")
    mae = [user[f"mae_{j}"] for j in range(1, 5)]
    np.testing.assert_allclose(mae, res.metrics().mae, rtol=1e-9, atol=1e-12)
    assert not np.allclose(mae, [default[f"mae_{j}"] for j in range(1, 5)], rtol=1e-6, atol=0)
    # robustness runs the same sweep on the same plant
    rep = tmp_path / "rep"
    assert main(["robustness", *argv, "--out-dir", str(rep), "--params", str(params)]) == 0
    again = sweep.read_table(rep / "runs.parquet").to_pylist()[0]
    assert again["run_id"] == user["run_id"] and again["mae_2"] == user["mae_2"]


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--params", "{tmp}/missing.toml"], "no parameter file '{tmp}/missing.toml'"),
        (["--params", "{tmp}/bad.toml"], "parameter file '{tmp}/bad.toml' is not a valid TOML"),
        (
            ["--params", "{tmp}/wide.toml"],
            "outside its declared range [500000000.0, 1400000000.0] (the range of the "
            "parameter file); pass --allow-outside-range",
        ),
        (["--cylinder-model", "two-chamber", "--valve-model", "linear"], "needs valve_model"),
    ],
)
def test_item7_a_bad_plant_option_is_one_line_before_any_run(
    extra, match, tmp_path, monkeypatch, capsys
) -> None:
    (tmp_path / "bad.toml").write_text("[supply\n")
    text = _stiff_params_file(tmp_path).read_text()
    (tmp_path / "wide.toml").write_text(text.replace("value = 1.3e9", "value = 3e9"))
    _refuse_to_run(monkeypatch)
    extra = [a.format(tmp=tmp_path) for a in extra]
    for cmd in (["sweep", "--out", str(tmp_path / "r.parquet")], ["robustness"]):
        if cmd[0] == "robustness":
            cmd += ["--out-dir", str(tmp_path / "rep")]
        assert main([*cmd, *extra, "--no-progress"]) == 2
        assert match.format(tmp=tmp_path) in _one_error_line(capsys.readouterr().err)


def test_item7_allow_outside_range_accepts_the_value_with_a_warning(tmp_path, monkeypatch) -> None:
    from hedgedyn.errors import HedgedynWarning

    text = _stiff_params_file(tmp_path).read_text()
    (tmp_path / "wide.toml").write_text(text.replace("value = 1.3e9", "value = 3e9"))
    _refuse_to_run(monkeypatch)  # the checks pass: the first long step is reached
    argv = ["sweep", "--out", str(tmp_path / "r.parquet"), "--params", str(tmp_path / "wide.toml")]
    with (
        pytest.warns(HedgedynWarning, match="supply.bulk_modulus = 3000000000.0 lies outside"),
        pytest.raises(AssertionError, match="a long step ran"),
    ):
        main([*argv, "--allow-outside-range", "--no-progress"])


# ---------------------------------------------------------------- Ctrl-C at any moment
def _signal_at(argv: list[str], offset: float, sig: int, cwd: Path, env: dict) -> tuple:
    """Run ``python -m hedgedyn ARGV`` in its own process group, send ``sig`` to the group
    (as a terminal's Ctrl-C reaches every process of the job, the C compiler included)
    ``offset`` s after the start; return (exit status, stderr, seconds from signal to exit)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "hedgedyn", *argv],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    time.sleep(offset)
    sent = time.perf_counter()
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, time.perf_counter() - sent


def _child_env(tmp_path: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(hd.__file__).parents[1])
    env["OMP_NUM_THREADS"] = "1"
    env["HEDGEDYN_JIT_CACHE"] = str(tmp_path / "jit")  # cold: the compilers run
    return env


def _assert_clean_interrupt(code, err, late, sig, command, outputs) -> None:
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert code == 128 + sig, (code, err[-2000:])
    assert "Traceback" not in err and "failed" not in err.lower(), err[-2000:]
    assert lines and lines[-1].startswith("hedgedyn"), err[-2000:]
    word = "terminated" if sig == signal.SIGTERM else "interrupted"
    assert word in lines[-1], lines[-1]
    if command not in lines[-1]:  # only while the package was still being imported
        assert "while starting" in lines[-1], lines[-1]
    assert "run the same command again" in lines[-1], lines[-1]  # how to resume
    # one second asked; typically 0.01-0.04 s. A single long C call (building an integrator,
    # generating C) is not interrupted in its middle: 1.6 s was seen once on a loaded machine
    assert late < 2.0, (late, err[-500:])
    for path in outputs:
        assert not path.exists(), f"{path} was written by an interrupted run"


# offsets: importing the package (~1 s), building and compiling the plant's and the
# controllers' loops (cold JIT cache), tuning, the IDAS runs of the sampled engine
@pytest.mark.timeout(120)
@pytest.mark.parametrize("offset", [0.8, 1.6, 2.6, 4.0, 6.0])
def test_item1_ctrl_c_stops_table1_sampled_at_any_moment(tmp_path, offset) -> None:
    out = tmp_path / "ix.json"
    argv = ["table1", "--engine", "sampled", "--json", str(out), "--no-progress"]
    code, err, late = _signal_at(argv, offset, signal.SIGINT, tmp_path, _child_env(tmp_path))
    _assert_clean_interrupt(code, err, late, signal.SIGINT, "table1", [out])


@pytest.mark.timeout(120)
@pytest.mark.parametrize(("offset", "sig"), [(3.0, signal.SIGINT), (5.0, signal.SIGTERM)])
def test_item1_ctrl_c_and_sigterm_stop_sensitivity(tmp_path, offset, sig) -> None:
    out = tmp_path / "sens"
    argv = ["sensitivity", "--morris-r", "2", "--sobol-n", "0", "--t-final", "0.2"]
    argv += ["--tuning", "nominal", "--backend", "inprocess", "--out-dir", str(out)]
    code, err, late = _signal_at(
        [*argv, "--no-progress"], offset, sig, tmp_path, _child_env(tmp_path)
    )
    _assert_clean_interrupt(code, err, late, sig, "sensitivity", [out])


@pytest.mark.timeout(120)
@pytest.mark.parametrize("offset", [1.6, 2.3])
def test_item1_ctrl_c_stops_sweep(tmp_path, offset) -> None:
    out = tmp_path / "sw.parquet"
    argv = ["sweep", "--controllers", "PID", "--families", "step", "--samples", "4"]
    argv += ["--t-final", "0.5", "--backend", "inprocess", "--out", str(out), "--no-progress"]
    code, err, late = _signal_at(argv, offset, signal.SIGINT, tmp_path, _child_env(tmp_path))
    if code == 0:  # it finished first (a fast machine): then it wrote everything
        assert out.exists() and "Traceback" not in err
        return
    _assert_clean_interrupt(code, err, late, signal.SIGINT, "sweep", [out])


def test_item1_cli_error_after_an_interrupt_is_the_interrupt(monkeypatch, capsys) -> None:
    # native code that swallowed a Ctrl-C into an error (a SystemError, a failed run): the
    # command reports the interrupt, not the error, and writes nothing
    def swallowed(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        except KeyboardInterrupt:
            pass  # what CasADi's signal check does: the exception is dropped ...
        raise SystemError("DM.__array__ returned a result with an exception set")  # ... and

    monkeypatch.setattr(cli, "run_table1", swallowed)
    assert main(["table1", "--no-progress"]) == 130
    assert "interrupted" in capsys.readouterr().err


_IMPORT_CHILD = textwrap.dedent(
    """
    import importlib, sys
    from importlib.abc import MetaPathFinder

    module, which = sys.argv[1], sys.argv[2]

    class CtrlC(MetaPathFinder):  # Ctrl-C exactly while the module named is being imported
        def find_spec(self, name, path=None, target=None):
            if name == module:
                raise KeyboardInterrupt
            return None

    sys.argv = ["/usr/local/bin/hedgedyn" if which == "script" else "x.py", "table1"]
    sys.meta_path.insert(0, CtrlC())
    # what the console script does: import the entry point, call it
    importlib.import_module("hedgedyn.__main__").run()
    """
)


@pytest.mark.parametrize("module", ["casadi", "hedgedyn.plant", "hedgedyn.studies.sweep"])
def test_item1_ctrl_c_while_the_command_imports_its_modules(module) -> None:
    env = dict(os.environ, PYTHONPATH=str(Path(hd.__file__).parents[1]))
    run = [sys.executable, "-c", _IMPORT_CHILD, module]
    proc = subprocess.run([*run, "script"], capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert proc.stderr == (
        "hedgedyn: interrupted while starting; nothing was written; run the same command again "
        "to start over\n"
    )
    # a script importing hedgedyn gets the KeyboardInterrupt itself
    proc = subprocess.run([*run, "library"], capture_output=True, text=True, env=env, timeout=60)
    assert proc.stderr.rstrip().endswith("KeyboardInterrupt"), proc.stderr[-2000:]


def test_item1_console_script_is_the_guarded_entry_point() -> None:
    import tomllib

    project = tomllib.loads((Path(hd.__file__).parents[1] / "pyproject.toml").read_text())
    assert project["project"]["scripts"]["hedgedyn"] == "hedgedyn.__main__:run"
