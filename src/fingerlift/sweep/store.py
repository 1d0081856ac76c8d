"""The sweep store: SQLite tables ``meta``, ``results``, ``excluded`` and ``verdicts``, created or resumed.

``results`` holds one row per (placement, trial) (:class:`~fingerlift.sweep.rows.TrialRow`
describes the columns). A trial that was not run because the certifier proved the placement
unreachable before any trial has ``iterations`` NULL and ``seconds`` 0, with ``planned`` and
``straight`` 0 and the goals filled in as usual.

The store is written as results arrive, one transaction per batch of placements, with
``INSERT OR IGNORE`` under ``UNIQUE(finger1, finger2, trial)``, in WAL mode: a run killed at
any moment loses only the batches in flight, and rerunning the same command resumes. The
``meta`` table keeps the canonical JSON of the scenario and of the options and the
fingerlift version; a store is refused for any other (the number of workers is free).

One sweep writes a store at a time: :func:`open_store` takes an exclusive ``flock`` on the
store file for the run (the kernel drops it when the process ends, even by SIGKILL, so a
killed sweep never blocks its resume), and a second sweep on the same store is refused with a
:class:`~fingerlift.errors.ScenarioError` instead of planning every placement again. Readers
(:func:`read_meta`, :func:`read_rows`, :func:`read_exclusions`, hence reports) open the store
read-only (SQLite URI ``mode=ro``) and check its header first: they never create, grow or
change a file.
"""

from __future__ import annotations

import fcntl
import json
import os
import sqlite3
import urllib.parse
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable

from ..constants import VERSION as __version__
from ..errors import ScenarioError
from ..scenario import MechanicsSpec, Scenario
from .rows import Exclusion, SweepOptions, TrialRow, VerdictRow, canonical_json

#: Version of the store's tables (bumped when columns change).
SCHEMA_VERSION = 1




# -- the store --------------------------------------------------------------------------
_COLUMN_TYPES = {"planned": "INTEGER NOT NULL", "straight": "INTEGER NOT NULL", "segments": "INTEGER",
                 "iterations": "INTEGER", "seconds": "REAL NOT NULL"}
_KEY = "finger1 INTEGER NOT NULL, finger2 INTEGER NOT NULL"
_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS results ({_KEY}, trial INTEGER NOT NULL,
    {", ".join(f"{c} {_COLUMN_TYPES.get(c, 'REAL')}" for c in TrialRow._fields[3:])},
    UNIQUE (finger1, finger2, trial));
CREATE TABLE IF NOT EXISTS excluded ({_KEY}, rule TEXT NOT NULL, reason TEXT NOT NULL,
    UNIQUE (finger1, finger2));
CREATE TABLE IF NOT EXISTS verdicts ({_KEY}, verdict TEXT NOT NULL, found_by TEXT NOT NULL, detail TEXT NOT NULL,
    exact_ok INTEGER, UNIQUE (finger1, finger2));
CREATE TABLE IF NOT EXISTS certificates ({_KEY}, data BLOB NOT NULL, UNIQUE (finger1, finger2));
CREATE TABLE IF NOT EXISTS candidates (finger INTEGER PRIMARY KEY, node INTEGER NOT NULL,
    x REAL NOT NULL, y REAL NOT NULL, z REAL NOT NULL, nx REAL NOT NULL, ny REAL NOT NULL, nz REAL NOT NULL);
"""
#: Columns of ``candidates``: a 3-D sweep's candidate fingertip points (finger index, surface node,
#: position in m, outward unit normal); empty for 2-D objects, absent from stores made before it.
CANDIDATE_COLUMNS = ("finger", "node", "x", "y", "z", "nx", "ny", "nz")


@contextmanager
def _transaction(conn: sqlite3.Connection):
    """BEGIN IMMEDIATE ... COMMIT, or ROLLBACK on any exception (the connection is in autocommit mode)."""
    conn.execute("BEGIN IMMEDIATE")
    try:
        yield conn
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    conn.execute("COMMIT")


def _connect(path: Path) -> sqlite3.Connection:
    conn = sqlite3.connect(path, timeout=60.0, isolation_level=None, factory=_StoreConnection)
    try:
        conn.execute("PRAGMA journal_mode=WAL")
    except sqlite3.DatabaseError as exc:
        conn.close()
        raise ScenarioError(f"not an SQLite sweep store ({exc})", source=str(path)) from None
    conn.execute("PRAGMA synchronous=NORMAL")  # with WAL: a killed process loses no commit
    return conn


#: Scenario sections added after the first store format: left out of a store's identity while at
#: their defaults, so that stores made before them still resume.
_LATER_SECTIONS = {"mechanics": MechanicsSpec().model_dump(mode="json")}
#: Keys added to a section after the first store format: left out likewise while at their defaults.
_LATER_KEYS = {"planner": {"coordinates": "displacement"}}


def _identity(scenario: Scenario, options: SweepOptions) -> dict:
    data = scenario.to_dict()
    for name, default in _LATER_SECTIONS.items():
        if data.get(name) == default:
            del data[name]
    for name, keys in _LATER_KEYS.items():
        section = data.get(name, {})
        for key, default in keys.items():
            if section.get(key) == default:
                del section[key]
    return {"schema": str(SCHEMA_VERSION), "scenario": canonical_json(data),
            "options": canonical_json(options.to_dict()), "fingerlift_version": __version__}


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """Dotted keys where two JSON objects differ."""
    keys = sorted(set(old) | set(new))
    out = []
    for k in keys:
        a, b = old.get(k), new.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}")
    return out


def _check_identity(path: Path, stored: dict, wanted: dict) -> None:
    missing = [k for k in wanted if k not in stored]
    if missing:
        raise ScenarioError(f"not a fingerlift sweep store (meta lacks {', '.join(missing)})", source=str(path))
    for key, what in (("schema", "store format"), ("fingerlift_version", "fingerlift version")):
        if stored[key] != wanted[key]:
            raise ScenarioError(f"made with {what} {stored[key]}, this is {wanted[key]}; use a new store",
                                source=str(path))
    for key in ("scenario", "options"):
        if stored[key] != wanted[key]:
            diff = _differences(json.loads(stored[key]), json.loads(wanted[key]))
            raise ScenarioError(f"made with a different {key} (differs in {', '.join(diff) or 'its text'}); "
                                f"rerun with the original {key} or choose a new --out", source=str(path))


def check_store_location(path: str | Path) -> Path:
    """Check, before any work and touching nothing, that ``path`` can hold a sweep store: an
    existing SQLite file (or an empty one), or a new file in a folder that can be written."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError("is a folder; give the store's file name (e.g. sweep.sqlite)", key="--out",
                            source=str(path))
    if path.exists() and path.stat().st_size > 0:  # (SQLite takes a 0-byte file for an empty database)
        _existing(path)  # an SQLite file (a foreign file is refused untouched)
        _foreign_tables(path)  # and a store, or an empty database (another database is refused untouched)
        if not os.access(path, os.R_OK | os.W_OK):
            raise ScenarioError("no permission to write the store", key="--out", source=str(path))
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ScenarioError(f"{parent} is not a folder", key="--out", source=str(path))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ScenarioError(f"no permission to write in {parent}", key="--out", source=str(path))
    return path


#: The store's tables and the columns each has in every store format (an older store may lack later ones).
_TABLES = {"meta": {"key", "value"}, "results": {"finger1", "finger2", "trial"},
           "excluded": {"finger1", "finger2", "rule"}, "verdicts": {"finger1", "finger2", "verdict"},
           "certificates": {"finger1", "finger2", "data"}, "candidates": {"finger", "node", "x", "y", "z"}}


def _foreign_tables(path: Path) -> None:
    """Refuse (read-only, touching nothing) an SQLite database that holds anything but a sweep
    store's tables: another table, a table of a store's name without a store's columns, or a
    ``meta`` table with rows that are not a store's identity."""
    try:
        conn = _connect_read_only(path)
        try:
            names = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type IN ('table', 'view')")}
            columns = {n: {r[1] for r in conn.execute(f'PRAGMA table_info("{n}")')} for n in names & set(_TABLES)}
            keys = {r[0] for r in conn.execute("SELECT key FROM meta")} if "key" in columns.get("meta", ()) else set()
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        raise ScenarioError(f"not an SQLite sweep store ({exc})", key="--out", source=str(path)) from None
    other = sorted(names - set(_TABLES))
    unlike = sorted(n for n, cols in columns.items() if not _TABLES[n] <= cols)
    if other or unlike or (keys and not {"schema", "scenario", "options"} <= keys):
        what = (f"it holds the table(s) {', '.join(other)}" if other else
                f"its table(s) {', '.join(unlike)} lack a store's columns" if unlike else "its meta table is not a store's")
        raise ScenarioError(f"not a fingerlift sweep store ({what}); nothing was written, choose a new --out",
                            key="--out", source=str(path))


class _StoreConnection(sqlite3.Connection):
    """A store's connection; closing it releases the writer's lock (:func:`_lock`)."""

    lock_fd: int | None = None

    def close(self) -> None:
        super().close()
        if self.lock_fd is not None:
            os.close(self.lock_fd)
            self.lock_fd = None


def _lock(path: Path, conn: _StoreConnection) -> None:
    """Hold an exclusive flock on the store file while ``conn`` is open (released at close or exit)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ScenarioError("another sweep is writing this store now; wait for it to finish (then rerun to "
                            "resume) or choose another --out", source=str(path)) from None
    conn.lock_fd = fd


def close_store(conn: sqlite3.Connection) -> None:
    """Close a connection from :func:`open_store` (``conn.close()`` does the same): releases its lock."""
    conn.close()


def open_store(path: str | Path, scenario: Scenario, options: SweepOptions) -> sqlite3.Connection:
    """Create the store, or open an existing one made with the same scenario and options.

    Raises
    ------
    ScenarioError
        The file is not a sweep store, or it was made with another scenario, other options,
        another store format or another fingerlift version (the message names the store).
    """
    path = Path(path)
    check_store_location(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    conn = _connect(path)
    try:
        _lock(path, conn)
        wanted = _identity(scenario, options)
        with _transaction(conn):
            for stmt in filter(str.strip, _SCHEMA.split(";")):
                conn.execute(stmt)
            stored = dict(conn.execute("SELECT key, value FROM meta"))
            if not stored:
                created = ("created", time.strftime("%Y-%m-%dT%H:%M:%S%z"))
                conn.executemany("INSERT INTO meta VALUES (?, ?)", [*wanted.items(), created])
                stored = wanted
        _check_identity(path, stored, wanted)
    except sqlite3.DatabaseError as exc:
        close_store(conn)
        raise ScenarioError(f"not a fingerlift sweep store ({exc})", source=str(path)) from None
    except BaseException:
        close_store(conn)
        raise
    return conn


def finished_pairs(conn: sqlite3.Connection, trials: int) -> set[tuple[int, int]]:
    """Placements already done: excluded, or with all ``trials`` rows."""
    done = {(i, j) for i, j in conn.execute("SELECT finger1, finger2 FROM excluded")}
    done |= {(i, j) for i, j in conn.execute(
        "SELECT finger1, finger2 FROM results GROUP BY finger1, finger2 HAVING COUNT(*) >= ?", (trials,))}
    return done


def write_batch(conn: sqlite3.Connection, rows: Iterable[TrialRow], exclusions: Iterable[Exclusion],
                verdicts: Iterable[VerdictRow] = (), certificates: Iterable[tuple] = ()) -> None:
    """Insert one batch in one transaction; rows already present are left as they are.
    ``certificates``: (finger1, finger2, zlib-compressed certificate JSON) of the proven verdicts."""
    marks = ", ".join("?" * len(TrialRow._fields))
    with _transaction(conn):
        conn.executemany(f"INSERT OR IGNORE INTO results ({', '.join(TrialRow._fields)}) VALUES ({marks})", list(rows))
        conn.executemany("INSERT OR IGNORE INTO excluded (finger1, finger2, rule, reason) VALUES (?, ?, ?, ?)",
                         list(exclusions))
        conn.executemany("INSERT OR IGNORE INTO verdicts (finger1, finger2, verdict, found_by, detail) "
                         "VALUES (?, ?, ?, ?, ?)", list(verdicts))
        conn.executemany("INSERT OR IGNORE INTO certificates (finger1, finger2, data) VALUES (?, ?, ?)",
                         list(certificates))


SQLITE_HEADER = b"SQLite format 3\x00"


def _existing(path: str | Path) -> Path:
    """``path`` if it is an SQLite file; a ScenarioError naming it otherwise (nothing touched)."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError("no such sweep store", source=str(path))
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(SQLITE_HEADER))
    except OSError as exc:
        raise ScenarioError(f"cannot read the store ({exc.strerror})", source=str(path)) from None
    if head != SQLITE_HEADER:
        raise ScenarioError("empty file, not a sweep store" if not head else "not an SQLite sweep store",
                            source=str(path))
    return path


def _connect_read_only(path: Path) -> sqlite3.Connection:
    """A read-only connection (URI ``mode=ro``): the store is never created, grown or changed.

    A store whose write-ahead log is gone (every sweep on it ended cleanly) is opened
    ``immutable`` as well, so that not even the log's index files appear beside it; one with a
    log (a sweep is running, or was killed) is read through the log, which already exists.
    """
    wal = path.with_name(path.name + "-wal")
    flags = "mode=ro" if wal.exists() else "mode=ro&immutable=1"
    uri = f"file:{urllib.parse.quote(str(path.absolute()))}?{flags}"
    return sqlite3.connect(uri, uri=True, timeout=60.0, isolation_level=None)


def _query(path: str | Path, sql: str) -> list[dict]:
    path = _existing(path)
    conn = _connect_read_only(path)
    try:
        cur = conn.execute(sql)
        names = [c[0] for c in cur.description]
        return [dict(zip(names, r)) for r in cur]
    except sqlite3.DatabaseError as exc:
        raise ScenarioError(f"not a fingerlift sweep store ({exc})", source=str(path)) from None
    finally:
        conn.close()


def read_meta(store: str | Path) -> dict:
    """The store's ``meta`` table: ``scenario`` and ``options`` (parsed JSON), versions, creation time."""
    meta = {r["key"]: r["value"] for r in _query(store, "SELECT key, value FROM meta")}
    for key in ("scenario", "options"):
        if key in meta:
            meta[key] = json.loads(meta[key])
    return meta


def read_rows(store: str | Path) -> list[dict]:
    """Every row of ``results`` (columns of :class:`TrialRow`), ordered by placement and trial."""
    return _query(store, f"SELECT {', '.join(TrialRow._fields)} FROM results ORDER BY finger1, finger2, trial")


def read_verdicts(store: str | Path) -> list[dict]:
    """Every row of ``verdicts`` (finger1, finger2, verdict, found_by, detail, exact_ok), ordered by
    placement.

    A store made before the table existed has verdicts only for the placements swept since;
    ``exact_ok`` (:mod:`fingerlift.sweep.exact_column`) is None where it was not checked, and in
    stores made before the column."""
    columns = {r["name"] for r in _query(store, "PRAGMA table_info(verdicts)")}
    exact = "exact_ok" if "exact_ok" in columns else "NULL AS exact_ok"
    return _query(store, f"SELECT finger1, finger2, verdict, found_by, detail, {exact} FROM verdicts "
                         "ORDER BY finger1, finger2")


def read_exclusions(store: str | Path) -> list[dict]:
    """Every row of ``excluded`` (finger1, finger2, rule, reason), ordered by placement."""
    return _query(store, "SELECT finger1, finger2, rule, reason FROM excluded ORDER BY finger1, finger2")


def write_candidates(conn: sqlite3.Connection, rows: Iterable[tuple], surface: dict) -> None:
    """Store a 3-D sweep's candidate points (tuples in :data:`CANDIDATE_COLUMNS` order) and its
    surface (``meta`` key ``surface``: ``{"nodes": [[x, y, z], ...], "triangles": [[i, j, k], ...]}``
    in m, for the report's drawing), or check them against those already stored.

    Raises
    ------
    ScenarioError
        The store holds other candidate points (meshed differently, e.g. by another gmsh).
    """
    rows = [tuple(r) for r in rows]
    with _transaction(conn):
        stored = [tuple(r) for r in conn.execute(f"SELECT {', '.join(CANDIDATE_COLUMNS)} FROM candidates ORDER BY finger")]
        if not stored:
            conn.executemany(f"INSERT INTO candidates VALUES ({', '.join('?' * len(CANDIDATE_COLUMNS))})", rows)
            conn.execute("INSERT OR REPLACE INTO meta VALUES ('surface', ?)", (canonical_json(surface),))
            return
    same = len(stored) == len(rows) and all(a[:2] == b[:2] and all(abs(u - v) <= 1e-9 * max(1.0, abs(v))
                                                                    for u, v in zip(a[2:], b[2:]))
                                            for a, b in zip(stored, rows))
    if not same:
        raise ScenarioError("holds other candidate points than this sweep computes (the object was meshed "
                            "differently); choose a new --out", key="--out")


def read_candidates(store: str | Path) -> list[dict]:
    """Every row of ``candidates`` (:data:`CANDIDATE_COLUMNS`), ordered by finger index; empty for a
    2-D store or one made before the table."""
    names = {r["name"] for r in _query(store, "SELECT name FROM sqlite_master WHERE type = 'table'")}
    if "candidates" not in names:
        return []
    return _query(store, f"SELECT {', '.join(CANDIDATE_COLUMNS)} FROM candidates ORDER BY finger")
