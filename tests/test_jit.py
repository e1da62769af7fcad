"""Tests of compiling CasADi Functions to C (hedgedyn/_jit.py), the package's JIT utility.

Oracles: CasADi's own virtual machine evaluating the same Function; the cache directory's
content; a fresh process that is not allowed to run a compiler (it must load the cached
library).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import casadi as ca
import numpy as np
import pytest
from conftest import raises

from hedgedyn._jit import (
    JIT_FLAGS,
    ROW_CHUNK,
    c_compiler,
    compile_function,
    jit_cache_dir,
    map_rows,
)

needs_cc = pytest.mark.skipif(c_compiler() is None, reason="no C compiler")

_PROBE = """
import casadi as ca
x = ca.SX.sym("x", 3)
f = ca.Function("cache_probe", [x], [ca.fmin(ca.sin(x) * x[0], 0.3) + ca.exp(x)])
"""


def _probe() -> ca.Function:
    namespace: dict = {}
    exec(_PROBE, namespace)
    return namespace["f"]


@needs_cc
def test_compile_function_caches_by_source_and_leaves_cwd_clean(tmp_path, monkeypatch) -> None:
    cache, work = tmp_path / "cache", tmp_path / "work"
    work.mkdir()
    monkeypatch.setenv("HEDGEDYN_JIT_CACHE", str(cache))
    monkeypatch.chdir(work)
    assert jit_cache_dir() == cache
    f = _probe()
    g = compile_function(f)
    assert g.name() == "cache_probe" and g.name_in() == f.name_in()
    libs = list(cache.glob("cache_probe_*.so"))
    assert len(libs) == 1
    v = np.array([0.2, -1.0, 2.5])
    np.testing.assert_allclose(np.asarray(g(v)).ravel(), np.asarray(f(v)).ravel(), rtol=1e-15)
    assert list(work.iterdir()) == []  # no sources or objects in the working directory
    # A second build in another process (which starts with an empty memo) loads the library:
    # it may not run the compiler.
    script = textwrap.dedent(
        f"""
        import subprocess
        import numpy as np

        def no_compiler(*args, **kwargs):
            raise AssertionError("recompiled although the library is cached")

        subprocess.run = no_compiler
        from hedgedyn._jit import compile_function
        {textwrap.indent(_PROBE, "        ").strip()}
        g = compile_function(f)
        print(float(np.asarray(g([0.2, -1.0, 2.5]))[0, 0]))
        """
    )
    env = {**os.environ, "HEDGEDYN_JIT_CACHE": str(cache)}
    proc = subprocess.run(
        [sys.executable, "-c", script], cwd=work, env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout) == pytest.approx(float(np.asarray(f(v))[0, 0]), rel=1e-15)
    assert list(cache.glob("cache_probe_*.so")) == libs and list(work.iterdir()) == []
    # Another expression is another hash, hence another library.
    x = ca.SX.sym("x", 3)
    compile_function(ca.Function("cache_probe", [x], [2 * x]))
    assert len(list(cache.glob("cache_probe_*.so"))) == 2
    # Other flags are another library too.
    compile_function(f, flags=tuple(fl for fl in JIT_FLAGS if fl != "-O3"))
    assert len(list(cache.glob("cache_probe_*.so"))) == 3
    # So is the same Function with its Jacobian in the library.
    compile_function(f, with_jacobian=True)
    assert len(list(cache.glob("cache_probe_*.so"))) == 4


def test_no_compiler_raises_a_compiler_error(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # no gcc, cc or clang there
    monkeypatch.setenv("HEDGEDYN_JIT_CACHE", str(tmp_path / "cache"))
    assert c_compiler() is None
    with raises(RuntimeError, match="no C compiler"):
        compile_function(_probe())


@needs_cc
def test_failing_compilation_raises_with_the_compilers_message(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("HEDGEDYN_JIT_CACHE", str(tmp_path / "cache"))
    x = ca.SX.sym("x")
    f = ca.Function("bad_flags_probe", [x], [x + 1])
    with raises(RuntimeError, match="compiling bad_flags_probe failed"):
        compile_function(f, flags=("-shared", "-fPIC", "--no-such-flag-for-hedgedyn"))
    assert not list((tmp_path / "cache").glob("*.so"))  # no half-written library left


def test_cache_dir_from_xdg(tmp_path, monkeypatch) -> None:
    monkeypatch.delenv("HEDGEDYN_JIT_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert jit_cache_dir() == tmp_path / "hedgedyn" / "jit"
    assert (tmp_path / "hedgedyn" / "jit").is_dir()


def _rows_probe() -> ca.Function:
    x, y, p = ca.SX.sym("x", 3), ca.SX.sym("y"), ca.SX.sym("p", 2)
    out = ca.vertcat(ca.sin(x) * p[0] + y, p[1] * ca.sum1(x))
    return ca.Function("rows_probe", [x, y, p], [out, x[0] * y, ca.SX(0, 1)])


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty library cache, on disk and in this process's memo."""
    import hedgedyn._jit as jit_module

    monkeypatch.setenv("HEDGEDYN_JIT_CACHE", str(tmp_path))
    monkeypatch.setattr(jit_module, "_LOADED", {})
    monkeypatch.setattr(jit_module, "_ROW_MAPS", {})
    return tmp_path


@pytest.mark.parametrize("jit", [pytest.param(True, marks=needs_cc), False])
@pytest.mark.parametrize("n", [0, 1, ROW_CHUNK - 1, ROW_CHUNK, ROW_CHUNK + 1, 3 * ROW_CHUNK + 7])
def test_map_rows_against_numpy(fresh_cache, jit: bool, n: int) -> None:
    # Chunks, the padded last chunk and a shared input against the formula in NumPy.
    tmp_path = fresh_cache
    rng = np.random.default_rng(n)
    X, Y, P = rng.normal(size=(n, 3)), rng.normal(size=(n, 1)), np.array([2.0, -3.0])
    f = _rows_probe()
    expect = np.column_stack([np.sin(X) * P[0] + Y, P[1] * X.sum(axis=1)])
    for _ in range(2):  # with jit, the second call runs compiled code
        a, b, empty = map_rows(f, X, Y, P, shared=(2,), jit=jit)
        assert a.shape == (n, 4) and b.shape == (n, 1) and empty.shape == (n, 0)
        np.testing.assert_allclose(a, expect, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(b[:, 0], X[:, 0] * Y[:, 0], rtol=1e-14, atol=1e-14)
    assert bool(list(tmp_path.glob("rows_probe_rows_*.so"))) is (jit and n > 0)


@needs_cc
def test_map_rows_second_use_counts_across_processes(fresh_cache, monkeypatch) -> None:
    # An identical Function built again (here: as a new process would, memos emptied) is its
    # second use: compiled then, because the first use left a marker in the cache.
    import hedgedyn._jit as jit_module

    X, Y, P = np.ones((10, 3)), np.ones((10, 1)), np.array([1.0, 2.0])
    map_rows(_rows_probe(), X, Y, P, shared=(2,))
    assert not list(fresh_cache.glob("rows_probe_rows_*.so"))
    assert len(list(fresh_cache.glob("rows_probe_rows_*.used"))) == 1
    monkeypatch.setattr(jit_module, "_LOADED", {})
    monkeypatch.setattr(jit_module, "_ROW_MAPS", {})
    map_rows(_rows_probe(), X, Y, P, shared=(2,))
    assert len(list(fresh_cache.glob("rows_probe_rows_*.so"))) == 1


@needs_cc
def test_map_rows_compiles_on_second_use_or_from_the_cache(fresh_cache, monkeypatch) -> None:
    import hedgedyn._jit as jit_module

    tmp_path = fresh_cache
    X, Y, P = np.ones((10, 3)), np.ones((10, 1)), np.array([1.0, 2.0])
    f = _rows_probe()
    map_rows(f, X, Y, P, shared=(2,))
    assert not list(tmp_path.glob("rows_probe_rows_*.so"))  # once: the virtual machine
    map_rows(f, X, Y, P, shared=(2,))
    assert len(list(tmp_path.glob("rows_probe_rows_*.so"))) == 1  # again: compiled

    def no_compiler(*args, **kwargs):
        raise AssertionError("compiled although the library is on disk")

    monkeypatch.setattr(jit_module.subprocess, "run", no_compiler)
    monkeypatch.setattr(jit_module, "_LOADED", {})  # as a new process: only the disk
    g = _rows_probe()  # the same Function built again: its library is loaded at once
    a, _, _ = map_rows(g, X, Y, P, shared=(2,))
    np.testing.assert_allclose(a[0], [np.sin(1.0) + 1.0] * 3 + [6.0], rtol=1e-14)
    assert jit_module._ROW_MAPS[(id(g), (2,), True)][2] is True


def test_map_rows_refuses_bad_input() -> None:
    f = _rows_probe()
    X, Y, P = np.zeros((5, 3)), np.zeros((5, 1)), np.zeros(2)
    with raises(ValueError, match="input 1 \\('i1'\\) of rows_probe needs shape \\(5, 1\\)"):
        map_rows(f, X, np.zeros((4, 1)), P, shared=(2,), jit=False)
    with raises(ValueError, match="input 0 .* needs shape \\(3, 3\\), got \\(3, 5\\)"):
        map_rows(f, X.T.copy(), Y, P, shared=(2,), jit=False)  # transposed: refused
    with raises(ValueError, match="input 2 .* needs shape \\(2,\\)"):
        map_rows(f, X, Y, np.zeros(3), shared=(2,), jit=False)
    with raises(ValueError, match="takes 3 inputs, got 2"):
        map_rows(f, X, Y, jit=False)
    with raises(ValueError, match="some but not all"):
        map_rows(f, X[0], Y[0], P, shared=(0, 1, 2), jit=False)
    bad = X.copy()
    bad[3, 1] = np.nan
    with raises(ValueError, match="input 0 \\('i0'\\) of rows_probe is not finite at row 3"):
        map_rows(f, bad, Y, P, shared=(2,), jit=False)


@pytest.mark.parametrize("jit", [pytest.param(True, marks=needs_cc), False])
def test_map_rows_evaluates_sparse_functions_densely(fresh_cache, jit: bool) -> None:
    # A structural zero in an output (and a sparse input) must not shift the values after it.
    x = ca.SX.sym("x", 3)
    s = ca.SX.sym("s", ca.Sparsity.triplet(3, 1, [0, 2], [0, 0]))  # entry 1 structurally 0
    f = ca.Function("sparse_probe", [x, s], [ca.vertcat(x[0], ca.SX(1, 1), x[2] + s[2]), s])
    rng = np.random.default_rng(5)
    X, S = rng.normal(size=(700, 3)), rng.normal(size=(700, 3))
    for _ in range(2):
        a, b = map_rows(f, X, S, jit=jit)
        np.testing.assert_array_equal(a[:, 1], 0.0)
        np.testing.assert_allclose(a[:, 0], X[:, 0], rtol=0, atol=0)
        np.testing.assert_allclose(a[:, 2], X[:, 2] + S[:, 2], rtol=1e-15)
        np.testing.assert_allclose(b, S * [1.0, 0.0, 1.0], rtol=0, atol=0)  # outside: dropped


def test_map_rows_without_a_compiler_uses_the_virtual_machine(fresh_cache, monkeypatch) -> None:
    monkeypatch.setenv("PATH", str(fresh_cache))  # no gcc, cc or clang there
    f = _rows_probe()
    X, Y, P = np.ones((10, 3)), np.ones((10, 1)), np.array([1.0, 2.0])
    for _ in range(3):  # never a CompilerError: there is nothing to compile with
        a, _, _ = map_rows(f, X, Y, P, shared=(2,))
        np.testing.assert_allclose(a[0], [np.sin(1.0) + 1.0] * 3 + [6.0], rtol=1e-14)
    assert not list(fresh_cache.glob("*.so"))


@needs_cc
def test_map_rows_falls_back_with_a_warning_when_the_compiler_fails(
    fresh_cache, monkeypatch
) -> None:
    import hedgedyn._jit as jit_module
    from hedgedyn.errors import HedgedynWarning

    def broken(*args, **kwargs):
        return subprocess.CompletedProcess(args, 1, "", "cc: fatal error: broken on purpose")

    monkeypatch.setattr(jit_module.subprocess, "run", broken)
    f = _rows_probe()
    X, Y, P = np.ones((10, 3)), np.ones((10, 1)), np.array([1.0, 2.0])
    map_rows(f, X, Y, P, shared=(2,))
    with pytest.warns(HedgedynWarning, match="broken on purpose.*virtual machine"):
        a, _, _ = map_rows(f, X, Y, P, shared=(2,))
    np.testing.assert_allclose(a[0], [np.sin(1.0) + 1.0] * 3 + [6.0], rtol=1e-14)
