"""Tests of hedgedyn.studies.batch: batched rows on a process pool and on Dask.

Oracles: a row's result is known in closed form (``math.sqrt``, ``divmod``); the results must
come back in row order whatever the backend, the number of workers and the batch size; a row
that raises is named by its index. The throughput on 2 cores against 1 is measured by
benchmarks/sweep_bench.py, not asserted here (the machine is shared).
"""

from __future__ import annotations

import math
import os
from functools import partial

import pytest
from conftest import raises

from hedgedyn.studies import batch


def _pid_and_square(x: int) -> tuple[int, int]:
    return os.getpid(), x * x


def test_inprocess_results_in_row_order() -> None:
    rows = [1.0, 4.0, 9.0]
    assert batch.run_batch(math.sqrt, rows, backend="inprocess") == [1.0, 2.0, 3.0]
    assert batch.run_batch(math.sqrt, [], backend="inprocess") == []


def test_process_pool_batches_rows_on_every_worker() -> None:
    rows = list(range(12))
    got = dict(batch.iter_batches(_pid_and_square, rows, workers=2, batch_size=3))
    assert sorted(got) == rows  # every index once
    assert [got[i][1] for i in rows] == [x * x for x in rows]
    pids = [got[i][0] for i in rows]
    assert os.getpid() not in pids
    # a batch runs in one worker: rows 0-2, 3-5, ... each share a process
    for start in range(0, 12, 3):
        assert len(set(pids[start : start + 3])) == 1


def test_results_in_row_order_and_a_row_that_raises_is_named() -> None:
    # builtins (pickled by reference, no test module to import in the workers)
    out = batch.run_batch(partial(divmod, 17), [2, 3, 5], backend="process", workers=2)
    assert out == [(8, 1), (5, 2), (3, 2)]
    rows = [4.0, 1.0, -1.0, 9.0]  # math.sqrt(-1.0) raises ValueError
    for backend in ("inprocess", "process"):
        with raises(batch.BatchError, match="row 2 raised ValueError: math domain") as info:
            batch.run_batch(math.sqrt, rows, backend=backend, workers=1, batch_size=2)
        assert info.value.index == 2
    out = batch.run_batch(math.sqrt, rows, backend="process", workers=1, errors="return")
    assert out[:2] == [2.0, 1.0] and out[3] == 3.0
    assert isinstance(out[2], batch.RowError) and out[2].kind == "ValueError"


def test_dask_backend_gives_the_same_results() -> None:
    pytest.importorskip("dask.distributed")
    rows = list(range(1, 7))
    out = batch.run_batch(partial(divmod, 100), rows, backend="dask", workers=2, batch_size=2)
    assert out == [divmod(100, x) for x in rows]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"backend": "threads"}, "backend must be one of"),
        ({"workers": 0}, "workers"),
        ({"batch_size": 0}, "batch_size"),
        ({"scheduler": "tcp://x:1", "backend": "process"}, "needs backend='dask'"),
        ({"errors": "ignore"}, "errors must be"),
    ],
)
def test_bad_options_raise_before_any_row_runs(kwargs, match) -> None:
    ran = []
    with raises(ValueError, match=match):
        batch.run_batch(ran.append, [1], **kwargs)
    assert ran == []


def test_default_batch_size() -> None:
    # about four batches per worker, between 1 and 32 rows
    assert batch.default_batch_size(8, 2) == 1
    assert batch.default_batch_size(80, 2) == 10
    assert batch.default_batch_size(10_000, 2) == 32
    assert batch.default_batch_size(0, 2) == 1
