"""Where a sweep's points run: threads, processes, or a Dask distributed cluster.

Points travel in *batches* (lists of points), one task each, sized so that scheduling costs
little against the work: a 10 s simulation takes milliseconds, a task round trip through a
Dask scheduler about a millisecond, so a batch holds tens to hundreds of points. Every
finished batch comes back to the driver, which hands it to ``on_result`` (for a sweep: one
transaction of :class:`cabctl.design.store.ResultStore`) in completion order, so what is written is
always whole batches, and a batch lost with its worker is simply run again elsewhere (Dask
reschedules the tasks of a lost worker; the store ignores a point written twice).

Modes:

- ``"threads"`` (``workers`` threads in this process: the compiled engine releases the
  interpreter while it integrates);
- ``"processes"`` (``workers`` worker processes, fork where available);
- ``"dask"``: ``cluster="local"`` starts a ``distributed.LocalCluster`` of ``workers``
  single-threaded worker processes; ``cluster="tcp://HOST:PORT"`` connects to a running
  scheduler. Needs the ``cluster`` extra (``pip install 'cabctl[cluster]'``).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

from cabctl.core.errors import ParameterError
from cabctl.core.progress import Progress, Reporter
from cabctl.core.tasks import Tasks

# Progress lives in cabctl.core.progress; the name stays importable from here
__all__ = ["MODES", "Progress", "batches", "check_cluster", "run_batches"]

#: The execution modes.
MODES = ("threads", "processes", "dask")


def batches(points: Sequence, size: int) -> list[list]:
    """``points`` cut into consecutive batches of at most ``size``."""
    if not (isinstance(size, int) and size >= 1):
        raise ParameterError(f"batch size = {size!r}: expected a whole number >= 1 [points]")
    return [list(points[i : i + size]) for i in range(0, len(points), size)]


def run_batches(
    work: Sequence[list],
    evaluate: Callable[[list], list],
    on_result: Callable[[list], None],
    *,
    mode: str = "threads",
    workers: int = 2,
    cluster: str | None = None,
    progress: Progress | Reporter | None = None,
) -> dict:
    """Run ``evaluate(batch) -> rows`` on every batch of ``work``; hand each finished batch's
    rows to ``on_result`` in this process, in completion order.

    Parameters
    ----------
    work : sequence of lists
        The batches.
    evaluate : callable
        A module-level function (it travels to other processes by reference).
    on_result : callable
        Called with each batch's rows, one batch at a time.
    mode, workers, cluster
        Where to run (module docstring): ``workers`` threads or processes; for ``"dask"``,
        ``cluster`` is ``"local"`` or a scheduler address.
    progress : Progress or Reporter, optional
        Advanced by each batch's length (:mod:`cabctl.core.progress`).

    Returns
    -------
    dict
        ``{"mode", "workers", "batches", "seconds"}`` and, for Dask, the scheduler address.

    An interrupt (``KeyboardInterrupt``) or an error while the batches run, ``on_result``'s
    included, is raised once the batches running have ended (a batch's time at most): those
    not yet started are dropped (threads and processes;
    :class:`~cabctl.core.tasks.Tasks`).
    """
    if mode not in MODES:
        raise ParameterError(f"mode = {mode!r}: expected one of {', '.join(MODES)}")
    if not (isinstance(workers, int) and workers >= 1):
        raise ParameterError(f"workers = {workers!r}: expected a whole number >= 1")
    start = time.perf_counter()
    info = {"mode": mode, "workers": workers, "batches": len(work)}

    def finished(rows, n):
        on_result(rows)
        if progress is not None:
            progress.advance(n)

    if mode == "dask":
        info.update(_run_dask(work, evaluate, finished, workers, cluster))
    else:
        if mode == "threads":
            pool = ThreadPoolExecutor(max_workers=workers)
        else:
            pool = ProcessPoolExecutor(
                max_workers=workers, initializer=_die_with_parent, initargs=(os.getpid(),)
            )
        with Tasks(pool, evaluate, work) as tasks:
            for i, rows in tasks.finished():
                finished(rows, len(work[i]))
    info["seconds"] = time.perf_counter() - start
    return info


def _die_with_parent(parent: int) -> None:
    """A worker process's start: ask Linux to kill it when its parent dies (a killed study
    leaves no orphan workers waiting on the task queue forever); elsewhere nothing."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        PR_SET_PDEATHSIG = 1
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL))
        except (OSError, AttributeError):
            return
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)


def check_cluster(cluster) -> str | None:
    """``None``, ``"local"`` or a scheduler address ``tcp://HOST:PORT`` (``tls://`` too)."""
    if cluster is None or cluster == "local":
        return cluster
    if isinstance(cluster, str) and cluster.startswith(("tcp://", "tls://")):
        return cluster
    raise ParameterError(
        f"cluster = {cluster!r}: expected 'local' or a scheduler address tcp://HOST:PORT"
    )


def _run_dask(work, evaluate, finished, workers: int, cluster: str | None) -> dict:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as e:
        raise ParameterError(
            "mode = 'dask' needs the cluster extra: pip install 'cabctl[cluster]'"
        ) from e
    if check_cluster(cluster) in (None, "local"):
        local = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(local)
    else:
        local, client = None, Client(cluster)
    try:
        futures = {}
        for k, batch in enumerate(work):
            future = client.submit(evaluate, batch, key=f"cabctl-batch-{k}", pure=False)
            futures[future] = len(batch)
        for future in as_completed(list(futures)):
            finished(future.result(), futures[future])
        address = client.scheduler.address
    finally:
        client.close()
        if local is not None:
            local.close()
    return {"scheduler": address}
