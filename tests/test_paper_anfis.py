"""Tests of Table 1's ANFIS-PID: the shipped networks and their training (hedgedyn/paper/anfis.py).

Oracles: the Mamdani FIS itself on fresh random points (the expert source imitates it), the
manifest's own optimisation result refitted (the optimised source), each network's
:meth:`Anfis.predict` and the fuzzy PID's quantisation for the schedule, MATLAB-format
``.fis`` exports read back, and the sampled closed loop computed by hand
(:func:`conftest.closed_loop_by_hand`) for the controller on the arm.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import closed_loop_by_hand, raises

import hedgedyn as hd
from hedgedyn.anfis import Anfis
from hedgedyn.control import PID
from hedgedyn.control import anfis_pid as apid
from hedgedyn.control.fuzzy_pid import FuzzyGainScheduler, fuzzy_pid_fis
from hedgedyn.control.tuning import Tuned
from hedgedyn.errors import HedgedynWarning
from hedgedyn.fuzzy import read_fis, write_fis
from hedgedyn.paper import anfis as panfis

SETTINGS = apid.TrainSettings()


def _shipped(source: str, case: str = "top"):
    return apid.load_networks(panfis.default_data_dir() / apid.source_folder(source, case))


@pytest.fixture(scope="module")
def expert() -> tuple[list[list[Anfis]], dict]:
    return _shipped("expert")


@pytest.fixture(scope="module")
def optimised() -> tuple[list[list[Anfis]], dict]:
    return _shipped("optimised", "top")


# ---------------------------------------------------------------- shipped networks

#: The shipped networks were trained for the base gains in their manifest; today's tuning must
#: give those gains within this. The tuner's Nelder-Mead optimum moves with the last bits of
#: the plant's arithmetic: when the plant's parameters became inputs of its functions (other
#: rounding in the linearisation), joint 2's ki and kd moved by 7e-6 (top) and 2.8e-5 (side)
#: relative. A network's inputs scale with the gains, so such a change is far below its fit.
GAIN_RTOL = 1e-4


def test_expert_networks_reproduce_the_fis_surfaces(expert) -> None:
    """Oracle: the Mamdani FIS itself, on fresh random points (not the training data)."""
    nets, manifest = expert
    fis = fuzzy_pid_fis()
    X = np.random.default_rng(12345).uniform([-6, -3], [6, 3], size=(2000, 2))
    Y = fis.evaluate(X)
    for k, name in enumerate(apid.OUTPUTS):
        rmse = np.sqrt(np.mean((nets[0][k].predict(X) - Y[:, k]) ** 2))
        stated = manifest["fit"][name]["validation_rmse"]
        # fresh points of the same uniform distribution: within 15 % of the stated RMSE
        assert rmse <= 1.15 * stated, (name, rmse, stated)
        # and the fit is far below the universe: < 1.5 % of its half width (3, 0.03, 0.6)
        assert stated < 0.015 * apid.EXPERT_BOUNDS[k][1]


@pytest.mark.parametrize("case", hd.paper.CASES)
def test_every_case_has_its_optimised_networks(case, arm, tuned, tuned_side) -> None:
    nets, manifest = _shipped("optimised", case)
    assert manifest["case"] == case and len(nets) == 4
    t = tuned if case == "top" else tuned_side
    np.testing.assert_allclose(manifest["base_gains"], t.gains.as_array(), rtol=GAIN_RTOL)
    np.testing.assert_allclose(manifest["e_max"], t.e_max, rtol=GAIN_RTOL)
    np.testing.assert_allclose(manifest["ec_max"], t.ec_max, rtol=GAIN_RTOL)


def test_optimised_fit_step_reproduces_the_shipped_networks(arm, tuned, optimised) -> None:
    """Reduced provenance check (the full optimisation takes ~3 min): the fitting step from
    the manifest's optimised tables reproduces the shipped networks, the tables respect the
    stated bounds, and the manifest was made with the default settings for these gains."""
    nets, manifest = optimised
    assert manifest["settings"] == SETTINGS.as_dict()
    np.testing.assert_allclose(manifest["base_gains"], tuned.gains.as_array(), rtol=GAIN_RTOL)
    np.testing.assert_allclose(manifest["e_max"], tuned.e_max, rtol=GAIN_RTOL)
    o = manifest["optimisation"]
    sched = apid.OptimisedSchedule(
        tables=np.array(o["tables"]),
        rho=np.array(o["rho"]),
        bounds=np.array(o["bounds"]),
        iae_base=np.array(o["iae_base"]),
        iae_optimised=np.array(o["iae_optimised"]),
        iterations=tuple(o["iterations"]),
        messages=tuple(o["messages"]),
    )
    bounds = sched.bounds[:, None, :]
    assert np.all(np.abs(sched.tables) <= bounds * (1 + 1e-12))
    assert np.all(sched.iae_optimised <= sched.iae_base)
    fresh, _ = panfis.train_optimised(arm, "top", SETTINGS, tuned=tuned, schedule=sched)
    X = np.random.default_rng(3).uniform([-6, -3], [6, 3], size=(300, 2))
    for j in range(4):
        for k in range(3):
            scale = sched.bounds[j, k]
            np.testing.assert_allclose(
                fresh[j][k].predict(X), nets[j][k].predict(X), atol=1e-9 * scale
            )


def test_shipped_fis_export_evaluates_identically(tmp_path, expert, optimised) -> None:
    X = np.random.default_rng(4).uniform([-6, -3], [6, 3], size=(200, 2))
    for net in (expert[0][0][0], optimised[0][2][1]):
        path = tmp_path / "net.fis"
        write_fis(net.to_fis(), path)
        np.testing.assert_allclose(
            read_fis(path).evaluate(X).ravel(), net.predict(X), rtol=1e-12, atol=1e-12
        )
    shipped = panfis.default_data_dir() / "expert" / "dKp.fis"
    np.testing.assert_allclose(
        read_fis(shipped).evaluate(X).ravel(), expert[0][0][0].predict(X), rtol=0, atol=1e-12
    )


# ---------------------------------------------------------------- the schedule of Table 1


@pytest.mark.parametrize("source", apid.SOURCES)
def test_schedule_equals_per_joint_network_evaluation(arm, tuned, source) -> None:
    sched = panfis.anfis_pid_schedule(arm, case="top", tuned=tuned, source=source)
    assert sched.source == source
    nets, manifest = _shipped(source, "top")
    rows = nets * 4 if source == "expert" else nets
    bounds = np.broadcast_to(np.array(manifest["bounds"]), (4, 3, 2))
    ref_q = FuzzyGainScheduler.from_error_bounds(tuned.e_max, tuned.ec_max)
    rng = np.random.default_rng(1)
    for _ in range(20):
        e = rng.normal(0, 1, 4) * tuned.e_max
        ec = rng.normal(0, 1, 4) * tuned.ec_max
        dk = sched(e, ec)
        assert dk.shape == (3, 4)
        Q = ref_q.quantise(e, ec)  # the FPID's quantisation is the oracle
        np.testing.assert_allclose(sched.quantise(e, ec), Q, rtol=1e-15, atol=0)
        for j in range(4):
            for k in range(3):
                want = np.clip(rows[j][k].predict(Q[j]), *bounds[j, k])
                assert dk[k, j] == pytest.approx(want, rel=1e-12, abs=1e-15 * bounds[j, k, 1])
        np.testing.assert_array_equal(sched(e, ec), dk)  # deterministic


def test_expert_schedule_is_shared_across_joints(arm, tuned) -> None:
    sched = panfis.anfis_pid_schedule(arm, case="top", tuned=tuned, source="expert")
    Q = np.array([[1.5, -0.7]] * 4)
    dk = sched.increments(Q)
    np.testing.assert_array_equal(dk, np.repeat(dk[:, :1], 4, axis=1))


def test_bad_names_and_folders_raise(arm, tuned, tmp_path) -> None:
    with raises(ValueError, match="source must be one of"):
        panfis.anfis_pid_schedule(arm, tuned=tuned, source="oracle")
    with raises(ValueError, match="case must be one of"):
        panfis.anfis_pid_schedule(arm, case="bottom", tuned=tuned, source="expert")
    with raises(FileNotFoundError, match="train-anfis"):
        panfis.anfis_pid_schedule(arm, tuned=tuned, source="expert", data_dir=tmp_path / "none")
    with raises(ValueError, match="case must be one of"):
        panfis.train_optimised(arm, "bottom")
    with raises(ValueError, match="source must be one of"):
        panfis.train_networks(tmp_path, sources=("oracle",))


def test_other_base_gains_warn(arm, tuned) -> None:
    other = Tuned(
        gains=tuned.gains.__class__(*(2 * tuned.gains.as_array())),
        details=tuned.details,
        e_max=tuned.e_max,
        ec_max=tuned.ec_max,
    )
    with pytest.warns(HedgedynWarning, match="other base gains"):
        panfis.anfis_pid_schedule(arm, tuned=other, source="optimised")


# ---------------------------------------------------------------- on the arm


def test_anfis_pid_closed_loop_equals_the_loop_by_hand(arm, tuned) -> None:
    ref = hd.paper.reference("top")
    x0 = hd.paper.initial_state("top", arm)
    runs = []
    for _ in range(2):
        ctrl = hd.paper.controller("ANFIS-PID", arm, case="top", tuned=tuned)
        assert isinstance(ctrl, PID) and ctrl.schedule.source == panfis.DEFAULT_SOURCE
        runs.append(hd.simulate(arm, ctrl, ref, t_final=0.3, dt=hd.paper.DT, x0=x0))
    # Repeatable (the controller is reset by the engine; no state survives a run).
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    np.testing.assert_array_equal(runs[0].u, runs[1].u)
    # Oracle: the loop by hand with the same schedule (checked against Anfis.predict above).
    sched = panfis.anfis_pid_schedule(arm, case="top", tuned=tuned)
    truth = closed_loop_by_hand(arm, tuned.gains.as_array(), ref, x0, 0.3, schedule=sched)
    # IDAS at its default rtol 1e-6 against DOP853 at 1e-10: 1.1e-6 rad was measured for the
    # fixed-gain PID over 0.3 s; the schedule reads ec = de/dt, which amplifies that by the
    # slope of the surfaces, so 1e-5 rad (and 2 % of the increments' range in the gains).
    assert np.max(np.abs(runs[0].q - truth.q)) < 1e-5
    np.testing.assert_allclose(runs[0].gains, truth.gains, rtol=1e-3, atol=0.02)
    m = runs[0].metrics()
    assert np.all(np.isfinite(m.mae)) and np.all(np.isfinite(m.rmse))
    # the tracking error stays of the size of the fixed-gain PID's (bounds of e_max)
    assert np.all(m.max_error <= 2 * tuned.e_max)


# ---------------------------------------------------------------- training


def test_train_networks_writes_loadable_networks(tmp_path, expert) -> None:
    settings = apid.TrainSettings(epochs=3)
    seen = []
    done = panfis.train_networks(
        tmp_path, sources=("expert",), settings=settings, on_done=seen.append
    )
    assert seen == done and [(d["source"], d["case"]) for d in done] == [("expert", None)]
    folder = tmp_path / "expert"
    assert done[0]["folder"] == folder
    nets, manifest = apid.load_networks(folder)
    assert manifest["settings"]["epochs"] == 3
    net = Anfis.load(folder / "dKi.json")
    X = np.random.default_rng(5).uniform([-6, -3], [6, 3], size=(50, 2))
    np.testing.assert_array_equal(nets[0][1].predict(X), net.predict(X))
    np.testing.assert_allclose(
        read_fis(folder / "dKi.fis").evaluate(X).ravel(), net.predict(X), rtol=0, atol=1e-12
    )
    # 3 epochs fit worse than the shipped 100
    assert manifest["fit"]["dKi"]["validation_rmse"] >= expert[1]["fit"]["dKi"]["validation_rmse"]


# ---------------------------------------------------------------- issue 16, item 8
def test_item8_training_shows_progress_one_step_per_fit(tmp_path, capsys) -> None:
    panfis.train_networks(
        tmp_path, sources=("expert",), settings=apid.TrainSettings(epochs=1), progress=True
    )
    bar = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    # the expert set is three fits (dKp, dKi, dKd): the bar ends complete at 3/3
    assert bar.startswith("expert:") and "3/3" in bar and "dKd fit" in bar
    panfis.train_networks(tmp_path, sources=("expert",), settings=apid.TrainSettings(epochs=1))
    assert capsys.readouterr().err == ""  # silent unless asked


def test_item8_optimised_training_reports_every_step(arm, tuned) -> None:
    # An optimised set is n_joints optimisations and 3 n_joints fits: 16 steps for 4 joints.
    steps: list[str] = []
    apid.optimise_schedule(
        tuned, hd.paper.reference("top"), t_final=0.2, max_iter=1, on_step=steps.append
    )
    assert steps == [f"joint {j} schedule" for j in range(1, 5)]
    steps.clear()
    schedule = apid.OptimisedSchedule(
        tables=np.zeros((4, 49, 3)),
        rho=np.full(4, 0.1),
        bounds=np.ones((4, 3)),
        iae_base=np.ones(4),
        iae_optimised=np.ones(4),
        iterations=(0,) * 4,
        messages=("",) * 4,
    )
    panfis.train_optimised(
        arm, "top", apid.TrainSettings(epochs=1), tuned=tuned, schedule=schedule,
        on_step=steps.append,
    )  # fmt: skip
    assert steps == [f"joint {j} {k} fit" for j in range(1, 5) for k in apid.OUTPUTS]


def test_item5_train_networks_checks_its_folder_before_training(tmp_path, monkeypatch) -> None:
    def trained(*args, **kwargs):
        raise AssertionError("trained before the output folder was checked")

    monkeypatch.setattr(panfis, "train_expert", trained)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with raises(ValueError, match=f"networks folder {str(blocker)!r} is not a directory"):
        panfis.train_networks(blocker, sources=("expert",))
