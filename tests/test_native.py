"""Tests of hedgedyn._native: interrupts recorded and re-raised through nested contexts, and
native code's stderr captured.

A Ctrl-C must reach the user as the ``KeyboardInterrupt`` itself from every long API call --
the C compiler, tuning, ANFIS training, a study's evaluation, every engine -- whatever native
code made of it on the way: real SIGINTs at several offsets of a real process.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import hedgedyn as hd
from hedgedyn._native import (
    captured_stderr,
    check_interrupt,
    idas_diagnostic,
    interruptible,
    interrupts_as_themselves,
)


def _swallowed_ctrl_c() -> None:
    """What CasADi's signal check does: the handler raises, native code drops the exception."""
    with contextlib.suppress(KeyboardInterrupt):
        signal.raise_signal(signal.SIGINT)


def test_interrupt_replaces_the_error_native_code_made_of_it() -> None:
    with pytest.raises(KeyboardInterrupt), interruptible():
        _swallowed_ctrl_c()
        raise RuntimeError("the residual function failed unrecoverably")
    # and a body that returns normally after one raises it
    with pytest.raises(KeyboardInterrupt), interruptible():
        _swallowed_ctrl_c()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_nested_contexts_share_the_interrupt_and_check_interrupt_raises_it() -> None:
    seen = []

    @interrupts_as_themselves
    def study() -> None:
        with interruptible(), contextlib.suppress(KeyboardInterrupt):  # an engine inside
            signal.raise_signal(signal.SIGINT)
        seen.append("not reached")

    with pytest.raises(KeyboardInterrupt):
        study()
    assert seen == []
    check_interrupt()  # no context active: nothing pending

    class Told(KeyboardInterrupt):
        pass

    # a KeyboardInterrupt raised in the interrupt's place (what a sweep kept) stays
    with pytest.raises(Told), interruptible():
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt as exc:
            raise Told("2 of 4 runs kept") from exc


def test_captured_stderr_takes_what_c_code_writes_to_descriptor_2(capfd) -> None:
    with captured_stderr() as err:
        os.write(2, b"At t = 0.000138, , mxstep steps taken before reaching tout.\n")
    assert capfd.readouterr().err == ""
    assert "mxstep" in err.text
    with captured_stderr() as again:  # the file is reused: only the new text
        os.write(2, b"x\n")
    assert again.text == "x\n"
    os.write(2, b"after\n")
    assert capfd.readouterr().err == "after\n"  # restored


def test_idas_diagnostic_names_the_time_and_the_words() -> None:
    t, said = idas_diagnostic(
        "At t = 3.75462e-06, , mxstep steps taken before reaching tout.\n"
        "At t = 4e-06, , mxstep steps taken before reaching tout.\n"
    )
    assert t == 4e-06 and said == "mxstep steps taken before reaching tout"
    assert idas_diagnostic("") == (None, "")


_CHILD = textwrap.dedent(
    """
    import json, os, signal, sys, threading, time
    import casadi as ca
    import numpy as np
    import scipy.optimize  # imported by tuning when needed: here, so the signal hits the work
    import hedgedyn as hd
    from hedgedyn._jit import compile_function
    from hedgedyn.anfis import Anfis
    from hedgedyn.control.tuning import tune_pid_gains
    from hedgedyn.studies import sensitivity

    arm = hd.HydraulicArm.default()
    ref = hd.paper.reference("top")
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (400, 2))
    y = np.sinc(X[:, 0]) * np.cos(X[:, 1])

    def compile_big():
        x = ca.SX.sym("x", 40)
        e = x
        for k in range(60):  # a few seconds of gcc -O2 (a fresh constant: a cold cache)
            e = ca.sin(e * (1.0 + 1e-3 * k + rng.uniform())) + ca.cos(e[::-1])
        return compile_function(ca.Function("big", [x], [e]), flags=("-O2", "-fPIC", "-shared"))

    fresh = {}
    tasks = {
        "compile": compile_big,
        "tune": lambda: tune_pid_gains(fresh["arm"], ref),
        "train": lambda: Anfis.grid(2, 5, [[-1, 1]] * 2).fit(
            X, y, epochs=100000, tolerance=1e-300, method="backprop"
        ),
        "study": lambda: sensitivity.evaluate(
            [0.5] * len(sensitivity.FACTORS), t_final=1.0, tuning="nominal", engine="sampled"
        ),
    }
    for name in sys.argv[1:]:
        for delay in (0.05, 0.3):
            fresh = {"arm": hd.HydraulicArm.default()}  # nothing tuned for it yet
            timer = threading.Timer(delay, os.kill, (os.getpid(), signal.SIGINT))
            start = time.perf_counter()
            timer.start()
            try:
                tasks[name]()
                out = "finished"
            except KeyboardInterrupt as exc:
                out = type(exc).__name__
            except BaseException as exc:
                out = type(exc).__name__ + ": " + str(exc)[:300]
            timer.cancel()  # finished first: the test fails on "finished", not here
            timer.join()
            late = time.perf_counter() - start - delay
            print(json.dumps([name, delay, out, late]), flush=True)
    """
)


@pytest.mark.timeout(180)
def test_item1_keyboard_interrupt_propagates_from_compiler_tuning_training_studies(
    tmp_path,
) -> None:
    env = dict(os.environ, HEDGEDYN_JIT_CACHE=str(tmp_path / "jit"), OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = str(Path(hd.__file__).parents[1])
    tasks = ["compile", "tune", "train", "study"]
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, *tasks],
        capture_output=True,
        text=True,
        timeout=170,
        check=False,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [r[0] for r in rows] == [t for t in tasks for _ in range(2)]
    for name, delay, out, late in rows:
        assert out == "KeyboardInterrupt", (name, delay, out)
        assert late < 1.5, (name, delay, late)
    assert not list((tmp_path / "jit").glob("*.so")), "an interrupted compilation left a library"


def test_an_interrupt_inside_the_capture_set_up_is_undone(monkeypatch, capfd) -> None:
    # a Ctrl-C between the set-up's statements: the with block is never entered, its exit
    # never runs; the interruptible context around it restores stderr (the report shows)
    from hedgedyn import _native

    real = sys.stderr

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(_native, "_sink", interrupted)
    with pytest.raises(KeyboardInterrupt), interruptible(), captured_stderr():
        pass
    assert sys.stderr is real and _native._CAPTURES == []
    os.write(2, b"visible\n")
    assert capfd.readouterr().err == "visible\n"
