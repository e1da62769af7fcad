"""The error estimates of hedgedyn.simulation.accuracy against independent oracles.

Oracles:

- FF+PID on the ``"continuous"`` engine: the flatness inverse is exact for the load-pressure
  model (``docs/theory/model_based.rst``; open loop it follows the reference to 1.2e-11 rad,
  ``tests/test_control_feedforward.py``) and the run starts on the reference at rest, so the
  exact closed loop tracks with zero error: every MAE/RMSE of the run *is* its integration
  error. The estimate must match the metric itself.
- The PID on ``"continuous"`` and ``"sampled"``: the same loop at every tolerance 1e4 times
  tighter than the defaults (reltol 1e-10, ``benchmarks/engines.py``'s reference), the
  "true" metrics to the estimate's resolution.
- ``"rk4"``: the same sampled loop with 16 RK4 substeps (RK4's error 8^4 = 4096 times below
  the 2-substep run's), and the sampled IDAS loop at reltol 1e-10 for the scale.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from conftest import raises

import hedgedyn as hd
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.paper.extended import extended_controller
from hedgedyn.plant import IdasOptions
from hedgedyn.simulation import accuracy
from hedgedyn.simulation.continuous import DEFAULT_OPTIONS

T = 2.0  # s: through the first acceleration phase of the quintic (the error's source)


@pytest.fixture(scope="module")
def loop(arm, tuned):
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    pid = hd.paper.controller("PID", arm, case="top", tuned=tuned)
    ff = extended_controller("FF+PID", arm, case="top", tuned=tuned)
    return arm, ref, x0, pid, ff


def test_tightened_divides_every_tolerance_keeping_ratios() -> None:
    # oracle: the factor applied by hand to IdasOptions's documented fields
    t = accuracy.tightened(DEFAULT_OPTIONS, 100.0)
    assert t.reltol == pytest.approx(1e-8)
    assert t.atol_angle == pytest.approx(1e-10)
    assert t.atol_acceleration == pytest.approx(1e-5)  # the engine's 1e-3 / 100
    assert t.atol_acceleration / t.atol_angle == pytest.approx(
        DEFAULT_OPTIONS.atol_acceleration / DEFAULT_OPTIONS.atol_angle
    )
    assert t.max_num_steps == DEFAULT_OPTIONS.max_num_steps
    with raises(InputError, match="above 1"):
        accuracy.tightened(DEFAULT_OPTIONS, 0.5)
    with raises(InputTypeError, match="IdasOptions"):
        accuracy.tightened({"reltol": 1e-6})  # type: ignore[arg-type]


def test_continuous_estimate_equals_the_integration_error_of_an_exact_inverse(loop) -> None:
    arm, ref, x0, _, ff = loop
    res = hd.simulate(arm, ff, ref, x0=x0, t_final=T, error_estimate=True)
    m, e = res.metrics(), res.metric_error
    assert e is not None and "IDAS tolerances / 100" in e.method
    # the exact loop tracks perfectly: the metric is the error; the check run's is ~100x
    # smaller, so the estimate is the metric to within a few per cent
    for name in ("mae", "rmse", "max_error"):
        np.testing.assert_allclose(getattr(e, name), getattr(m, name), rtol=0.05)
    assert not e.resolved(m).any()  # none of these numbers is FF+PID's: all bounds


def test_continuous_and_sampled_estimates_against_the_tight_loop(loop) -> None:
    arm, ref, x0, pid, _ = loop
    for engine, base, t_final in (
        ("continuous", DEFAULT_OPTIONS, T),
        ("sampled", IdasOptions(), 0.3),
    ):
        res = hd.simulate(
            arm, pid, ref, x0=x0, t_final=t_final, engine=engine, error_estimate=True
        )
        tight = hd.simulate(
            arm,
            pid,
            ref,
            x0=x0,
            t_final=t_final,
            engine=engine,
            options=accuracy.tightened(base, 1e4),
        )
        m, mt, e = res.metrics(), tight.metrics(), res.metric_error
        for name in ("mae", "rmse"):
            actual = np.abs(getattr(m, name) - getattr(mt, name))
            est = getattr(e, name)
            # the claim the tables rest on: resolved (< 1 %) is true against the oracle
            assert np.all(e.relative(m, name) < 0.01)
            assert np.all(actual < 0.01 * getattr(mt, name))
            if engine == "continuous":
                # where the error is above the oracle's own resolution, the estimate is
                # the actual error within 10 %
                big = actual > 1e-6 * getattr(mt, name)
                assert big.any(), name
                np.testing.assert_allclose(est[big], actual[big], rtol=0.1)
            else:
                # the sampled loop (IDAS restarted every 1 ms) converges more slowly than
                # its tolerances at tight settings: the estimate can understate errors far
                # below the target (measured 3-30x at 1e-9 to 4e-6 of the metric;
                # docs/theory/performance.rst, "Accuracy of each engine's defaults"); both
                # stay 100x below the target
                assert np.all(np.maximum(est, actual) < 1e-4 * getattr(mt, name))


def test_rk4_richardson_estimate_against_fine_substeps(loop) -> None:
    arm, ref, x0, pid, _ = loop
    run = functools.partial(hd.simulate, arm, pid, ref, x0=x0, t_final=T, engine="rk4")
    res = accuracy.estimate_error(run, engine="rk4", options={"substeps": 1})
    fine = run(substeps=16)
    e = res.metric_error
    assert e is not None and "Richardson" in e.method and e.setting.startswith("1 RK4")
    m, mf = res.metrics(), fine.metrics()
    for name in ("mae", "rmse"):
        actual = np.abs(getattr(m, name) - getattr(mf, name))
        # joints whose error is above the fine run's rounding
        big = actual > 1e-12
        assert big.sum() >= 3
        np.testing.assert_allclose(getattr(e, name)[big], actual[big], rtol=0.2)
    # the sampled IDAS loop at reltol 1e-10: the same loop, agreeing within the estimate
    # plus the IDAS loop's own error (its restarts at every sample, ~1e-10 of the metric)
    tight = hd.simulate(
        arm,
        pid,
        ref,
        x0=x0,
        t_final=0.5,
        engine="sampled",
        options=accuracy.tightened(IdasOptions(), 1e4),
    )
    short = accuracy.estimate_error(
        functools.partial(run, t_final=0.5), engine="rk4", options={"substeps": 1}
    )
    diff = np.abs(short.metrics().mae - tight.metrics().mae)
    assert np.all(diff <= 3 * short.metric_error.mae + 1e-9 * tight.metrics().mae)


def test_resolve_tightens_until_resolved_or_bounded(loop) -> None:
    arm, ref, x0, pid, ff = loop
    calls: list[object] = []

    def run(**options):
        calls.append(options.get("options"))
        return hd.simulate(arm, options.pop("ctrl"), ref, x0=x0, t_final=T, **options)

    res = accuracy.resolve(functools.partial(run, ctrl=pid), engine="continuous")
    assert len(calls) == 2  # resolved at the defaults: the run and its check
    assert res.metric_error.resolved(res.metrics()).all()
    calls.clear()
    res = accuracy.resolve(functools.partial(run, ctrl=ff), engine="continuous")
    assert len(calls) == 3  # tightened once (MAX_TIGHTENINGS), then reported as bounds
    assert calls[1].reltol == pytest.approx(1e-8) and calls[2].reltol == pytest.approx(1e-10)
    assert "reltol 1e-08" in res.metric_error.setting
    # the exact loop's error is zero: each tightening by 100 cuts the metric ~100-fold, so
    # the numbers stay bounds (none is resolved)
    assert not res.metric_error.resolved(res.metrics()).any()


def test_refusals_name_the_value(loop) -> None:
    arm, ref, x0, pid, _ = loop
    with raises(InputError, match="integrator='idas'"):
        hd.simulate(
            arm,
            pid,
            ref,
            x0=x0,
            t_final=0.01,
            engine="rk4",
            integrator="idas",
            error_estimate=True,
        )
    with raises(InputError, match="error_estimate must be True or False, got 'yes'"):
        hd.simulate(arm, pid, ref, x0=x0, t_final=0.01, error_estimate="yes")
    run = functools.partial(hd.simulate, arm, pid, ref, x0=x0, t_final=0.01)
    with raises(InputError, match="rtol must be in \\(0, 1\\), got 2"):
        accuracy.resolve(run, engine="continuous", rtol=2)
    with raises(InputError, match="max_tightenings must be >= 0, got -1"):
        accuracy.resolve(run, engine="continuous", max_tightenings=-1)
    with raises(InputError, match="engine must be"):
        accuracy.estimate_error(run, engine="euler")
    with raises(InputTypeError, match="IdasOptions"):
        accuracy.estimate_error(run, engine="continuous", options={"options": 1e-8})


def test_format_metric() -> None:
    assert accuracy.format_metric(1.208e-2, 2e-7) == "1.208e-02 ±2e-07"
    assert accuracy.format_metric(1e-6, 5e-7) == "<= 1.500e-06"  # 50 %: a bound
    with raises(InputError, match="-1"):
        accuracy.format_metric(-1.0, 0.0)
