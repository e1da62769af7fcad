"""Batched runs on every core: many rows through one function, in batches, on a pool.

A study is many evaluations of one function on rows that differ only in numbers (plant
parameters, controller gains, an initial state, a disturbance): a sweep's
:class:`~hedgedyn.studies.sweep.RunSpec`, a sensitivity study's factor quantiles. What is
expensive to set up -- the plant's structure, its compiled loops, the controllers -- is the
same for every row, so it is built once per worker process and kept there (each module's own
per-process cache, e.g. :func:`hedgedyn.studies.sweep.run_one`'s and
:func:`hedgedyn.studies.sensitivity.evaluate`'s), and the rows are sent to the workers in
*batches*: one task carries ``batch_size`` rows, so the dispatch and serialisation cost is paid
per batch, not per row.

:func:`run_batch` returns the results in row order; :func:`iter_batches` yields them as each
batch finishes (what a resumable sweep journals). Backends (:data:`BACKENDS`):

``"inprocess"``
    One row after another in this process (no pickling: any callable).
``"process"``
    A local :class:`~concurrent.futures.ProcessPoolExecutor` (``spawn`` start method), one
    process per core by default. The workers end with the calling process, even when it is
    killed with SIGKILL (:func:`die_with_parent`); Ctrl-C terminates them at once.
``"dask"``
    :mod:`dask.distributed`: the scheduler at ``scheduler``, or a
    :class:`~dask.distributed.LocalCluster` of ``workers`` single-threaded processes made for
    the call -- the same batches, for a study that outgrows one machine.

For the ``process`` and ``dask`` backends the function and the rows must be picklable, the
function *by reference* (a module-level function or a :func:`functools.partial` of one; not a
lambda or a function defined in ``__main__`` of an interactive session), and a script that
uses them must guard its entry point with ``if __name__ == "__main__":`` (``spawn`` imports it
again in every worker).

Throughput on the project's 2-core machine is measured by ``benchmarks/sweep_bench.py``
(batched rows on 2 workers against 1, in the same run).
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Final

from hedgedyn._checks import positive_int
from hedgedyn._native import check_interrupt, interrupts_as_themselves
from hedgedyn.errors import HedgedynError, InputError, MissingDependencyError

__all__ = [
    "BACKENDS",
    "BatchError",
    "RowError",
    "default_batch_size",
    "die_with_parent",
    "iter_batches",
    "run_batch",
]

#: Execution backends of :func:`run_batch`.
BACKENDS: Final[tuple[str, ...]] = ("inprocess", "process", "dask")
#: Batches per worker that :func:`default_batch_size` aims at (load balance at the end).
_BATCHES_PER_WORKER: Final[int] = 4
#: Largest default batch (a batch's rows come back together: this bounds what an
#: interruption loses).
_MAX_BATCH: Final[int] = 32


class BatchError(HedgedynError, RuntimeError):
    """A batch could not be run: the pool broke (a worker died) or a row raised.

    ``index`` is the row's index in the input (None when the failure is not a row's).
    """

    def __init__(self, message: str, index: int | None = None) -> None:
        super().__init__(message)
        self.index = index
        """Index of the row that raised, or None."""

    def __reduce__(self) -> tuple[Any, ...]:
        # raised in a worker, unpickled in the caller: keep the index
        return (type(self), (str(self), self.index))


class RowError:
    """The exception of one row, returned in its place by ``errors="return"``.

    Holds the exception's type name and message (exceptions themselves do not always
    survive pickling between processes).
    """

    __slots__ = ("kind", "message")

    def __init__(self, exc: BaseException) -> None:
        self.kind = type(exc).__name__
        """Name of the exception's type, e.g. ``"SimulationError"``."""
        self.message = str(exc)
        """Its message."""

    def __repr__(self) -> str:
        return f"RowError({self.kind}: {self.message})"

    def __str__(self) -> str:
        return f"{self.kind}: {self.message}"


def default_batch_size(n_rows: int, workers: int) -> int:
    """Rows per batch: about four batches per worker, between 1 and 32 rows.

    Four batches per worker keep every worker busy to the end when rows differ in cost;
    at most 32 rows per batch, so that an interrupted study loses little.
    """
    n = positive_int(n_rows, "n_rows") if n_rows else 0
    w = positive_int(workers, "workers")
    if n == 0:
        return 1
    return max(1, min(_MAX_BATCH, math.ceil(n / (w * _BATCHES_PER_WORKER))))


def _apply(
    function: Callable[[Any], Any], rows: Sequence[Any], errors: str, start: int
) -> list[Any]:
    """Run ``function`` on each row of one batch (in a worker); exceptions per ``errors``.

    ``start`` is the index of the batch's first row, which a :class:`BatchError` names.
    """
    out = []
    for k, row in enumerate(rows):
        try:
            out.append(function(row))
        except Exception as exc:
            check_interrupt()  # a Ctrl-C that native code made an exception of
            if errors == "return":  # in the row's place, by request
                out.append(RowError(exc))
                continue
            raise BatchError(
                f"row {start + k} raised {type(exc).__name__}: {exc}", start + k
            ) from exc
    return out


# ---------------------------------------------------------------------------- workers
_PR_SET_PDEATHSIG: Final[int] = 1  # <linux/prctl.h>
_PARENT_POLL_S: Final[float] = 0.5  # how often a worker without prctl checks its parent


def _watch_parent(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(1)  # the parent is gone: no one reads this worker's results
        time.sleep(_PARENT_POLL_S)


def die_with_parent(parent: int) -> None:
    """Pool initializer: the worker ends when the process ``parent`` ends, even by SIGKILL.

    On Linux the kernel kills the worker when its parent dies (``prctl(PR_SET_PDEATHSIG,
    SIGKILL)``, through :mod:`ctypes`); elsewhere, or if that call fails, a daemon thread polls
    the parent's pid every 0.5 s. Without this, a worker of a killed study waits for work
    forever and keeps :mod:`multiprocessing`'s resource tracker alive with it.
    """
    armed = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
        except (OSError, AttributeError):  # pragma: no cover - a libc without prctl
            armed = False
    if os.getppid() != parent:  # the parent died before the worker got here
        os._exit(1)
    if not armed:  # pragma: no cover - macOS, Windows
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _check(
    backend: str, workers: int | None, batch_size: int | None, scheduler: str | None, errors: str
) -> None:
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if workers is not None:
        positive_int(workers, "workers")
    if batch_size is not None:
        positive_int(batch_size, "batch_size")
    if scheduler is not None and backend != "dask":
        raise InputError(f"scheduler={scheduler!r} needs backend='dask', got {backend!r}")
    if errors not in ("raise", "return"):
        raise InputError(f"errors must be 'raise' or 'return', got {errors!r}")


def _batches(n: int, size: int) -> list[range]:
    return [range(i, min(i + size, n)) for i in range(0, n, size)]


def _iter_process(
    function: Callable, rows: Sequence[Any], batches: list[range], workers: int, errors: str
) -> Iterator[tuple[int, Any]]:
    import multiprocessing as mp

    pool = cf.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp.get_context("spawn"),
        initializer=die_with_parent,
        initargs=(os.getpid(),),
    )
    try:
        futures = {
            pool.submit(_apply, function, [rows[i] for i in b], errors, b.start): b
            for b in batches
        }
        for fut in cf.as_completed(futures):
            b = futures[fut]
            try:
                results = fut.result()
            except cf.process.BrokenProcessPool as exc:
                raise BatchError(
                    f"the process pool broke while running rows {b.start}..{b.stop - 1} ({exc})",
                    None,
                ) from exc
            yield from zip(b, results, strict=True)
    except BaseException:
        # Interrupted (Ctrl-C, SIGTERM, a consumer that stopped): stop the workers now
        # rather than let them finish batches whose results would be thrown away.
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.terminate()
        for proc in processes:
            proc.join(timeout=5)
        raise
    pool.shutdown(wait=True)


def _iter_dask(
    function: Callable,
    rows: Sequence[Any],
    batches: list[range],
    workers: int | None,
    scheduler: str | None,
    errors: str,
) -> Iterator[tuple[int, Any]]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise MissingDependencyError(
            "the dask backend needs dask.distributed: pip install 'dask[distributed]'"
        ) from exc
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers or 2, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futures = {
            client.submit(_apply, function, [rows[i] for i in b], errors, b.start, pure=False): b
            for b in batches
        }
        for fut in as_completed(list(futures)):
            b = futures[fut]
            try:
                results = fut.result()
            except BatchError:
                raise
            except Exception as exc:  # e.g. KilledWorker: the batch took its workers down
                if errors == "raise":
                    raise BatchError(
                        f"rows {b.start}..{b.stop - 1} failed on the cluster: "
                        f"{type(exc).__name__}: {exc}",
                        b.start,
                    ) from exc
                results = [RowError(exc)] * len(b)
            yield from zip(b, results, strict=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def iter_batches(
    function: Callable[[Any], Any],
    rows: Sequence[Any],
    *,
    backend: str = "process",
    workers: int | None = None,
    batch_size: int | None = None,
    scheduler: str | None = None,
    errors: str = "raise",
) -> Iterator[tuple[int, Any]]:
    """Evaluate ``function`` on every row, yielding ``(index, result)`` as batches finish.

    Parameters are those of :func:`run_batch`. The results of one batch come together, in
    the batch's order; batches come in the order they finish (``inprocess``: row order).
    Closing the iterator early (or Ctrl-C while it waits) terminates the pool's workers.
    """
    _check(backend, workers, batch_size, scheduler, errors)
    rows = list(rows)
    if not rows:
        return
    if backend == "inprocess":
        for i, row in enumerate(rows):
            yield i, _apply(function, [row], errors, i)[0]
        return
    n_workers = workers or (os.cpu_count() or 1)
    size = batch_size or default_batch_size(len(rows), n_workers)
    batches = _batches(len(rows), size)
    if backend == "process":
        yield from _iter_process(function, rows, batches, n_workers, errors)
    else:
        yield from _iter_dask(function, rows, batches, workers, scheduler, errors)


@interrupts_as_themselves
def run_batch(
    function: Callable[[Any], Any],
    rows: Sequence[Any],
    *,
    backend: str = "process",
    workers: int | None = None,
    batch_size: int | None = None,
    scheduler: str | None = None,
    errors: str = "raise",
    progress: bool = False,
    label: str = "batch",
) -> list[Any]:
    """Evaluate ``function`` on every row, in batches, on every core; results in row order.

    Parameters
    ----------
    function : callable
        ``function(row) -> result``. For ``process`` and ``dask`` it must be picklable by
        reference (module docstring); it should keep what all rows share (a plant's
        structure, compiled loops) in a per-process cache, which then serves every batch the
        worker runs.
    rows : sequence
        The rows (picklable for ``process`` and ``dask``).
    backend : {"inprocess", "process", "dask"}
    workers : int, optional
        Processes of the pool or of the LocalCluster; default the CPU count
        (:func:`os.cpu_count`) for ``process``, 2 for a LocalCluster. Ignored when
        ``scheduler`` is given.
    batch_size : int, optional
        Rows per task; default :func:`default_batch_size` (about four batches per worker,
        at most 32 rows).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); ``backend="dask"`` only.
    errors : {"raise", "return"}
        What a row's exception does: ``"raise"`` stops the call with a :class:`BatchError`
        naming the row (``process``: the exception's type and message as raised in the
        worker); ``"return"`` puts a :class:`RowError` in the row's place and goes on.
    progress : bool
        Show a tqdm progress bar (one step per row).
    label : str
        The bar's label.

    Returns
    -------
    list
        ``[function(row) for row in rows]``, whatever the backend and the number of workers
        (for a function that depends on its row only).

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown backend or ``errors``, a non-positive ``workers`` or ``batch_size``, or
        a ``scheduler`` without ``backend="dask"`` (checked before any row runs).
    BatchError
        If a row raises (``errors="raise"``) or the process pool breaks.
    """
    from tqdm import tqdm

    _check(backend, workers, batch_size, scheduler, errors)
    rows = list(rows)
    out: list[Any] = [None] * len(rows)
    bar = tqdm(total=len(rows), desc=label, unit="row", disable=not progress)
    try:
        for i, result in iter_batches(
            function,
            rows,
            backend=backend,
            workers=workers,
            batch_size=batch_size,
            scheduler=scheduler,
            errors=errors,
        ):
            out[i] = result
            bar.update(1)
    finally:
        bar.close()
    return out
