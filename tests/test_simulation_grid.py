"""Tests of a run's sample grid and the checks of its options (hedgedyn/simulation/grid.py).

Oracles: the definitions (K = t_final / dt whole, K + 1 samples at k dt, the reference stacked
as (q, qd, qdd)), the plant's equilibrium for the default initial state, and the memory the
documented limit stands for.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import raises

from hedgedyn.control import PID, PIDGains
from hedgedyn.errors import RunLengthError, SimulationError
from hedgedyn.simulation import grid

DT = 1e-3


def _ref(n: int = 2, parts: int = 3, value: float = 0.5):
    def ref(t):
        t = np.asarray(t, dtype=float)
        q = value + np.outer(t, np.arange(1, n + 1))
        out = (q, np.tile(np.arange(1.0, n + 1), (t.size, 1)), np.zeros_like(q))
        return out[:parts]

    return ref


class _Plant:
    n_joints, n_states = 2, 4

    def equilibrium(self, q):
        return np.concatenate([q, [0.0, 0.0]]), np.zeros(2)


def _pid(n: int = 2, dt: float = DT) -> PID:
    return PID(PIDGains([1.0] * n, [0.0] * n, [0.0] * n), dt=dt, u_max=1.0)


@pytest.mark.parametrize(
    ("t_final", "dt", "k"),
    [(10.0, 1e-3, 10_000), (0.3, 1e-3, 300), (1e-3, 1e-3, 1), (1.0, 0.1, 10)],
)
def test_sample_count(t_final, dt, k) -> None:
    assert grid.sample_count(t_final, dt) == k


@pytest.mark.parametrize(
    ("t_final", "dt", "exc", "match"),
    [
        (0.0105, 1e-3, RunLengthError, "whole number"),
        (5e-4, 1e-3, RunLengthError, "shorter than one sample"),
        (1e4, 1e-3, RunLengthError, "more than the limit"),  # 1e7 samples
        (0.0, 1e-3, ValueError, "t_final must be positive"),
        (1.0, -1e-3, ValueError, "dt must be positive"),
        (1.0, math.nan, ValueError, "dt"),
        (math.inf, 1e-3, ValueError, "t_final"),
        ("ten", 1e-3, ValueError, "t_final must be a positive number"),
        (None, 1e-3, ValueError, "t_final must be a positive number"),
    ],
)
def test_sample_count_rejects(t_final, dt, exc, match) -> None:
    with raises(exc, match=match):
        grid.sample_count(t_final, dt)


def test_the_limit_names_the_memory() -> None:
    # 1e7 samples of ~512 bytes: 4.77 GiB.
    with raises(RunLengthError, match=r"4\.77 GiB"):
        grid.sample_count(1e4, 1e-3)
    assert grid.sample_count(grid.MAX_SAMPLES * DT, DT) == grid.MAX_SAMPLES


def test_check_positive() -> None:
    assert grid.check_positive("x", 2) == 2.0
    for bad in (0, -1.0, math.inf, math.nan, "a", None, [1.0]):
        with raises(ValueError, match="^x must be"):
            grid.check_positive("x", bad)


def test_prepare_run_samples_the_reference() -> None:
    g = grid.prepare_run(_Plant(), _pid(), _ref(), t_final=0.01, dt=DT, x0=None)
    assert isinstance(g, grid.RunGrid)
    np.testing.assert_allclose(g.t, np.arange(11) * DT, rtol=0, atol=0)
    np.testing.assert_allclose(g.q_ref, 0.5 + np.outer(g.t, [1.0, 2.0]), rtol=1e-15)
    np.testing.assert_array_equal(g.qd_ref, [[1.0, 2.0]] * 11)
    np.testing.assert_array_equal(g.qdd_ref, 0.0)
    np.testing.assert_array_equal(g.r, np.hstack([g.q_ref, g.qd_ref, g.qdd_ref]))
    assert g.r.shape == (11, 6)
    # default x0: the plant's equilibrium at the reference's start
    np.testing.assert_array_equal(g.x0, [0.5, 0.5, 0.0, 0.0])


def test_prepare_run_options() -> None:
    g = grid.prepare_run(_Plant(), None, _ref(parts=2), t_final=0.01, dt=DT, x0=[1, 2, 3, 4])
    np.testing.assert_array_equal(g.qdd_ref, np.zeros((11, 2)))  # (q, qd) only: qdd = 0
    np.testing.assert_array_equal(g.x0, [1.0, 2.0, 3.0, 4.0])

    class One(_Plant):
        n_joints, n_states = 1, 2

    def ref_1d(t):
        return np.full(np.size(t), 0.2), np.zeros(np.size(t))

    g = grid.prepare_run(One(), None, ref_1d, t_final=0.002, dt=DT, x0=None)
    assert g.q_ref.shape == (3, 1)  # a one-joint reference may return 1-D arrays


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"reference": "not callable"}, "reference must be callable"),
        ({"reference": lambda t: np.zeros((t.size, 2))}, r"must return a tuple \(q, qd\)"),
        ({"reference": lambda t: (np.zeros((t.size, 2)),)}, r"must return a tuple"),
        ({"reference": _ref(n=3)}, r"q of shape \(11, 2\)"),
        (
            {"reference": lambda t: (np.zeros((t.size, 2)), np.zeros((t.size, 3)))},
            r"qd of shape \(11, 2\)",
        ),
        (
            {
                "reference": lambda t: (
                    np.where(t[:, None] > 0.004, np.nan, 0.0) + np.zeros(2),
                    np.zeros((t.size, 2)),
                )
            },
            "non-finite q at sample 5",
        ),
        ({"x0": np.zeros(5)}, r"x0 must have shape \(4,\)"),
        ({"x0": [0.0, np.nan, 0.0, np.inf]}, r"entries \[1, 3\]"),
        ({"controller": _pid(dt=2e-3)}, "controller samples every 0.002 s"),
        ({"controller": _pid(n=3)}, "controller has 3 joints, the plant has 2"),
        ({"t_final": 0.0105}, "whole number"),
    ],
)
def test_prepare_run_rejects(kwargs, match) -> None:
    args = {"controller": _pid(), "reference": _ref(), "t_final": 0.01, "dt": DT, "x0": None}
    args.update(kwargs)
    plant_controller_reference = (_Plant(), args.pop("controller"), args.pop("reference"))
    with raises(ValueError, match=match):
        grid.prepare_run(*plant_controller_reference, **args)


def test_disturbance_samples() -> None:
    t = np.arange(4) * DT
    np.testing.assert_array_equal(grid.disturbance_samples(None, t, 2), np.zeros((4, 2)))
    d = grid.disturbance_samples(lambda tk: [tk, -tk], t, 2)
    np.testing.assert_array_equal(d, np.column_stack([t, -t]))
    with raises(ValueError, match=r"shape \(2,\); at t = 0 s it returned shape \(3,\)"):
        grid.disturbance_samples(lambda tk: np.zeros(3), t, 2)
    with raises(ValueError, match="non-finite torque at t = 0.002 s"):
        grid.disturbance_samples(lambda tk: [np.inf if tk > 0.0015 else 0.0, 0.0], t, 2)


# ---------------------------------------------------------------------------- issue 16
@pytest.mark.parametrize("t_final", [1e-9, 5e-4, 0.999e-3])
def test_item1_a_run_shorter_than_one_sample_is_an_error(t_final) -> None:
    # Before: t_final = 1e-9 gave a run of one sample and MAE 0 (0/0 ratios, NaN in JSON),
    # while 5e-4 was rejected; now every run below one sample (K = t_final/dt < 1) is.
    with raises(RunLengthError, match="shorter than one sample"):
        grid.sample_count(t_final, DT)
    assert grid.sample_count(DT, DT) == 1  # exactly one interval is a run


@pytest.mark.parametrize(("t_final", "gib"), [(1e9, "4.77e+05"), (1e300, "4.77e+296")])
def test_item2_a_run_beyond_memory_is_an_error_with_its_size(t_final, gib) -> None:
    # Before: numpy's _ArrayMemoryError ("7.28 TiB") or "Maximum allowed size exceeded".
    # Oracle: K = t_final / dt samples of 512 bytes (the documented estimate), in GiB.
    assert f"{t_final / DT * 512 / 2**30:.3g}" == gib
    with raises(RunLengthError, match=rf"{gib.replace('+', '[+]')} GiB\); split the run"):
        grid.sample_count(t_final, DT)


def test_valid_prefix_cuts_at_the_first_non_finite_state() -> None:
    """A plain plant without a physical domain: only finiteness decides."""

    class Plain:
        pass

    t = np.arange(5) * 0.1
    xs = np.zeros((5, 2))
    keep, message = grid.valid_prefix(Plain(), t, xs, 4, raise_on_failure=False)
    assert keep == slice(0, 5) and message is None
    keep, message = grid.valid_prefix(Plain(), t, xs, 2, raise_on_failure=False)
    assert keep == slice(0, 3) and message is None  # only rows up to ``last`` are checked
    xs[3, 1] = np.nan
    keep, message = grid.valid_prefix(Plain(), t, xs, 4, raise_on_failure=False)
    # the non-finite row itself is not kept: a result holds no NaN
    assert keep == slice(0, 3) and "non-finite" in message
    assert np.all(np.isfinite(xs[keep]))
    with pytest.raises(SimulationError, match="non-finite"):
        grid.valid_prefix(Plain(), t, xs, 4, raise_on_failure=True)


def test_kept_rows_keep_a_finite_offending_sample_and_drop_a_nan_one() -> None:
    xs = np.zeros((6, 3))
    xs[4] = 2e7  # e.g. a pressure above its limit: finite, shown to the user
    assert grid.kept_rows(xs, 4) == slice(0, 5)
    xs[4, 2] = np.inf
    assert grid.kept_rows(xs, 4) == slice(0, 4)
