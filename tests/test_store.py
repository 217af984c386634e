"""The sweep results store: one row per point, kill-safe, no duplicates, resumable."""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from cabctl import ParameterError
from cabctl.design.store import ResultStore, point_key


def rows(n, start=0):
    return [
        {
            "inputs": {"k_z": 500.0 + i, "road": "C", "seed": i},
            "metrics": {"seat_a_v": 0.1 * i, "peak_roll_deg": np.float64(i)},
            "status": "ok" if i % 5 else "diverged",
            "reason": None if i % 5 else f"roll past its limit at t = {i} s",
            "seconds": 0.01,
        }
        for i in range(start, start + n)
    ]


def test_point_key_is_stable_and_canonical():
    a = point_key({"x0": 1, "road": "C", "k": [1, 2.0]})
    assert a == point_key({"road": "C", "k": [1.0, 2], "x0": 1.0})  # order and 1 == 1.0
    assert a == point_key({"road": "C", "k": [np.int64(1), 2.0], "x0": np.float64(1)})
    assert a != point_key({"road": "C", "k": [1, 2.0], "x0": 1.5})
    with pytest.raises(ParameterError, match="expected numbers"):
        point_key({"x": object()})


def test_rows_round_trip_with_failures_and_nan(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        data = rows(10)
        data[3]["metrics"]["seat_a_v"] = float("nan")
        assert store.write(data) == 10
        got = store.rows()
    assert len(got) == 10
    assert got[0]["status"] == "diverged" and got[0]["reason"].startswith("roll past")
    assert got[3]["out:seat_a_v"] is None  # NaN is NULL
    assert got[7]["in:road"] == "C" and got[7]["in:k_z"] == 507.0
    assert got[7]["out:peak_roll_deg"] == 7.0


def test_rewriting_points_duplicates_nothing_and_resume_skips_them(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultStore(path) as store:
        store.write(rows(6))
    with ResultStore(path) as store:  # a rerun of the same spec
        done = store.finished()
        todo = [r for r in rows(10) if point_key(r["inputs"]) not in done]
        assert len(todo) == 4
        assert store.write(rows(10)) == 4  # a retried batch as well
        assert len(store) == 10
        frame = store.to_pandas()
    assert list(frame["in:seed"]) == list(range(10))
    assert frame["key"].is_unique


def test_bad_status_is_an_error_and_writes_nothing(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        bad = rows(3)
        bad[2]["status"] = "maybe"
        with pytest.raises(ParameterError, match="status = 'maybe'"):
            store.write(bad)
        assert len(store) == 0


WRITER = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {root!r})
    from cabctl.design.store import ResultStore
    store = ResultStore({path!r})
    for b in range(10_000):
        store.write([
            {{"inputs": {{"batch": b, "i": i}}, "metrics": {{"m": float(i)}}, "status": "ok"}}
            for i in range(50)
        ])
        print(b, flush=True)
    """
)


def test_a_writer_killed_mid_sweep_leaves_whole_batches_only(tmp_path):
    """SIGKILL at an arbitrary instant: every stored batch is whole (50 rows) and complete;
    the store opens and takes more rows."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    path = str(tmp_path / "r.sqlite")
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER.format(root=root, path=path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    for _ in range(5):  # let it write a few batches, then kill it wherever it is
        proc.stdout.readline()
    time.sleep(0.013)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    with ResultStore(path) as store:
        got = store.rows()
        assert len(got) >= 250 and len(got) % 50 == 0
        batches = {}
        for r in got:
            batches.setdefault(r["in:batch"], []).append(r)
        assert all(len(b) == 50 for b in batches.values())
        assert all(r["status"] == "ok" and r["out:m"] is not None for r in got)
        assert store.write([{"inputs": {"batch": -1, "i": 0}, "metrics": {}}]) == 1


def _write_range(path, start, stop):
    with ResultStore(path) as store:
        for i in range(start, stop, 10):
            store.write([{"inputs": {"i": j}, "metrics": {"m": j / 2}} for j in range(i, i + 10)])


def test_two_processes_writing_overlapping_points_store_each_once(tmp_path):
    path = str(tmp_path / "r.sqlite")
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_write_range, args=(path, a, b)) for a, b in ((0, 300), (100, 400))]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    with ResultStore(path) as store:
        got = store.rows()
    assert sorted(r["in:i"] for r in got) == [float(i) for i in range(400)]
    assert all(math.isclose(r["out:m"], r["in:i"] / 2) for r in got)


def test_the_file_is_plain_sqlite(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.write(rows(3))
    with sqlite3.connect(tmp_path / "r.sqlite") as db:
        assert db.execute("SELECT COUNT(*) FROM points").fetchone()[0] == 3
