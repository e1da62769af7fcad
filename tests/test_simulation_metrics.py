"""Tests of hedgedyn/metrics.py against analytic values."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import raises

from hedgedyn.errors import InputError
from hedgedyn.simulation import metrics
from hedgedyn.simulation.metrics import MetricError, metric_error, tracking_metrics


def _sine_case(n: int = 100_000, amplitude: float = 0.3):
    # Whole periods of a sine sampled uniformly: MAE = 2A/pi, RMSE = A/sqrt(2) (analytic).
    t = np.linspace(0.0, 2.0, n, endpoint=False)
    ref = np.zeros((n, 2))
    q = np.column_stack([amplitude * np.sin(2 * np.pi * t), np.full(n, -0.1)])
    return t, q, ref


def test_mae_and_rmse_match_analytic_sine() -> None:
    _, q, ref = _sine_case()
    # |sin| has kinks at its zeros, so the sampled mean differs from 2A/pi by O(1/n^2) ~ 1e-9.
    np.testing.assert_allclose(metrics.mae(q, ref), [2 * 0.3 / np.pi, 0.1], rtol=1e-8)
    np.testing.assert_allclose(metrics.rmse(q, ref), [0.3 / np.sqrt(2), 0.1], rtol=1e-9)
    np.testing.assert_allclose(metrics.max_abs_error(q, ref), [0.3, 0.1], rtol=1e-6)


def test_one_dimensional_input_gives_scalars() -> None:
    assert metrics.mae([1.0, 2.0], [0.0, 0.0]) == pytest.approx(1.5)
    assert metrics.rmse([3.0, 4.0], [0.0, 0.0]) == pytest.approx(np.sqrt(12.5))


def test_overshoot_in_direction_of_travel() -> None:
    # Reference rises 0 -> 1; the response peaks at 1.2, so it overshoots by 0.2. A falling
    # joint that goes 0.05 past its target overshoots by 0.05; a still joint by its deviation.
    ref = np.column_stack([np.linspace(0, 1, 5), np.linspace(0, -1, 5), np.zeros(5)])
    q = np.array(
        [[0.0, 0.0, 0.0], [0.5, -0.5, 0.02], [1.2, -1.05, -0.03], [1.1, -1.0, 0.0], [1.0, -1.0, 0]]
    )
    np.testing.assert_allclose(metrics.overshoot(q, ref), [0.2, 0.05, 0.03])


def test_no_overshoot_is_zero() -> None:
    ref = np.linspace(0, 1, 5)
    q = np.array([0.0, 0.2, 0.5, 0.9, 1.0])
    assert metrics.overshoot(q, ref) == 0.0


def test_tracking_time_is_first_time_error_stays_in_band() -> None:
    t = np.arange(6) * 0.5
    ref = np.zeros((6, 3))
    q = np.array(
        [
            [0.5, 0.0, 0.5],
            [0.2, 0.0, 0.5],
            [0.005, 0.0, 0.5],
            [0.02, 0.0, 0.5],
            [0.001, 0.0, 0.5],
            [0.0, 0.0, 0.5],
        ]
    )
    # joint 0 leaves the band last at index 3 -> settles at t[4] = 2.0 s; joint 1 is always in;
    # joint 2 never settles.
    np.testing.assert_array_equal(metrics.tracking_time(t, q, ref, 0.01), [2.0, 0.0, np.inf])


def test_tracking_metrics_bundle() -> None:
    t, q, ref = _sine_case(n=1000)
    m = metrics.tracking_metrics(t, q, ref, band=0.5)
    assert m.mae.shape == (2,)
    np.testing.assert_array_equal(m.tracking_time, [0.0, 0.0])
    d = m.as_dict()
    assert set(d) == {"mae", "rmse", "max_error", "overshoot", "tracking_time", "band"}


@pytest.mark.parametrize(
    ("q", "ref", "match"),
    [
        (np.zeros(3), np.zeros(4), "shape"),
        (np.array([0.0, np.nan]), np.zeros(2), "not finite"),
        (np.zeros((0, 2)), np.zeros((0, 2)), "non-empty"),
    ],
)
def test_bad_input_raises(q, ref, match) -> None:
    with raises(ValueError, match=match):
        metrics.mae(q, ref)


def test_bad_band_and_time_raise() -> None:
    with raises(ValueError, match="band"):
        metrics.tracking_time([0, 1], [0, 0], [0, 0], -1.0)
    with raises(ValueError, match="increasing"):
        metrics.tracking_time([1, 0], [0, 0], [0, 0], 0.1)
    # A NaN time compares False with <= 0, so it needs its own check (it gave a NaN time).
    with raises(ValueError, match="finite"):
        metrics.tracking_time([0.0, np.nan, 2.0], [0.5, 0.0, 0.0], [0, 0, 0], 0.1)


# ---------------------------------------------------------------------------- issue 20, item 5
def test_metric_error_by_hand() -> None:
    t = np.linspace(0.0, 1.0, 5)
    r = np.zeros((5, 2))
    a = tracking_metrics(t, np.full((5, 2), [1e-3, 2e-6]), r)
    b = tracking_metrics(t, np.full((5, 2), [1.001e-3, 1e-6]), r)
    e = metric_error(a, b, method="by hand")
    # |MAE_a - MAE_b| written out: 1e-6 and 1e-6
    np.testing.assert_allclose(e.mae, [1e-6, 1e-6])
    np.testing.assert_allclose(e.relative(a, "mae"), [1e-3, 0.5])
    assert e.resolved(a).tolist() == [True, False]
    # Richardson, ratio 2, order 4: the difference times 16/15
    r4 = metric_error(a, b, method="rk4", richardson=(2.0, 4))
    np.testing.assert_allclose(r4.mae, np.array([1e-6, 1e-6]) * 16 / 15)
    assert isinstance(e, MetricError) and e.as_dict()["method"] == "by hand"
    zero = metric_error(a, a, method="same")
    assert zero.relative(a, "overshoot").tolist() == [0.0, 0.0]  # 0/0 counts as resolved
    with raises(InputError, match="rtol must be in \\(0, 1\\), got 1.5"):
        e.resolved(a, rtol=1.5)
    with raises(InputError, match="name must be one of"):
        e.relative(a, "tracking_time")
    with raises(InputError, match="richardson must be"):
        metric_error(a, b, method="x", richardson=(1.0, 4))
