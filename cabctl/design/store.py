"""Results that survive: one row per sweep point in a SQLite file, written as points finish.

Why SQLite (the standard library's ``sqlite3``) rather than a Parquet dataset: a sweep writes
a few rows at a time, from several processes, and may be killed at any instant. SQLite
commits each batch of rows as one transaction, atomically and durably (write-ahead log), so a
kill loses at most the batch being written and never leaves half a row; the point's key is
the table's primary key, so a rerun or a retried batch cannot duplicate a point; and
concurrent writers are serialised by the database's own file lock. A Parquet dataset would
need a file per batch (or a rewrite per append), a compaction step and pyarrow; a finished
sweep converts to it in one line (``store.to_pandas().to_parquet(...)``).

Layout: one table ``points`` with the key, the status (``"ok"``, ``"diverged"``,
``"failed"``), the reason of a failure, the seconds the point took, then one column per input
(``in:<name>``) and per metric (``out:<name>``), added as they first appear, and the
metrics the run was computed with (``computed_metrics``, a JSON list); inputs and metrics
are numbers or text. A point's key is :func:`point_key` of its inputs. A table
``definitions`` keeps what the names of the runs' inputs stood for
(:meth:`ResultStore.check_definitions`).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import numbers
import sqlite3
import time
from pathlib import Path

from cabctl.core.errors import ParameterError

__all__ = ["STATUSES", "ResultStore", "point_key"]

#: The statuses a point can have.
STATUSES = ("ok", "diverged", "failed")

#: Prefixes of the input and metric columns.
INPUT, OUTPUT = "in:", "out:"
#: The column of the metrics each run was computed with (a JSON list; NULL for a run
#: stored before it was kept).
COMPUTED = "computed_metrics"

_FIXED = ("key", "status", "reason", "seconds", "finished_unix_s")


def point_key(inputs: dict) -> str:
    """A stable key of a point: the SHA-256 (hex, first 24 digits) of its inputs as canonical
    JSON (sorted names, numbers as ``repr`` of their float value, so 1 and 1.0 agree)."""

    def canonical(value):
        if type(value) is float:  # the common case, without the abstract classes' checks
            return repr(value)
        if isinstance(value, bool) or value is None or isinstance(value, str):
            return value
        if isinstance(value, numbers.Real):
            return repr(float(value))
        if isinstance(value, list | tuple):
            return [canonical(v) for v in value]
        raise ParameterError(
            f"inputs: {value!r} ({type(value).__name__}): expected numbers, text or lists"
        )

    text = json.dumps({str(k): canonical(v) for k, v in inputs.items()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _quoted(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


class ResultStore:
    """A sweep's results on disk (module docstring).

    Parameters
    ----------
    path : str or Path
        The SQLite file; created (with its folder) if missing.
    timeout_s : float
        How long a writer waits for another's lock [s].
    read_only : bool
        An existing store, opened to read: nothing is written beside it where no writer
        has it open (a dry run's check); else it is opened as a writer would.
    """

    def __init__(self, path, timeout_s: float = 60.0, read_only: bool = False):
        self.path = Path(path)
        # columns known to be in the table (which only ever gains columns): a write whose
        # columns are all known reads no schema
        self._known: set[str] = set()
        self._recording = False  # the definitions table exists
        wal = self.path.with_name(self.path.name + "-wal")
        if read_only and not wal.exists():  # a closed store, as it is (a dry run's check):
            # immutable, so that SQLite makes no shared-memory file beside it either
            uri = f"{self.path.resolve().as_uri()}?mode=ro&immutable=1"
            self._db = sqlite3.connect(uri, uri=True, timeout=timeout_s, isolation_level=None)
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=timeout_s, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.execute(
            "CREATE TABLE IF NOT EXISTS points (key TEXT PRIMARY KEY, status TEXT NOT NULL, "
            "reason TEXT, seconds REAL, finished_unix_s REAL)"
        )

    def close(self) -> None:
        self._db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def columns(self) -> list[str]:
        return [row[1] for row in self._db.execute("PRAGMA table_info(points)")]

    def _ensure_columns(self, names) -> None:
        """Add the columns of ``names`` the table lacks (in a write's transaction)."""
        if names <= self._known:
            return
        have = set(self.columns())  # another writer may have added some
        for name in names:
            if name not in have:
                self._db.execute(f"ALTER TABLE points ADD COLUMN {_quoted(name)}")
                have.add(name)
        self._known = have

    def check_definitions(self, definitions: dict[str, str], metrics=(), keys=()) -> None:
        """Refuse to reuse runs of another law, scenario or cab under the same name, or runs
        that lack a metric; reads only.

        A run's inputs name its law and scenario (``"law": "sky"``), not what they are. So
        :meth:`write` keeps what each name stood for (``definitions``, name -> text: ``"law
        sky"`` for the runs whose input ``law`` is ``sky``, a name of one word such as
        ``"base"`` for all runs), and the metrics each run was computed with. Refused here,
        before any run: a name recorded with another text while runs of it are stored; and
        among the stored runs of ``keys`` (those a study would reuse), one that was not
        computed with a metric of ``metrics`` (a failed run has none, and is not counted).

        Raises
        ------
        ParameterError
            Naming the name and both texts, or the metric and how many runs lack it.
        """
        stored = self._definitions()
        for name, text in definitions.items():
            if stored.get(name, text) != text and self._has_runs_of(name):
                raise ParameterError(self._redefined(name, stored[name], text))
        lacking = self._lacking(keys, metrics)
        if lacking:
            metric, count = next(iter(lacking.items()))
            raise ParameterError(
                f"{self.path}: {count} of the runs this spec would reuse have no {metric} "
                f"(they were computed without it); give the spec another folder to compute "
                "every metric it names"
            )

    def _redefined(self, name: str, stored: str, text: str) -> str:
        rename = f" or the {name} another name" if " " in name else ""
        return (
            f"{self.path}: its runs of {name} are of {stored!r}, the spec's {name} is "
            f"{text!r}; give the spec another folder{rename}"
        )

    def _definitions(self) -> dict[str, str]:
        """The recorded definitions (none before the first write that records them)."""
        if "definitions" not in self._tables():
            return {}
        return dict(self._db.execute("SELECT name, text FROM definitions"))

    def _tables(self) -> set[str]:
        return {row[0] for row in self._db.execute("SELECT name FROM sqlite_master")}

    def _has_runs_of(self, name: str) -> bool:
        """Whether a stored run is one of ``name`` (``"law sky"``: input ``law`` = ``sky``;
        one word: any run)."""
        kind, _, value = name.partition(" ")
        if not value:
            return self._db.execute("SELECT 1 FROM points LIMIT 1").fetchone() is not None
        column = INPUT + kind
        if column not in self.columns():
            return False
        query = f"SELECT 1 FROM points WHERE {_quoted(column)} = ? LIMIT 1"
        return self._db.execute(query, (value,)).fetchone() is not None

    def _lacking(self, keys, metrics) -> dict[str, int]:
        """Per metric of ``metrics``, how many stored runs of ``keys`` (not failed) were not
        computed with it: by the metrics recorded with each run, or for a run stored before
        they were recorded, by the metric's column."""
        metrics = list(metrics)
        if not metrics:
            return {}
        names = self.columns()
        recorded = _quoted(COMPUTED) if COMPUTED in names else "NULL"
        query = f"SELECT key, status, {recorded} FROM points"
        stored = {key: (status, had) for key, status, had in self._db.execute(query)}
        columns = {c[len(OUTPUT) :] for c in names if c.startswith(OUTPUT)}
        lacking: dict[str, int] = {}
        for key in keys:
            status, had = stored.get(key, ("failed", None))
            if status == "failed":
                continue
            had = columns if had is None else set(json.loads(had))
            for metric in metrics:
                if metric not in had:
                    lacking[metric] = lacking.get(metric, 0) + 1
        return lacking

    def _record(self, rows, definitions: dict[str, str] | None) -> None:
        """In :meth:`write`'s transaction: the definitions its rows use (refused where
        another text is recorded while runs of the name are stored)."""
        if not definitions:
            return
        if not self._recording:  # once a connection (again after a rolled-back write)
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS definitions (name TEXT PRIMARY KEY, text TEXT NOT NULL)"
            )
            self._recording = True
        stored = dict(self._db.execute("SELECT name, text FROM definitions"))
        for name, text in definitions.items():
            kind, _, value = name.partition(" ")
            if value and not any(row["inputs"].get(kind) == value for row in rows):
                continue  # no run of this batch is one of it
            if stored.get(name, text) != text and self._has_runs_of(name):
                raise ParameterError(self._redefined(name, stored[name], text))
            if stored.get(name) != text:
                self._db.execute(
                    "INSERT OR REPLACE INTO definitions (name, text) VALUES (?, ?)", (name, text)
                )

    def finished(self) -> set[str]:
        """The keys of every point already written (any status)."""
        return {row[0] for row in self._db.execute("SELECT key FROM points")}

    def write(self, rows, definitions: dict[str, str] | None = None) -> int:
        """Write finished points in one transaction; returns how many were new.

        Each row is a dict with ``inputs`` (dict), ``metrics`` (dict, may be empty),
        ``status`` (:data:`STATUSES`), and optionally ``reason`` (text) and ``seconds``. A
        point whose key is already stored is left as it is (a retried batch duplicates
        nothing). Recorded with them: the metrics each new point was computed with, and
        the ``definitions`` its inputs' names use (:meth:`check_definitions`); a name
        recorded with another text while runs of it are stored is refused, nothing
        written (a second writer that redefined it meanwhile).
        """
        rows = list(rows)
        prepared = []
        for row in rows:
            status = row.get("status", "ok")
            if status not in STATUSES:
                raise ParameterError(f"status = {status!r}: expected one of {STATUSES}")
            values = {
                "key": point_key(row["inputs"]),
                "status": status,
                "reason": row.get("reason"),
                "seconds": row.get("seconds"),
                "finished_unix_s": time.time(),
                COMPUTED: _metric_names(tuple(row.get("metrics", {}))),
            }
            for name, value in row["inputs"].items():
                values[INPUT + name] = _storable(value)
            for name, value in row.get("metrics", {}).items():
                values[OUTPUT + name] = _storable(value)
            prepared.append(values)
        if not prepared:
            return 0
        self._db.execute("BEGIN IMMEDIATE")
        try:
            self._ensure_columns({n for values in prepared for n in values} - set(_FIXED))
            self._record(rows, definitions)
            before = self._db.total_changes  # rows this connection inserted, not ignored
            # consecutive rows of the same columns in one statement, in the order given
            for columns, group in itertools.groupby(prepared, key=tuple):
                names = ", ".join(_quoted(n) for n in columns)
                marks = ", ".join("?" for _ in columns)
                self._db.executemany(
                    f"INSERT OR IGNORE INTO points ({names}) VALUES ({marks})",
                    [list(values.values()) for values in group],
                )
            added = self._db.total_changes - before
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            self._known = set()  # the columns this transaction added are gone with it
            self._recording = False
            raise
        return added

    def _count(self) -> int:
        return self._db.execute("SELECT COUNT(*) FROM points").fetchone()[0]

    def __len__(self) -> int:
        return self._count()

    def rows(self) -> list[dict]:
        """Every stored point as a dict of its columns, in the order written."""
        cursor = self._db.execute("SELECT * FROM points ORDER BY rowid")
        names = [d[0] for d in cursor.description]
        return [dict(zip(names, row, strict=True)) for row in cursor]

    def to_pandas(self):
        """The points as a ``pandas.DataFrame`` (needs the ``pandas`` extra), one row per
        point, one column per input (``in:<name>``) and metric (``out:<name>``)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - the extra is in the test set
            raise ImportError(
                "SweepResult.to_pandas needs pandas: pip install 'cabctl[pandas]'"
            ) from e
        return pd.read_sql_query("SELECT * FROM points ORDER BY rowid", self._db)


@functools.lru_cache(maxsize=64)
def _metric_names(names: tuple) -> str:
    """The metrics a run was computed with, as its :data:`COMPUTED` column keeps them: a
    JSON list, sorted (one text for the many rows of one spec)."""
    return json.dumps(sorted(names))


def _storable(value):
    """A number (NaN as NULL) or text for a column."""
    if type(value) is float:  # the common case, without the abstract classes' checks
        return None if math.isnan(value) else value
    if isinstance(value, bool):
        return int(value)
    if hasattr(value, "item") and not hasattr(value, "__len__"):  # a numpy scalar
        value = value.item()
    if isinstance(value, numbers.Real):
        return None if math.isnan(float(value)) else float(value)
    if isinstance(value, str) or value is None:
        return value
    return json.dumps(value)
