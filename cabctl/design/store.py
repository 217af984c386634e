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
(``in:<name>``) and per metric (``out:<name>``), added as they first appear; inputs and
metrics are numbers or text. A point's key is :func:`point_key` of its inputs.
"""

from __future__ import annotations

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
#: The recorded definition of the metrics every stored run has (a JSON list).
METRICS = "metrics"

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
    """

    def __init__(self, path, timeout_s: float = 60.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=timeout_s, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.execute(
            "CREATE TABLE IF NOT EXISTS points (key TEXT PRIMARY KEY, status TEXT NOT NULL, "
            "reason TEXT, seconds REAL, finished_unix_s REAL)"
        )
        # columns known to be in the table (which only ever gains columns): a write whose
        # columns are all known reads no schema
        self._known: set[str] = set()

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

    def check_definitions(self, definitions: dict[str, str], metrics=()) -> None:
        """Refuse runs whose names stand for something else than in this store's runs, or
        that ask for a metric its runs lack; writes nothing (:meth:`record_definitions`
        keeps them).

        A run's inputs name its law and scenario (``"law": "sky"``), not what they are:
        the store records what each name stood for (``definitions``, name -> text, e.g.
        ``{"law sky": "skyhook_on_off:k_sky=3000.0"}``); a name already recorded with
        another text is refused, before any run, so that no stored run is taken for one of
        another law, scenario or cab. Likewise the metrics its runs were computed with: a
        stored run has no value of a metric added to the spec later, so such a spec is
        refused too (one asking for fewer metrics reuses the runs).

        Parameters
        ----------
        definitions : dict of str to str
            What each name of the runs' inputs stands for.
        metrics : sequence of str
            The metrics the runs are asked for.

        Raises
        ------
        ParameterError
            A name of ``definitions`` is recorded here with another text (both named), or
            the store has runs and one of ``metrics`` is not among their metrics.
        """
        stored = self._definitions()
        for name, text in definitions.items():
            if stored.get(name, text) != text:
                rename = f" or the {name} another name" if " " in name else ""
                raise ParameterError(
                    f"{self.path}: its runs of {name} are of {stored[name]!r}, the spec's "
                    f"{name} is {text!r}; give the spec another folder{rename}"
                )
        if self._count():
            computed = self._computed(stored)
            missing = [m for m in metrics if m not in computed]
            if missing:
                raise ParameterError(
                    f"{self.path}: its runs have no {', '.join(missing)} (their metrics: "
                    f"{', '.join(sorted(computed)) or 'none'}); give the spec another folder "
                    "to compute every metric it names"
                )

    def record_definitions(self, definitions: dict[str, str], metrics, new_runs: bool) -> None:
        """Keep what the names of the runs about to be written stand for, and the metrics
        every stored run has (:meth:`check_definitions`): ``metrics`` where the store has
        no run yet, those of them all stored runs had where ``new_runs`` adds some."""
        self._db.execute(
            "CREATE TABLE IF NOT EXISTS definitions (name TEXT PRIMARY KEY, text TEXT NOT NULL)"
        )
        self._db.execute("BEGIN IMMEDIATE")
        try:
            stored = self._definitions()
            self._db.executemany(
                "INSERT OR IGNORE INTO definitions (name, text) VALUES (?, ?)",
                list(definitions.items()),
            )
            if new_runs:
                kept = set(metrics) & self._computed(stored) if self._count() else set(metrics)
                self._db.execute(
                    "INSERT OR REPLACE INTO definitions (name, text) VALUES (?, ?)",
                    (METRICS, json.dumps(sorted(kept))),
                )
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise

    def _definitions(self) -> dict[str, str]:
        """The recorded definitions (none before the first :meth:`record_definitions`)."""
        tables = {row[0] for row in self._db.execute("SELECT name FROM sqlite_master")}
        if "definitions" not in tables:
            return {}
        return dict(self._db.execute("SELECT name, text FROM definitions"))

    def _computed(self, stored: dict[str, str]) -> set[str]:
        """The metrics every stored run has: as recorded, or for runs stored before the
        metrics were recorded, the metric columns."""
        if METRICS in stored:
            return set(json.loads(stored[METRICS]))
        return {c[len(OUTPUT) :] for c in self.columns() if c.startswith(OUTPUT)}

    def finished(self) -> set[str]:
        """The keys of every point already written (any status)."""
        return {row[0] for row in self._db.execute("SELECT key FROM points")}

    def write(self, rows) -> int:
        """Write finished points in one transaction; returns how many were new.

        Each row is a dict with ``inputs`` (dict), ``metrics`` (dict, may be empty),
        ``status`` (:data:`STATUSES`), and optionally ``reason`` (text) and ``seconds``. A
        point whose key is already stored is left as it is (a retried batch duplicates
        nothing).
        """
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
