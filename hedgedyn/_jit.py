"""Compiling CasADi Functions to C: the compiler, its flags, the on-disk cache, scratch space.

CasADi's ``shell`` JIT compiler writes ``<jit_name>*.c`` (and temporary objects) into the
current working directory -- for integrators it ignores ``jit_options.directory`` -- and removes
some of them only when the Function is destroyed. Functions that JIT are therefore built inside
:func:`scratch_dir`, which switches to one temporary directory per process
(``<tmp>/hedgedyn_jit_<pid>``) and back: nothing lands in the user's working directory, and
CasADi can still clean up after itself later.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path

import casadi as ca
import numpy as np

from hedgedyn._native import check_interrupt, interruptible
from hedgedyn.errors import CompilerError, HedgedynWarning, InputError, SolverError

__all__ = [
    "JIT_FLAGS",
    "c_compiler",
    "compile_function",
    "evaluate_dense",
    "jit_cache_dir",
    "load_cached",
    "map_rows",
    "scratch_dir",
]


@contextlib.contextmanager
def scratch_dir() -> Iterator[str]:
    """Run the body in the process's JIT scratch directory (created if needed)."""
    path = os.path.join(tempfile.gettempdir(), f"hedgedyn_jit_{os.getpid()}")
    os.makedirs(path, exist_ok=True)
    old = os.getcwd()
    os.chdir(path)
    try:
        yield path
    finally:
        os.chdir(old)


def c_compiler() -> str | None:
    """The C compiler CasADi's ``shell`` JIT and :func:`compile_function` use, or None.

    Looked up once per value of ``$PATH`` (a run asks for it once per segment: ``which``
    costs 0.15 ms a name)."""
    key = os.environ.get("PATH", "")
    if key not in _COMPILERS:
        _COMPILERS[key] = next(
            (path for name in ("gcc", "cc", "clang") if (path := shutil.which(name))), None
        )
    return _COMPILERS[key]


_COMPILERS: dict[str, str | None] = {}


#: C compiler flags of :func:`compile_function`.
#:
#: - ``-fno-semantic-interposition``: CasADi's generated helpers (``casadi_fmin``, ``casadi_sq``
#:   ...) are global symbols; in a ``-fPIC`` library GCC would otherwise call each through the
#:   PLT instead of inlining it. Measured 8x on the 49-rule fuzzy system (7.4 -> 0.93 us per
#:   evaluation, ``docs/theory/performance.rst``).
#: - ``-ffinite-math-only -fno-signed-zeros -fno-math-errno``: ``fmin``/``fmax`` (the fuzzy
#:   inference, every saturation) become single ``minsd``/``maxsd`` instructions instead of
#:   libm calls; values are unchanged for finite numbers. Non-finite states are still caught
#:   after the run (NaN propagates through the arithmetic), but a NaN reaching a saturation
#:   may come out clipped, so such a run fails at a later sample than it went wrong.
JIT_FLAGS: tuple[str, ...] = (
    "-O3",
    "-fPIC",
    "-shared",
    "-fno-semantic-interposition",
    "-fno-math-errno",
    "-ffinite-math-only",
    "-fno-signed-zeros",
)

_LOADED: dict[str, ca.Function] = {}


def jit_cache_dir() -> Path:
    """Directory of the compiled libraries of :func:`compile_function` (created if needed).

    ``$HEDGEDYN_JIT_CACHE`` if set, else ``$XDG_CACHE_HOME/hedgedyn/jit`` (by default
    ``~/.cache/hedgedyn/jit``); the process's JIT scratch directory if that is not writable.
    Libraries are named by a hash of their serialised Function, the flags and the compiler, so
    a stale entry is never used and the directory can be deleted at any time.
    """
    env = os.environ.get("HEDGEDYN_JIT_CACHE")
    if env:
        path = Path(env)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = Path(base) / "hedgedyn" / "jit"
    try:
        path.mkdir(parents=True, exist_ok=True)
        if os.access(path, os.W_OK):
            return path
    except OSError:
        pass
    with scratch_dir() as tmp:
        return Path(tmp)


def _compiler() -> str:
    cc = c_compiler()
    if cc is None:
        raise CompilerError("no C compiler (gcc, cc or clang) on the PATH: use jit=False")
    return cc


def _identity(fn: ca.Function) -> str:
    """What names ``fn`` in the cache: CasADi's serialisation of it (its whole graph and
    constants; about 8x cheaper than generating its C source, which for the ANFIS-PID loop's
    lookup tables is 8.5 MB and 0.23 s), or the C source if it cannot be serialised."""
    try:
        return "serialized:" + fn.serialize()
    except RuntimeError:
        gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
        gen.add(fn)
        return "source:" + gen.dump()


def _library(
    fn: ca.Function, flags: tuple[str, ...], with_jacobian: bool, cc: str
) -> tuple[str, Path]:
    """The cache key of ``fn`` compiled with ``flags`` by ``cc``, and its library's path."""
    digest = hashlib.sha256(
        "\n".join(
            [
                _identity(fn),
                f"with_jacobian={bool(with_jacobian)}",
                " ".join(flags),
                cc,
                ca.__version__,
                platform.machine(),
                platform.system(),
            ]
        ).encode()
    ).hexdigest()[:20]
    return digest, jit_cache_dir() / f"{fn.name()}_{digest}.so"


def load_cached(
    fn: ca.Function, *, flags: tuple[str, ...] = JIT_FLAGS, with_jacobian: bool = False
) -> ca.Function | None:
    """``fn`` compiled, if :func:`compile_function` has built it before (in any process);
    None otherwise, or without a C compiler. It never runs the compiler."""
    cc = c_compiler()
    if cc is None:
        return None
    digest, lib = _library(fn, flags, with_jacobian, cc)
    if digest in _LOADED:
        return _LOADED[digest]
    if not lib.exists():
        return None
    loaded = ca.external(fn.name(), str(lib))
    _LOADED[digest] = loaded
    return loaded


def compile_function(
    fn: ca.Function, *, flags: tuple[str, ...] = JIT_FLAGS, with_jacobian: bool = False
) -> ca.Function:
    """``fn`` generated to C, compiled once and loaded as a :func:`casadi.external`.

    The shared library is cached in :func:`jit_cache_dir` under a SHA-256 hash of the
    Function's serialisation (its graph and constants), the flags, the compiler and the CasADi
    version (the C source is generated only on a miss): the same Function built
    again (in this or a later process) is loaded without recompiling. Sources and compiler
    temporaries go to :func:`hedgedyn._jit.scratch_dir`, never to the working directory.

    Parameters
    ----------
    fn : casadi.Function
        A Function that CasADi can generate code for (SX or MX, no Python callbacks and no
        integrator plugins).
    flags : tuple of str
        Compiler flags (:data:`JIT_FLAGS`).
    with_jacobian : bool
        Also generate ``fn.jacobian()`` (CasADi names it ``jac_<name>``) into the library, so
        that solvers using the loaded Function (e.g. IDAS with a compiled DAE) get its exact
        Jacobian in C instead of finite differences.

    Returns
    -------
    casadi.Function
        Same name, inputs and outputs as ``fn``.

    Raises
    ------
    hedgedyn.errors.CompilerError
        If there is no C compiler or it fails (with its message).
    KeyboardInterrupt
        On Ctrl-C (or the CLI's SIGTERM) while the compiler runs, as itself: the compiler is
        stopped and nothing is left in the cache.
    """
    name = fn.name()
    cc = _compiler()
    digest, lib = _library(fn, flags, with_jacobian, cc)
    if digest in _LOADED:
        return _LOADED[digest]
    if not lib.exists():
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        gen.add(fn)
        if with_jacobian:
            gen.add(fn.jacobian())
        source = gen.dump()
        with interruptible(), scratch_dir() as tmp:
            src = Path(tmp) / f"{name}_{digest}.c"
            fd, partial = tempfile.mkstemp(suffix=".so", dir=lib.parent)
            os.close(fd)
            try:
                src.write_text(source)
                # Ctrl-C reaches the compiler too (the terminal signals the process group):
                # subprocess.run then kills it and re-raises the KeyboardInterrupt here
                proc = subprocess.run(
                    [cc, *flags, "-o", partial, str(src)],
                    capture_output=True,
                    text=True,
                    check=False,
                )
                if proc.returncode != 0:
                    check_interrupt()  # the compiler died of the user's signal
                    why = proc.stderr.strip()[-2000:]
                    if proc.returncode < 0:
                        why = f"{cc} was killed by signal {-proc.returncode}. {why}".strip()
                    raise CompilerError(f"compiling {name} failed: {why}")
                os.replace(partial, lib)  # atomic: concurrent processes never load half a file
            finally:
                for path in (partial, src):
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(path)
    loaded = ca.external(name, str(lib))
    _LOADED[digest] = loaded
    return loaded


def _solver_message(exc: BaseException) -> str:
    """The informative line of a CasADi/SUNDIALS error (e.g. ``IDASolve returned ...``)."""
    text = str(exc).strip()
    for line in reversed(text.splitlines()):
        if "returned" in line or "IDA" in line:
            return line.split(": ", 1)[-1].strip()
    return text.splitlines()[-1] if text else type(exc).__name__


def evaluate_dense(
    fn: ca.Function, *args: object, stats: dict | None = None
) -> tuple[np.ndarray, ...]:
    """Evaluate ``fn`` numerically into NumPy buffers (CasADi's ``Function.buffer``).

    Converting large CasADi matrices to NumPy costs about 10x the copy itself; with buffers
    the outputs are written straight into NumPy arrays. Each output ``(m, k)`` comes back
    *transposed*, as a C-ordered ``(k, m)`` array (time-major for the engines' ``(n, K)``
    outputs). Sparse inputs or outputs fall back to an ordinary call. ``stats``, if given,
    receives the Function's statistics of this evaluation (``Function.stats``).

    Raises
    ------
    hedgedyn.errors.SolverError
        If the evaluation fails (CasADi's return status).
    """
    dense = all(fn.sparsity_in(i).is_dense() for i in range(fn.n_in())) and all(
        fn.sparsity_out(i).is_dense() for i in range(fn.n_out())
    )
    if not dense:
        try:
            res = fn(*args)
        except RuntimeError as exc:
            raise SolverError(f"{fn.name()} failed: {exc}") from exc
        res = res if isinstance(res, (list, tuple)) else [res]
        if stats is not None:
            stats.update(fn.stats())
        return tuple(np.asarray(r, dtype=float).T.copy() for r in res)
    buf, run = fn.buffer()
    ins = []
    for i, a in enumerate(args):
        arr = np.asarray(a, dtype=float)
        rows, cols = fn.size1_in(i), fn.size2_in(i)
        if arr.size != rows * cols:
            raise InputError(
                f"input {i} of {fn.name()} needs {rows * cols} values, got {arr.size}"
            )
        # CasADi is column-major: (rows, cols) column-major == (cols, rows) C-ordered
        flat = np.ascontiguousarray(arr.reshape(rows, cols).T if arr.ndim == 2 else arr).ravel()
        ins.append(flat)
        buf.set_arg(i, memoryview(flat))
    outs = []
    for i in range(fn.n_out()):
        out = np.empty((fn.size2_out(i), fn.size1_out(i)))
        outs.append(out)
        buf.set_res(i, memoryview(out.reshape(-1)))
    try:
        run()
    except RuntimeError as exc:
        check_interrupt()  # a Ctrl-C inside the solver is not its failure
        err = SolverError(f"{fn.name()} failed: {_solver_message(exc)}")
        try:  # where the solver stopped (IDAS: tcur) and what it wrote until then
            err.stats = dict(buf.stats())
        except RuntimeError:
            err.stats = {}
        err.partial = tuple(outs)
        raise err from exc
    st = buf.stats()
    if stats is not None:
        stats.update(st)
    if buf.ret() != 0 or st.get("success") is False:
        raise SolverError(
            f"{fn.name()} failed: {st.get('return_status', 'return code ' + str(buf.ret()))}"
        )
    return tuple(outs)


#: Rows per call of the compiled chunk of :func:`map_rows` (the last chunk is padded).
ROW_CHUNK = 512

_ROW_MAPS: dict[tuple[int, tuple[int, ...], bool], tuple[ca.Function, ca.Function, bool]] = {}


def _dense(fn: ca.Function) -> ca.Function:
    """``fn`` with dense inputs and outputs (buffers are read and written as dense arrays:
    a structural zero would otherwise shift every value after it)."""
    if all(fn.sparsity_in(i).is_dense() for i in range(fn.n_in())) and all(
        fn.sparsity_out(i).is_dense() for i in range(fn.n_out())
    ):
        return fn
    xs = [ca.MX.sym(fn.name_in(i), fn.size1_in(i), fn.size2_in(i)) for i in range(fn.n_in())]
    ys = fn.call(xs)
    return ca.Function(
        f"{fn.name()}_dense", xs, [ca.densify(y) for y in ys], fn.name_in(), fn.name_out()
    )


def _row_chunk(fn: ca.Function, shared: tuple[int, ...], jit: bool) -> ca.Function:
    """``fn`` mapped over :data:`ROW_CHUNK` rows (inputs ``shared`` not mapped).

    With ``jit`` compiled to C (one library per Function, whatever the number of rows) from
    the Function's second use on (in this process or an earlier one), or at once if the
    library is on disk already: a Function evaluated once (e.g. the signals of a plant that
    one run of a parameter sweep builds) is not worth a compilation (0.15 s against 3 ms
    saved), one evaluated again is. If the compiler fails, the virtual machine evaluates it
    (the same numbers) and a :class:`~hedgedyn.errors.HedgedynWarning` says why.
    """
    key = (id(fn), shared, jit)
    hit = _ROW_MAPS.pop(key, None)  # re-inserted below: most recently used last
    if hit is not None and hit[0] is fn and (hit[2] or not jit):
        _ROW_MAPS[key] = hit
        return hit[1]
    first = hit is None or hit[0] is not fn
    chunk = _dense(fn).map(f"{fn.name()}_rows", "serial", ROW_CHUNK, list(shared), [])
    done = not jit
    cc = c_compiler() if jit else None
    if cc is not None:
        digest, lib = _library(chunk, JIT_FLAGS, False, cc)
        # A marker next to the libraries records a Function's first use, so that an identical
        # Function rebuilt later (e.g. by the next ``hedgedyn table1``) counts as its second.
        marker = lib.with_suffix(".used")
        seen = marker.exists()
        if not seen:
            with contextlib.suppress(OSError):
                marker.touch()
        if digest in _LOADED or lib.exists():
            if digest not in _LOADED:
                _LOADED[digest] = ca.external(chunk.name(), str(lib))
            chunk, done = _LOADED[digest], True
        elif not first or seen:
            try:
                chunk = compile_function(chunk)
            except CompilerError as exc:
                warnings.warn(
                    f"{exc}; evaluating {fn.name()} in CasADi's virtual machine",
                    HedgedynWarning,
                    stacklevel=3,
                )
            done = True
    elif jit:
        done = True  # no compiler: the virtual machine, for good
    if len(_ROW_MAPS) >= 64:
        _ROW_MAPS.pop(next(iter(_ROW_MAPS)))
    _ROW_MAPS[key] = (fn, chunk, done)
    return chunk


def map_rows(
    fn: ca.Function, *args: np.ndarray, shared: tuple[int, ...] = (), jit: bool | None = None
) -> list[np.ndarray]:
    """Evaluate ``fn`` at every row of its arguments, in compiled chunks.

    Parameters
    ----------
    fn : casadi.Function
        Column-vector inputs and outputs (sparse ones are evaluated densely).
    *args : numpy.ndarray
        One per input of ``fn``: for input ``i``, shape ``(N, fn.numel_in(i))`` (row ``k``
        is the ``k``-th evaluation; ``(N,)`` if the input is a scalar), or for ``i`` in
        ``shared`` the one value of that input for every row. Finite numbers.
    shared : tuple of int
        Inputs that are the same for every row (e.g. a controller's parameters); at least one
        input must not be shared.
    jit : bool or None
        Evaluate chunks of :data:`ROW_CHUNK` rows by ``fn`` mapped and compiled to C
        (:func:`compile_function`, cached on disk: one library per Function, whatever ``N``;
        compiled on the Function's second use, the first runs in the virtual machine unless
        the library is on disk); ``False``: by the same map in CasADi's virtual machine;
        ``None`` (default): compiled when a C compiler is present. Compiled, a
        111-instruction Function costs about 40 ns per row against 390 ns in the virtual
        machine mapped over all rows, and 160 ns for a compiled Function mapped by the
        virtual machine.

    Returns
    -------
    list of numpy.ndarray
        Per output ``j``, shape ``(N, fn.numel_out(j))``, C-ordered.

    Raises
    ------
    hedgedyn.errors.InputError
        For the wrong number of arguments, an argument of the wrong shape, a non-finite
        value (naming the input and the row), or every input shared.
    """
    shared = tuple(int(i) for i in shared)
    if len(args) != fn.n_in():
        raise InputError(f"{fn.name()} takes {fn.n_in()} inputs, got {len(args)}")
    if any(not 0 <= i < fn.n_in() for i in shared) or len(shared) >= fn.n_in():
        raise InputError(
            f"shared must name some but not all of the {fn.n_in()} inputs of {fn.name()}, "
            f"got {shared}"
        )
    if jit is None:
        jit = c_compiler() is not None
    N = next(np.shape(a)[0] if np.ndim(a) else -1 for i, a in enumerate(args) if i not in shared)
    ins = []
    for i, a in enumerate(args):
        arr = np.ascontiguousarray(a, dtype=np.float64)
        k = fn.numel_in(i)
        if i in shared:
            ok, want = arr.size == k, f"({k},)"
            arr = arr.reshape(k) if ok else arr
        else:
            want = f"({N}, {k})"
            if arr.ndim == 1 and k == 1:
                arr = arr.reshape(-1, 1)
            ok = arr.shape == (N, k)
        if not ok:
            raise InputError(
                f"input {i} ({fn.name_in(i)!r}) of {fn.name()} needs shape {want}, got "
                f"{np.shape(a)}"
            )
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(np.atleast_2d(arr)))[0]
            where = f" at row {bad[0]}" if i not in shared else ""
            raise InputError(
                f"input {i} ({fn.name_in(i)!r}) of {fn.name()} is not finite{where}: "
                f"{np.atleast_2d(arr)[bad[0]].tolist()}"
            )
        ins.append(arr)
    outs = [np.empty((N, fn.numel_out(j))) for j in range(fn.n_out())]
    if N == 0:
        return outs
    chunk = _row_chunk(fn, shared, jit)
    buf, trigger = chunk.buffer()
    pad_in = [
        None if i in shared else np.empty((ROW_CHUNK, a.shape[1])) for i, a in enumerate(ins)
    ]
    pad_out = [np.empty((ROW_CHUNK, o.shape[1])) for o in outs]
    for i in shared:
        buf.set_arg(i, memoryview(ins[i]))
    for s in range(0, N, ROW_CHUNK):
        e = min(s + ROW_CHUNK, N)
        full = e - s == ROW_CHUNK
        for i, a in enumerate(ins):
            if i in shared:
                continue
            if full:
                buf.set_arg(i, memoryview(a[s:e]))
            else:  # the last rows, padded with copies of the last one
                p = pad_in[i]
                p[: e - s] = a[s:e]
                p[e - s :] = a[e - 1]
                buf.set_arg(i, memoryview(p))
        for j, o in enumerate(outs):
            buf.set_res(j, memoryview(o[s:e] if full else pad_out[j]))
        trigger()
        if not full:
            for j, o in enumerate(outs):
                o[s:e] = pad_out[j][: e - s]
    return outs
