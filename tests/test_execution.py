"""Sweep execution: threads, processes and Dask give the same rows; a lost Dask worker
loses no point."""

from __future__ import annotations

import io
import os
import signal
import time

import pytest

from cabctl import ParameterError
from cabctl.design.execution import Progress, batches, run_batches


def square_batch(batch):
    """The work of a batch: one row per point (module level: it travels by reference)."""
    return [{"inputs": {"i": i}, "metrics": {"sq": i * i, "pid": os.getpid()}} for i in batch]


def slow_batch(batch):
    time.sleep(0.3)
    return square_batch(batch)


def marked_batch(batch):
    """A slow batch that leaves a file for each point it starts on (batch: folder, ids)."""
    folder, ids = batch[0], batch[1:]
    for i in ids:
        (folder / f"started-{i}").touch()
    time.sleep(0.2)
    return square_batch(ids)


@pytest.mark.parametrize("mode", ["threads", "processes"])
def test_an_interrupt_drops_the_batches_not_started(tmp_path, mode):
    """Ctrl-C as the first batch comes back (``on_result`` raising KeyboardInterrupt, as
    the signal handler does): raised at once, and of the 40 batches only those done
    before it, running on the two workers or in a worker process's queue ever start (at
    most ten under load, measured 5-7), not all of them (the executor's own shutdown would
    run every queued batch first)."""
    work = [[tmp_path, i] for i in range(40)]

    def interrupted(rows):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batches(work, marked_batch, interrupted, mode=mode, workers=2)
    time.sleep(1.0)  # what was running has ended by now
    started = len(list(tmp_path.glob("started-*")))
    assert 1 <= started <= 10, started  # those done, two running, three in the queue


def collect(mode, **kw):
    got = []
    info = run_batches(batches(list(range(100)), 7), square_batch, got.extend, mode=mode, **kw)
    return sorted((r["inputs"]["i"], r["metrics"]["sq"]) for r in got), info


def test_batches_cut_in_order():
    assert batches([1, 2, 3, 4, 5], 2) == [[1, 2], [3, 4], [5]]
    with pytest.raises(ParameterError, match="batch size = 0"):
        batches([1], 0)


def test_threads_and_processes_give_the_same_rows():
    expected = [(i, i * i) for i in range(100)]
    for mode in ("threads", "processes"):
        rows, info = collect(mode, workers=2)
        assert rows == expected and info["batches"] == 15


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_rows():
    pytest.importorskip("distributed")
    rows, info = collect("dask", workers=2, cluster="local")
    assert rows == [(i, i * i) for i in range(100)]
    assert info["scheduler"].startswith("tcp://")


@pytest.mark.slow
def test_a_dask_worker_killed_mid_sweep_loses_no_point():
    """Two workers; one is killed (SIGKILL) as soon as its first batch comes back, while
    the others run: the scheduler reschedules its tasks, every point comes back exactly as
    computed, none twice from one batch."""
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    got, killed = [], []

    def collect_and_kill(rows):
        got.extend(rows)
        if not killed and any(r["metrics"]["pid"] == pids[0] for r in rows):
            os.kill(pids[0], signal.SIGKILL)  # an observed state, not a moment
            killed.append(len(got))

    try:
        with distributed.Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
        run_batches(
            batches(list(range(60)), 3),
            slow_batch,
            collect_and_kill,
            mode="dask",
            cluster=cluster.scheduler_address,
        )
    finally:
        cluster.close()
    assert killed and killed[0] < 60, "the worker was not killed mid-sweep"
    assert sorted(r["inputs"]["i"] for r in got) == list(range(60))
    assert any(r["metrics"]["pid"] == pids[0] for r in got)  # it did work before dying
    assert any(r["metrics"]["pid"] != pids[0] for r in got[killed[0] :])  # others finished


def test_bad_modes_and_clusters_are_errors():
    with pytest.raises(ParameterError, match="mode = 'gpu'"):
        run_batches([[1]], square_batch, print, mode="gpu")
    with pytest.raises(ParameterError, match="workers = 0"):
        run_batches([[1]], square_batch, print, workers=0)
    pytest.importorskip("distributed")
    with pytest.raises(ParameterError, match="cluster = 'nowhere'"):
        run_batches([[1]], square_batch, print, mode="dask", cluster="nowhere")


def test_progress_moved_to_core_and_still_importable_from_here():
    from cabctl.core.progress import Progress as CoreProgress

    assert Progress is CoreProgress  # drawn and tested in tests/test_progress.py
    stream = io.StringIO()
    p = Progress(total=10, stream=stream, force=True)
    p.advance(5)
    p._last = 0.0
    p.advance(5)
    text = stream.getvalue()
    assert "10/10 points" in text and "/s" in text and text.endswith("\n")
