"""Tests of the result type of every run (hedgedyn/simulation/result.py).

Oracles: a hand-made result whose errors and metrics follow from its definition (the error
is q_ref - q; MAE and RMSE of constant offsets are the offsets).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import raises

import hedgedyn as hd
from hedgedyn.simulation import SimulationResult, TrackingMetrics


def _result(**kw) -> SimulationResult:
    t = np.arange(5) * 0.25
    q_ref = np.column_stack([t, 2 * t])
    q = q_ref - [0.1, -0.2]
    fields = {
        "t": t,
        "q": q,
        "qd": np.zeros_like(q),
        "q_ref": q_ref,
        "qd_ref": np.zeros_like(q),
        "u": np.zeros_like(q),
        "x": np.hstack([q, np.zeros_like(q)]),
    }
    fields.update(kw)
    return SimulationResult(**fields)


def test_defaults_and_public_name() -> None:
    res = _result()
    assert hd.SimulationResult is SimulationResult
    assert res.success and res.message == "" and res.controller == ""
    assert dict(res.logs) == {} and dict(res.signals) == {} and dict(res.stats) == {}
    assert res.n_joints == 2
    assert dataclasses.is_dataclass(res)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.success = False  # type: ignore[misc]


def test_error_and_metrics_follow_from_the_definition() -> None:
    res = _result()
    np.testing.assert_allclose(res.error, [[0.1, -0.2]] * 5, rtol=1e-12)
    m = res.metrics()
    assert isinstance(m, TrackingMetrics)
    np.testing.assert_allclose(m.mae, [0.1, 0.2], rtol=1e-12)
    np.testing.assert_allclose(m.rmse, [0.1, 0.2], rtol=1e-12)
    np.testing.assert_array_equal(m.tracking_time, [np.inf, np.inf])  # never within 0.01 rad
    np.testing.assert_array_equal(res.metrics(band=0.5).tracking_time, [0.0, 0.0])


def test_gains_are_what_the_controller_logged() -> None:
    gains = np.arange(30.0).reshape(5, 3, 2)
    res = _result(logs={"gains": gains, "other": np.zeros((5, 1))}, controller="PID")
    assert res.gains is gains
    with raises(ValueError, match=r"controller 'LQR' does not log gains \(it logs \['k'\]\)"):
        _result(logs={"k": np.zeros((5, 1))}, controller="LQR").gains
    with raises(ValueError, match="logs nothing"):
        _result(controller="mine").gains


def test_tau_is_a_signal_of_the_plant() -> None:
    tau = np.ones((5, 2))
    assert _result(signals={"tau": tau}).tau is tau
    with raises(ValueError, match="does not report joint torques"):
        _result().tau


def test_open_loop_runs_have_no_error_or_metrics() -> None:
    res = _result(q_ref=None, qd_ref=None)
    with raises(ValueError, match="no reference"):
        res.error
    with raises(ValueError, match="no reference"):
        res.metrics()


# ---------------------------------------------------------------------------- issue 16, item 15
# Units expected by signal: SI as documented on SimulationResult's fields (q rad, qd rad/s,
# u V), hedgedyn.simulation.result.SIGNAL_UNITS for plant signals, the PID law's gain units
# (u in V from e in rad: Kp V/rad, Ki V/(rad s), Kd V s/rad).
_UNITS = {
    "q": "rad",
    "qd": "rad/s",
    "q_ref": "rad",
    "qd_ref": "rad/s",
    "error": "rad",
    "u": "V",
    "tau": "N m",
    "p_load": "Pa",
    "Kp": "V/rad",
    "Ki": "V/(rad s)",
    "Kd": "V s/rad",
}


def _full_result() -> SimulationResult:
    rng = np.random.default_rng(16)
    k, n = 5, 2
    gains = rng.uniform(1, 2, (k, 3, n))
    return _result(
        qd=rng.normal(size=(k, n)),
        u=rng.normal(size=(k, n)),
        logs={"gains": gains},
        signals={"tau": rng.normal(size=(k, n)), "p_load": rng.normal(1e6, 1e5, (k, n))},
        stats={"engine": "sampled"},
        controller="PID",
    )


def _expected(res: SimulationResult) -> dict[str, np.ndarray]:
    """Each signal's (K+1, n) array, taken from the result's fields by hand."""
    g = res.logs["gains"]
    return {
        "q": res.q,
        "qd": res.qd,
        "q_ref": res.q_ref,
        "qd_ref": res.qd_ref,
        "error": res.q_ref - res.q,
        "u": res.u,
        "tau": res.signals["tau"],
        "p_load": res.signals["p_load"],
        "Kp": g[:, 0, :],
        "Ki": g[:, 1, :],
        "Kd": g[:, 2, :],
    }


def test_item15_to_pandas_tidy_values_and_units_are_the_results_arrays() -> None:
    res = _full_result()
    df = res.to_pandas()
    assert list(df.columns) == ["t", "signal", "joint", "value", "unit"]
    expected = _expected(res)
    assert set(df["signal"].astype(str)) == set(expected)
    assert len(df) == sum(a.size for a in expected.values())
    for name, arr in expected.items():
        rows = df[df["signal"] == name]
        assert set(rows["unit"]) == {_UNITS[name]}, name
        for j in range(res.n_joints):
            col = rows[rows["joint"] == j + 1].sort_values("t")
            np.testing.assert_array_equal(col["t"].to_numpy(), res.t)
            np.testing.assert_array_equal(col["value"].to_numpy(), arr[:, j], err_msg=name)
    assert {k: df.attrs["units"][k] for k in _UNITS} == _UNITS
    assert df.attrs["controller"] == "PID" and df.attrs["engine"] == "sampled"


def test_item15_to_pandas_wide_has_signal_joint_columns() -> None:
    res = _full_result()
    wide = res.to_pandas(wide=True)
    assert wide.index.name == "t"
    np.testing.assert_array_equal(wide.index.to_numpy(), res.t)
    assert list(wide.columns.names) == ["signal", "joint"]
    for name, arr in _expected(res).items():
        np.testing.assert_array_equal(wide[name].to_numpy(), arr, err_msg=name)


def test_item15_plot_returns_a_figure_of_tracking_and_error_per_joint(tmp_path) -> None:
    from matplotlib.figure import Figure

    res = _full_result()
    fig = res.plot()
    assert isinstance(fig, Figure)
    axes = fig.get_axes()
    assert len(axes) == 2 * res.n_joints  # tracking row and error row, a column per joint
    top, bottom = axes[: res.n_joints], axes[res.n_joints :]
    for j in range(res.n_joints):
        assert top[j].get_title() == f"joint {j + 1}"
        q_line, ref_line = top[j].get_lines()[:2]
        np.testing.assert_array_equal(q_line.get_ydata(), res.q[:, j])
        np.testing.assert_array_equal(ref_line.get_ydata(), res.q_ref[:, j])
        np.testing.assert_allclose(bottom[j].get_lines()[0].get_ydata(), [0.1, -0.2][j])
    assert top[0].get_ylabel() == "angle (rad)" and bottom[0].get_ylabel() == "error (rad)"
    assert len(res.plot(joints=[2]).get_axes()) == 2
    with raises(ValueError, match=r"joints must be .*integers in 1\.\.2\), got \[3\]"):
        res.plot(joints=[3])
    # Saved as PNG (signature: PNG spec 5.2), SVG (XML root svg, SVG 1.1 5.1), PDF (ISO 32000)
    signatures = {"png": b"\x89PNG\r\n\x1a\n", "svg": b"<?xml", "pdf": b"%PDF-"}
    for ext, magic in signatures.items():
        path = tmp_path / f"run.{ext}"
        fig.savefig(path)
        assert path.read_bytes().startswith(magic), ext
    assert b"<svg" in (tmp_path / "run.svg").read_bytes()


# ------------------------------------------------------------------ failed runs' metrics
def test_a_failed_run_has_no_metrics_unless_partial_ones_are_asked_for() -> None:
    # a run that stopped early: over its kept samples the error is the same offsets as above,
    # which would read as the controller's tracking over the whole run
    res = _result(success=False, message="simulation failed at t = 1 s: why", controller="X")
    with raises(
        hd.errors.IncompleteRunError, match=r"'X' did not finish \(5 samples kept.*why"
    ) as info:
        res.metrics()
    assert info.value.time == 1.0  # the last kept sample
    m = res.metrics(partial=True)
    assert not m.complete and m.as_dict()["complete"] is False
    np.testing.assert_allclose(m.mae, [0.1, 0.2], rtol=1e-12)
    assert _result().metrics().complete and "complete" not in _result().metrics().as_dict()


def test_an_empty_failed_result_names_the_time_it_failed_at() -> None:
    empty = np.zeros((0, 2))
    res = _result(
        t=np.zeros(0),
        q=empty,
        qd=empty,
        q_ref=empty,
        qd_ref=empty,
        u=empty,
        x=np.zeros((0, 4)),
        success=False,
        message="simulation failed at t = 0 s: outside its stroke",
        stats={"t_reached": 0.0},
    )
    for partial in (False, True):
        with raises(hd.errors.IncompleteRunError, match="no sample kept.*outside its stroke"):
            res.metrics(partial=partial)


@pytest.mark.parametrize(
    ("joints", "exc", "match"),
    [
        (["a"], TypeError, r"joints must be a sequence of 1-based joint numbers .*\['a'\]"),
        ("12", TypeError, r"got '12'"),
        ([1.0], TypeError, r"not integers: \[1\.0\]"),
        ([True], TypeError, r"not integers: \[True\]"),
        (3, TypeError, r"got 3"),
        ([], ValueError, r"got \[\]"),
        ([0], ValueError, r"integers in 1\.\.2\), got \[0\]"),
    ],
)
def test_item8_plot_joints_are_checked(joints, exc, match) -> None:
    with raises(exc, match=match):
        _result().plot(joints=joints)
    assert len(_result().plot(joints=np.array([2])).get_axes()) == 2


@pytest.mark.parametrize("wide", ["yes", 1, None, "False"])
def test_item8_to_pandas_wide_must_be_a_bool(wide) -> None:
    with raises(TypeError, match=rf"wide must be True or False, got {wide!r}"):
        _result().to_pandas(wide=wide)
    assert _result().to_pandas(wide=np.bool_(True)).shape[0] == 5
