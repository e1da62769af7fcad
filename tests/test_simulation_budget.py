"""Tests of hedgedyn/simulation/budget.py and the budgets of every engine of ``hd.simulate``.

Oracles: the budget's own definition (a run that has used up ``max_steps`` or
``max_wall_time`` stops at a segment boundary with the time it reached), the engines' step
counters, and real signals: SIGINT sent to a child process during a run at several offsets
must surface there as ``KeyboardInterrupt``, never as a ``SimulationError``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import raises

import hedgedyn as hd
from hedgedyn.errors import BudgetError, IncompleteRunError, InputError, InputTypeError
from hedgedyn.simulation import budget
from hedgedyn.simulation.continuous import consistent_accelerations, segment_samples

REF = hd.paper.reference("top")
ENGINES = ("continuous", "sampled", "rk4")


@pytest.fixture(scope="module")
def pid(arm):
    return hd.paper.controller("PID", arm)


@pytest.fixture(scope="module")
def x0(arm):
    return hd.paper.initial_state("top", arm)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"max_steps": 0}, InputError, "max_steps must be positive, got 0"),
        ({"max_steps": -3}, InputError, "got -3"),
        ({"max_steps": 2.5}, InputTypeError, "positive integer.*2.5"),
        ({"max_steps": True}, InputTypeError, "True"),
        ({"max_wall_time": 0.0}, InputError, "max_wall_time.*0.0"),
        ({"max_wall_time": float("nan")}, InputError, "nan"),
        ({"max_wall_time": "1s"}, InputTypeError, "'1s'"),
    ],
)
@pytest.mark.parametrize("engine", ENGINES)
def test_bad_budgets_are_refused_by_every_engine(arm, pid, x0, engine, kwargs, error, match):
    with raises(error, match=match):
        hd.simulate(arm, pid, REF, t_final=0.01, x0=x0, engine=engine, **kwargs)


def test_default_step_budget_is_per_sample() -> None:
    b = budget.RunBudget.of(None, None, 10_000)
    assert b.max_steps == budget.DEFAULT_STEPS_PER_SAMPLE * 10_000 and b.max_wall_time is None
    assert b.exceeded(b.max_steps) is None and "max_steps" in b.exceeded(b.max_steps + 1)


def test_segments_cover_one_second_and_at_most_the_run() -> None:
    assert segment_samples(1e-3, 10_000) == 1000
    assert segment_samples(1e-3, 50) == 50
    assert segment_samples(0.5, 3) == 2


@pytest.mark.timeout(120)
@pytest.mark.parametrize("engine", ENGINES)
def test_tiny_step_budget_fails_with_the_time_reached(arm, pid, x0, engine) -> None:
    with raises(BudgetError, match=r"at t = [0-9.]+ s: step budget used up") as info:
        hd.simulate(arm, pid, REF, t_final=2.0, x0=x0, engine=engine, max_steps=60)
    reached = info.value.time
    res = hd.simulate(
        arm, pid, REF, t_final=2.0, x0=x0, engine=engine, max_steps=60, raise_on_failure=False
    )
    assert not res.success and "step budget" in res.message
    # the valid prefix ends at the time reached, which is before the end
    assert res.t[-1] == pytest.approx(reached) and reached < 2.0
    if engine == "rk4":  # RK4's steps are known in advance: never more than the budget
        assert res.stats["rk4_steps"] <= 60
        assert res.stats["rk4_steps"] == res.stats["substeps"] * (res.t.size - 1)
    else:  # IDAS's are counted after a segment (continuous: 1 s) or a sample (sampled)
        assert res.stats["nsteps"] > 60
    if engine == "continuous":
        assert reached == pytest.approx(1.0) and res.stats["segments"] == 1


@pytest.mark.timeout(120)
@pytest.mark.parametrize("engine", ENGINES)
def test_tiny_wall_budget_fails_with_the_time_reached(arm, pid, x0, engine) -> None:
    res = hd.simulate(
        arm,
        pid,
        REF,
        t_final=2.0,
        x0=x0,
        engine=engine,
        max_wall_time=1e-9,
        raise_on_failure=False,
    )
    assert not res.success and "wall-clock budget used up" in res.message
    assert f"at t = {res.t[-1]:.6g} s" in res.message and res.t[-1] < 2.0
    with raises(IncompleteRunError, match="did not finish.*wall-clock"):
        res.metrics()


@pytest.mark.timeout(120)
@pytest.mark.parametrize("engine", ENGINES)
def test_a_generous_budget_changes_nothing(arm, pid, x0, engine) -> None:
    a = hd.simulate(arm, pid, REF, t_final=0.3, x0=x0, engine=engine)
    b = hd.simulate(
        arm, pid, REF, t_final=0.3, x0=x0, engine=engine, max_steps=10**7, max_wall_time=600.0
    )
    assert b.success
    np.testing.assert_array_equal(a.x, b.x)


def test_rk4_with_idas_refuses_a_step_budget(arm, pid, x0) -> None:
    with raises(InputError, match="integrator='idas' takes no max_steps.*max_steps=10"):
        hd.simulate(
            arm, pid, REF, t_final=0.01, x0=x0, engine="rk4", integrator="idas", max_steps=10
        )


@pytest.mark.timeout(120)
def test_continuous_segments_match_the_single_call(arm, pid, x0, monkeypatch) -> None:
    # a 2.5 s run in 1 s segments against the same run in one IDAS call (one segment): the
    # restarts change the integration error only. The engine's defaults (rtol 1e-6, 1e-3
    # rad/s^2 on the accelerations) keep every Table 1 MAE within 1.2e-3 relative of a run at
    # rtol 1e-10 (continuous.DEFAULT_OPTIONS), so two runs differ by at most 2.4e-3; the
    # angles here differ by 3.6e-5 rad at most (measured), within 1e-4.
    seg = hd.simulate(arm, pid, REF, t_final=2.5, x0=x0)
    assert seg.stats["segments"] == 3
    monkeypatch.setattr("hedgedyn.simulation.continuous.SEGMENT_TIME", 10.0)
    one = hd.simulate(arm, pid, REF, t_final=2.5, x0=x0)
    assert one.stats["segments"] == 1
    np.testing.assert_allclose(seg.q, one.q, rtol=0, atol=1e-4)
    np.testing.assert_allclose(seg.metrics().mae, one.metrics().mae, rtol=2.4e-3)


def test_consistent_initial_accelerations(arm, x0) -> None:
    law = hd.paper.controller("PID", arm).continuous_law()
    r0 = np.concatenate([a[0] for a in REF(np.zeros(1))])
    z0 = consistent_accelerations(arm, law, x0, r0, np.zeros(4))
    u0 = np.asarray(law.function(law.x0, 0.0, r0, arm.outputs(x0), law.p)[0]).ravel()
    # the algebraic equation of the DAE holds at (x0, z0): its residual is zero
    alg = np.asarray(arm.dae_function(x0, z0, np.concatenate([u0, np.zeros(4)]))[1]).ravel()
    assert np.max(np.abs(alg)) < 1e-9 * max(1.0, np.max(np.abs(arm.outputs(x0))))


_CHILD = textwrap.dedent(
    """
    import json, os, signal, sys, threading, time
    import hedgedyn as hd
    from hedgedyn.plant import IdasOptions
    arm = hd.HydraulicArm.default()
    ctrl = hd.paper.controller("PID", arm)
    ref, x0 = hd.paper.reference("top"), hd.paper.initial_state("top", arm)
    engine = sys.argv[1]
    tight = {} if engine == "rk4" else {"options": IdasOptions(reltol=1e-10)}
    kw = dict(t_final=10.0 if engine != "sampled" else 3.0, x0=x0, engine=engine, **tight)
    hd.simulate(arm, ctrl, ref, **kw)  # warm: compiled and cached
    for delay in map(float, sys.argv[2:]):
        for raise_on_failure in (True, False):
            timer = threading.Timer(delay, os.kill, (os.getpid(), signal.SIGINT))
            start = time.perf_counter()
            timer.start()
            try:
                res = hd.simulate(arm, ctrl, ref, raise_on_failure=raise_on_failure, **kw)
                out = "finished" if res.success else "failed: " + res.message
            except KeyboardInterrupt:
                out = "KeyboardInterrupt"
            except BaseException as exc:
                out = type(exc).__name__ + ": " + str(exc)
            timer.cancel()  # finished first: the test fails on "finished", not here
            timer.join()
            late = time.perf_counter() - start - delay  # from the signal to the exception
            print(json.dumps([delay, raise_on_failure, out, late]), flush=True)
    """
)


@pytest.mark.timeout(240)
@pytest.mark.parametrize("engine", ENGINES)
def test_ctrl_c_surfaces_as_keyboard_interrupt(engine) -> None:
    # a real process, SIGINT at several offsets into a run (inside IDAS, between segments)
    delays = ["0.005", "0.02", "0.05"] + (["0.1", "0.2", "0.35"] if engine == "sampled" else [])
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, engine, *delays],
        capture_output=True,
        text=True,
        timeout=220,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [json.loads(line) for line in proc.stdout.splitlines()]
    assert len(rows) == 2 * len(delays)
    for delay, raise_on_failure, out, late in rows:
        assert out == "KeyboardInterrupt", (delay, raise_on_failure, out)
        # at once, not when the run ends: IDAS may recover from the residual failure the
        # signal caused, and the run goes on unless the engine checks after every call
        assert late < 0.5, (delay, raise_on_failure, late)
