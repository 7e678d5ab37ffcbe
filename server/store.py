"""Persistence on an embedded SQLite database under ``REPRISE_DATA_DIR``.

Programs, runs, each run's events and the pictures of its key moments, the
rules users added, campaigns and each campaign trial's outcome are written
as they happen, each in its own
transaction (WAL journal), so that after the server is killed everything
it had acknowledged is still there. A run or a campaign the server was in
the middle of when it stopped is marked ``interrupted`` when it starts
again (a campaign keeps the trials it had done).

The rule set has versions: every rule added or removed makes a new one,
recorded in ``rule_versions`` in the same transaction as the rule, so a
decision's ``rules_in_force`` can be resolved to the rules in force then.

Every failure to read or write is a :class:`StorageError` (503), never a
half-done change. The database file is watched: if it is deleted or
replaced while the server runs, every later write is refused (and
``/health`` says so) rather than going to a file nobody will open again.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any

from reprise.bridge.errors import QuotaError, StorageError

SCHEMA = """
CREATE TABLE IF NOT EXISTS programs (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, source TEXT NOT NULL,
    instructions TEXT NOT NULL, created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY, program_id TEXT, source TEXT NOT NULL, faults TEXT NOT NULL,
    seed INTEGER NOT NULL, monitor TEXT NOT NULL, status TEXT NOT NULL, reason TEXT,
    created REAL NOT NULL, started REAL, finished REAL,
    final_models TEXT, final_world TEXT, silent_failure TEXT);
CREATE TABLE IF NOT EXISTS events (
    run_id TEXT NOT NULL, seq INTEGER NOT NULL, body TEXT NOT NULL,
    PRIMARY KEY (run_id, seq));
CREATE TABLE IF NOT EXISTS pictures (
    run_id TEXT NOT NULL, seq INTEGER NOT NULL, t REAL NOT NULL, png BLOB NOT NULL,
    models TEXT NOT NULL, differences TEXT NOT NULL, PRIMARY KEY (run_id, seq));
CREATE TABLE IF NOT EXISTS rules (
    id TEXT PRIMARY KEY, text TEXT NOT NULL, kind TEXT NOT NULL, name TEXT NOT NULL,
    clauses TEXT NOT NULL, created REAL NOT NULL, deleted REAL);
CREATE TABLE IF NOT EXISTS rule_versions (
    version INTEGER PRIMARY KEY, rule_id TEXT NOT NULL, op TEXT NOT NULL,
    reason TEXT, time REAL NOT NULL);
CREATE TABLE IF NOT EXISTS campaigns (
    id TEXT PRIMARY KEY, program_id TEXT NOT NULL, request TEXT NOT NULL,
    status TEXT NOT NULL, reason TEXT, runs INTEGER NOT NULL, created REAL NOT NULL,
    finished REAL, report TEXT);
CREATE TABLE IF NOT EXISTS rule_health (
    rule_id TEXT PRIMARY KEY, cut_offs INTEGER NOT NULL, in_a_row INTEGER NOT NULL,
    last_run TEXT, last_reason TEXT);
CREATE TABLE IF NOT EXISTS sources (
    hash TEXT PRIMARY KEY, text TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS campaign_trials (
    campaign_id TEXT NOT NULL, n INTEGER NOT NULL, body TEXT NOT NULL,
    PRIMARY KEY (campaign_id, n));
"""
ACTIVE = ("pending", "running", "recovering")
# How many errors a run found, and how many recoveries put things right: from its events.
COUNTS = (
    "(SELECT COUNT(*) FROM events e WHERE e.run_id = runs.id AND json_extract(e.body, '$.type')"
    " IN ('error_detected', 'precondition_failed')) AS errors,"
    " (SELECT COUNT(*) FROM events e WHERE e.run_id = runs.id"
    " AND json_extract(e.body, '$.type') = 'recovery_succeeded') AS recoveries"
)
# Columns later versions added to tables an older database already has.
ADDED_COLUMNS = (
    ("runs", "silent_failure", "TEXT"),
    ("runs", "costs", "TEXT"),
    ("programs", "source_hash", "TEXT"),  # its text in sources (each text is stored once)
    ("runs", "source_hash", "TEXT"),
    ("rules", "text_hash", "TEXT"),  # its text in sources: one added and removed again is kept once
)
# A program's text and a run's: from sources where it is kept once, or the row's own (an
# older database's).
PROGRAM_SOURCE = (
    "COALESCE((SELECT text FROM sources WHERE hash = programs.source_hash), programs.source)"
)
RUN_SOURCE = "COALESCE((SELECT text FROM sources WHERE hash = runs.source_hash), runs.source)"
RULE_TEXT = "COALESCE((SELECT text FROM sources WHERE hash = rules.text_hash), rules.text)"
RULE_COLUMNS = f"id, {RULE_TEXT} AS text, kind, name, clauses, created, deleted"

RULE_OPS = ("add", "delete", "unload")  # unload: a stored rule that no longer loads


class Store:
    """One SQLite database, shared by the request handlers and the run threads."""

    def __init__(self, data_dir: Path, max_bytes: int | None = None) -> None:
        self.path = data_dir / "reprise.sqlite3"
        self.max_bytes = max_bytes  # the data dir's quota: the database and its journal
        self._db: sqlite3.Connection | None = None
        self._lock = threading.Lock()
        self._identity: tuple[int, int] | None = None
        self._lost: str | None = None

    def open(self) -> None:
        """Open (or create) the database.

        Raises:
            StorageError: the data dir cannot be made or written, or the file opened.
        """
        directory = self.path.parent
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StorageError(
                f"cannot create the data dir {directory}: {e.strerror} (REPRISE_DATA_DIR)"
            ) from None
        if not os.access(directory, os.W_OK | os.X_OK):
            raise StorageError(
                f"the data dir {directory} cannot be written: the database and its journal "
                "live there (REPRISE_DATA_DIR must name a writable directory)"
            )
        self._take_lock(directory)
        try:
            db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            db.row_factory = sqlite3.Row
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=NORMAL")  # durable against a killed process
            db.executescript(SCHEMA)
            for table, column, kind in ADDED_COLUMNS:
                have = {r["name"] for r in db.execute(f"PRAGMA table_info({table})")}
                if column not in have:
                    db.execute(f"ALTER TABLE {table} ADD COLUMN {column} {kind}")
        except sqlite3.Error as e:
            self._release_lock()
            raise StorageError(f"cannot open the database {self.path}: {e}") from None
        self._db = db
        self._identity = self._file_identity()

    def _take_lock(self, directory: Path) -> None:
        """One server to a data dir: a second one would mark the first one's runs
        interrupted and write beside it. The lock goes with the process, kill -9 too."""
        path = directory / "reprise.lock"
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise StorageError(f"cannot open {path}: {e.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise StorageError(
                f"the data dir {directory} is in use by another Reprise server (pid {holder}): "
                "stop it, or give this one a REPRISE_DATA_DIR of its own"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._lock_fd: int | None = fd

    def _release_lock(self) -> None:
        fd = getattr(self, "_lock_fd", None)
        if fd is not None:
            os.close(fd)  # releases the lock
            self._lock_fd = None

    def close(self) -> None:
        if self._db is not None:
            self._db.close()
            self._db = None
        self._release_lock()

    def problem(self) -> str | None:
        """Why the store cannot be written, or None when it can."""
        if self._lost is None and self._db is not None and self._file_identity() != self._identity:
            self._lost = (
                f"the database file {self.path} was removed or replaced while the server ran: "
                "writes are refused until the server is restarted"
            )
        return self._lost

    def size(self) -> int:
        """Bytes the database takes on disk, its journal with it."""
        total = 0
        for path in (self.path, self.path.with_name(self.path.name + "-wal")):
            with contextlib.suppress(OSError):  # no journal yet
                total += os.stat(path).st_size
        return total

    def _check_room(self) -> None:
        """QuotaError when the database has reached its quota: what would store anything
        new is refused, in words, and nothing stored is touched (runs still end, rules may
        still be removed, the service starts)."""
        assert self.max_bytes is not None
        used = self.size()
        if used >= self.max_bytes:
            raise QuotaError(
                f"the store is full: it holds {used:,} bytes, its quota is {self.max_bytes:,} "
                "(REPRISE_MAX_DATA_BYTES); nothing more is stored until room is made"
            )

    def _file_identity(self) -> tuple[int, int] | None:
        try:
            st = os.stat(self.path)
        except OSError:
            return None
        return (st.st_dev, st.st_ino)

    def _exec(self, sql: str, args: tuple[Any, ...] = ()) -> list[sqlite3.Row]:
        return self._transaction([(sql, args)])

    def _transaction(self, statements: list[tuple[str, tuple[Any, ...]]]) -> list[sqlite3.Row]:
        """Run the statements in one transaction; the rows of the last one."""
        assert self._db is not None, "Store.open() first"
        writes = any(not sql.lstrip().upper().startswith("SELECT") for sql, _ in statements)
        with self._lock:
            if writes and self.problem() is not None:
                raise StorageError(str(self._lost))
            if self.max_bytes is not None and any(_grows(sql) for sql, _ in statements):
                self._check_room()
            try:
                if len(statements) == 1:
                    sql, args = statements[0]
                    return self._db.execute(sql, args).fetchall()
                self._db.execute("BEGIN IMMEDIATE")
                try:
                    rows: list[sqlite3.Row] = []
                    for sql, args in statements:
                        rows = self._db.execute(sql, args).fetchall()
                    self._db.execute("COMMIT")
                except BaseException:
                    self._db.execute("ROLLBACK")
                    raise
                return rows
            except sqlite3.Error as e:
                raise StorageError(
                    f"the database cannot be {'written' if writes else 'read'}: {e}"
                ) from None

    # -- programs -------------------------------------------------------

    def add_program(self, pid: str, name: str, source: str, instructions: list[str]) -> str:
        """Store a program, its text kept once however often it is posted; the id of the
        program: ``pid``, or that of the same program (name and text) stored before."""
        digest = _digest(source)
        same = self._exec(
            "SELECT id FROM programs WHERE name = ? AND source_hash = ? LIMIT 1", (name, digest)
        )
        if same:
            return str(same[0]["id"])
        self._transaction(
            [
                ("INSERT OR IGNORE INTO sources VALUES (?, ?)", (digest, source)),
                (
                    "INSERT INTO programs (id, name, source, instructions, created, source_hash)"
                    " VALUES (?, ?, '', ?, ?, ?)",
                    (pid, name, json.dumps(instructions), time.time(), digest),
                ),
            ]
        )
        return pid

    def program(self, pid: str) -> dict[str, Any] | None:
        rows = self._exec(
            f"SELECT id, name, {PROGRAM_SOURCE} AS source, instructions, created FROM programs"
            " WHERE id = ?",
            (pid,),
        )
        return _program(rows[0]) if rows else None

    def programs(self, limit: int, after: str | None = None) -> list[dict[str, Any]]:
        """The programs in the order they were stored, ``limit`` of them, after the
        program ``after`` (from the first without one); without their texts."""
        rows = self._exec(
            "SELECT id, name, instructions, created FROM programs"
            f" WHERE {_AFTER.format(table='programs')} ORDER BY created, id LIMIT ?",
            (after, after, limit),
        )
        return [_program(r) for r in rows]

    # -- runs -----------------------------------------------------------

    def add_run(self, run: dict[str, Any]) -> None:
        digest = _digest(run["source"])
        self._transaction(
            [
                ("INSERT OR IGNORE INTO sources VALUES (?, ?)", (digest, run["source"])),
                (
                    "INSERT INTO runs (id, program_id, source, faults, seed, monitor, status,"
                    " created, source_hash) VALUES (?, ?, '', ?, ?, ?, 'pending', ?, ?)",
                    (
                        run["id"],
                        run["program_id"],
                        json.dumps(run["faults"]),
                        run["seed"],
                        run["monitor"],
                        time.time(),
                        digest,
                    ),
                ),
            ]
        )

    def set_status(self, rid: str, status: str) -> None:
        if status == "running":
            self._exec(
                "UPDATE runs SET status = ?, started = COALESCE(started, ?) WHERE id = ?",
                (status, time.time(), rid),
            )
        else:
            self._exec("UPDATE runs SET status = ? WHERE id = ?", (status, rid))

    def finish_run(
        self,
        rid: str,
        status: str,
        reason: str | None,
        models: dict[str, Any] | None,
        world: dict[str, Any] | None,
        silent_failure: str | None = None,
        costs: dict[str, Any] | None = None,
    ) -> None:
        self._exec(
            "UPDATE runs SET status = ?, reason = ?, finished = ?, final_models = ?,"
            " final_world = ?, silent_failure = ?, costs = ? WHERE id = ?",
            (
                status,
                reason,
                time.time(),
                json.dumps(models),
                json.dumps(world),
                silent_failure,
                json.dumps(costs) if costs is not None else None,
                rid,
            ),
        )

    def run(self, rid: str) -> dict[str, Any] | None:
        rows = self._exec(
            "SELECT id, program_id, faults, seed, monitor, status, reason, created, started,"
            f" finished, final_models, final_world, silent_failure, costs, {RUN_SOURCE} AS source,"
            f" {COUNTS} FROM runs WHERE id = ?",
            (rid,),
        )
        return _run(rows[0]) if rows else None

    def runs(self, limit: int, before: str | None = None) -> list[dict[str, Any]]:
        """The latest ``limit`` runs (those before the run ``before``, with one), oldest
        first, without their texts and final models (a listing need not read them)."""
        rows = self._exec(
            "SELECT * FROM (SELECT id, program_id, faults, seed, monitor, status,"
            " reason, created, started, finished, NULL AS final_models, final_world,"
            f" silent_failure, {COUNTS}"
            " FROM runs WHERE ? IS NULL OR (created, rowid) <"
            " (SELECT created, rowid FROM runs WHERE id = ?)"
            " ORDER BY created DESC, rowid DESC LIMIT ?) ORDER BY created, id",
            (before, before, limit),
        )
        return [_run(r) for r in rows]

    def interrupt_active_runs(self) -> list[str]:
        """Mark the runs a previous server left unfinished; returns their ids."""
        marks = ",".join("?" * len(ACTIVE))
        rows = self._exec(f"SELECT id FROM runs WHERE status IN ({marks})", ACTIVE)
        self._transaction(
            [
                (
                    "UPDATE runs SET status = 'interrupted', finished = ?,"
                    " reason = 'the server stopped before it started' WHERE status = 'pending'",
                    (time.time(),),
                ),
                (
                    f"UPDATE runs SET status = 'interrupted', finished = ?,"
                    f" reason = 'the server stopped during the run' WHERE status IN ({marks})",
                    (time.time(), *ACTIVE),
                ),
            ]
        )
        return [r["id"] for r in rows]

    # -- events ---------------------------------------------------------

    def add_event(self, rid: str, event: dict[str, Any], text: str | None = None) -> None:
        """Store an event (``text``: it as JSON, when that is made already)."""
        body = json.dumps(event) if text is None else text
        self._exec("INSERT INTO events VALUES (?, ?, ?)", (rid, event["seq"], body))

    def event_rows(self, rid: str, after: int, limit: int) -> list[tuple[int, str, str]]:
        """The run's events after seq ``after``, ``limit`` at most, each as its seq, its
        type and its JSON (as stored: nothing is read into objects)."""
        rows = self._exec(
            "SELECT seq, json_extract(body, '$.type') AS type, body FROM events"
            " WHERE run_id = ? AND seq > ? ORDER BY seq LIMIT ?",
            (rid, after, limit),
        )
        return [(int(r["seq"]), str(r["type"]), str(r["body"])) for r in rows]

    def events(self, rid: str, after: int = 0, limit: int = -1) -> list[dict[str, Any]]:
        """The run's events after seq ``after``, ``limit`` of them at most (-1: all)."""
        return [json.loads(text) for _, _, text in self.event_rows(rid, after, limit)]

    # -- the pictures of a run's key moments -----------------------------

    def add_picture(
        self,
        rid: str,
        seq: int,
        t: float,
        png: bytes,
        models: dict[str, Any],
        differences: dict[str, Any],
    ) -> None:
        """The scene at the event ``seq`` of run ``rid``, with the models then."""
        self._exec(
            "INSERT OR REPLACE INTO pictures VALUES (?, ?, ?, ?, ?, ?)",
            (rid, seq, t, png, json.dumps(models), json.dumps(differences)),
        )

    def picture(self, rid: str, seq: int) -> bytes | None:
        rows = self._exec("SELECT png FROM pictures WHERE run_id = ? AND seq = ?", (rid, seq))
        return bytes(rows[0]["png"]) if rows else None

    def last_picture(self, rid: str) -> bytes | None:
        rows = self._exec(
            "SELECT png FROM pictures WHERE run_id = ? ORDER BY seq DESC LIMIT 1", (rid,)
        )
        return bytes(rows[0]["png"]) if rows else None

    def moment_seqs(self, rid: str) -> list[int]:
        """The seqs of the run's key moments, oldest first."""
        rows = self._exec("SELECT seq FROM pictures WHERE run_id = ? ORDER BY seq", (rid,))
        return [int(r["seq"]) for r in rows]

    def moment(self, rid: str, seq: int) -> dict[str, Any] | None:
        """The key moment at the event ``seq`` of the run: its event's ``seq``, ``type``
        and ``t``, the ``models`` then and their ``differences``."""
        rows = self._exec(
            "SELECT p.seq, p.t, p.models, p.differences, e.body FROM pictures p"
            " LEFT JOIN events e ON e.run_id = p.run_id AND e.seq = p.seq"
            " WHERE p.run_id = ? AND p.seq = ?",
            (rid, seq),
        )
        if not rows:
            return None
        r = rows[0]
        return {
            "seq": r["seq"],
            "type": json.loads(r["body"])["type"] if r["body"] else None,
            "t": r["t"],
            "models": json.loads(r["models"]),
            "differences": json.loads(r["differences"]),
        }

    # -- campaigns ------------------------------------------------------

    def add_campaign(self, cid: str, program_id: str, request: dict[str, Any], runs: int) -> None:
        self._exec(
            "INSERT INTO campaigns (id, program_id, request, status, runs, created)"
            " VALUES (?, ?, ?, 'running', ?, ?)",
            (cid, program_id, json.dumps(request), runs, time.time()),
        )

    def add_campaign_trial(self, cid: str, n: int, entry: dict[str, Any]) -> None:
        """One run of a campaign, done (``n``: its place in the campaign, from 0)."""
        self._exec("INSERT INTO campaign_trials VALUES (?, ?, ?)", (cid, n, json.dumps(entry)))

    def campaign_trials(self, cid: str) -> list[dict[str, Any]]:
        rows = self._exec(
            "SELECT body FROM campaign_trials WHERE campaign_id = ? ORDER BY n", (cid,)
        )
        return [json.loads(r["body"]) for r in rows]

    def campaign_outcomes(self, cid: str) -> dict[str, int]:
        """How many of the campaign's trials (runs) came out each way so far."""
        rows = self._exec(
            "SELECT json_extract(body, '$.outcome') AS outcome, COUNT(*) AS n"
            " FROM campaign_trials WHERE campaign_id = ? GROUP BY outcome",
            (cid,),
        )
        return {str(r["outcome"]): int(r["n"]) for r in rows}

    def finish_campaign(
        self, cid: str, status: str, reason: str | None, report: dict[str, Any] | None
    ) -> None:
        self._exec(
            "UPDATE campaigns SET status = ?, reason = ?, finished = ?, report = ? WHERE id = ?",
            (status, reason, time.time(), json.dumps(report) if report else None, cid),
        )

    def campaign(self, cid: str, report: bool = True) -> dict[str, Any] | None:
        what = "*" if report else "id, program_id, request, status, reason, runs, created, finished"
        rows = self._exec(f"SELECT {what} FROM campaigns WHERE id = ?", (cid,))
        return _campaign(rows[0]) if rows else None

    def campaigns(self, limit: int, after: str | None = None) -> list[dict[str, Any]]:
        """The campaigns in the order they began, ``limit`` of them, after the campaign
        ``after`` (from the first without one); without their reports."""
        rows = self._exec(
            "SELECT id, program_id, request, status, reason, runs, created, finished"
            f" FROM campaigns WHERE {_AFTER.format(table='campaigns')}"
            " ORDER BY created, id LIMIT ?",
            (after, after, limit),
        )
        return [_campaign(r) for r in rows]

    def campaign_report_text(self, cid: str) -> str | None:
        """The campaign's report as the JSON it is stored as (not read into objects: a
        report of 5,000 trials is megabytes), or None."""
        rows = self._exec("SELECT report FROM campaigns WHERE id = ?", (cid,))
        return str(rows[0]["report"]) if rows and rows[0]["report"] else None

    def latest_campaign(self, program_id: str) -> dict[str, Any] | None:
        """The program's latest campaign that has a report."""
        rows = self._exec(
            "SELECT * FROM campaigns WHERE program_id = ? AND report IS NOT NULL"
            " AND status IN ('done', 'interrupted') ORDER BY created DESC LIMIT 1",
            (program_id,),
        )
        return _campaign(rows[0]) if rows else None

    def running_campaigns(self) -> list[str]:
        rows = self._exec("SELECT id FROM campaigns WHERE status = 'running'")
        return [r["id"] for r in rows]

    # -- rules ----------------------------------------------------------

    def rule_version(self) -> int:
        """The version of the rule set now (0: only the built-in rules, ever)."""
        rows = self._exec("SELECT COALESCE(MAX(version), 0) AS v FROM rule_versions")
        return int(rows[0]["v"])

    def add_rule(self, rule: dict[str, Any], version: int) -> None:
        """Store an added rule as rule set ``version``."""
        digest = _digest(rule["text"])
        self._transaction(
            [
                ("INSERT OR IGNORE INTO sources VALUES (?, ?)", (digest, rule["text"])),
                (
                    "INSERT INTO rules (id, text, kind, name, clauses, created, text_hash)"
                    " VALUES (?, '', ?, ?, ?, ?, ?)",
                    (
                        rule["id"],
                        rule["kind"],
                        rule["name"],
                        json.dumps(rule["clauses"]),
                        rule["created"],
                        digest,
                    ),
                ),
                _version_row(version, rule["id"], "add"),
            ]
        )

    def delete_rule(
        self, rule_id: str, version: int, op: str = "delete", reason: str | None = None
    ) -> None:
        """Mark a rule deleted (``op`` delete), or no longer loading (``unload``), as
        rule set ``version``."""
        self._transaction(
            [
                ("UPDATE rules SET deleted = ? WHERE id = ?", (time.time(), rule_id)),
                _version_row(version, rule_id, op, reason),
            ]
        )

    def rule_outcomes(
        self, run_id: str, ran: list[str], cut_off: str | None, reason: str | None
    ) -> None:
        """A run has ended: the added rules that ran in it (``ran``) and the one it cut
        off, if any. A rule cut off counts one more, and one more in a row; one that ran
        and was not cut off starts its row again."""
        statements: list[tuple[str, tuple[Any, ...]]] = []
        for rule_id in dict.fromkeys([*ran, *([cut_off] if cut_off else [])]):
            cut = rule_id == cut_off
            statements.append(
                (
                    "INSERT INTO rule_health VALUES (?, ?, ?, ?, ?) ON CONFLICT(rule_id) DO UPDATE"
                    " SET cut_offs = cut_offs + excluded.cut_offs,"
                    " in_a_row = CASE WHEN excluded.cut_offs > 0 THEN in_a_row + 1 ELSE 0 END,"
                    " last_run = COALESCE(excluded.last_run, last_run),"
                    " last_reason = COALESCE(excluded.last_reason, last_reason)",
                    (
                        rule_id,
                        int(cut),
                        int(cut),
                        run_id if cut else None,
                        reason if cut else None,
                    ),
                )
            )
        if statements:
            self._transaction(statements)

    def rule_health(self) -> dict[str, dict[str, Any]]:
        """For each added rule ever cut off: ``cut_offs``, ``in_a_row``, ``last_run``,
        ``last_reason``."""
        rows = self._exec("SELECT * FROM rule_health WHERE cut_offs > 0")
        return {r["rule_id"]: dict(r) for r in rows}

    def rules(self, limit: int = -1, after: str | None = None) -> list[dict[str, Any]]:
        """The rules in force, oldest first (``limit`` of them after the rule ``after``)."""
        rows = self._exec(
            f"SELECT {RULE_COLUMNS} FROM rules WHERE deleted IS NULL"
            " AND (? IS NULL OR (created, id) > (SELECT created, id FROM rules WHERE id = ?))"
            " ORDER BY created, id LIMIT ?",
            (after, after, limit),
        )
        return [dict(r) | {"clauses": json.loads(r["clauses"])} for r in rows]

    def rule(self, rule_id: str) -> dict[str, Any] | None:
        rows = self._exec(
            f"SELECT {RULE_COLUMNS} FROM rules WHERE deleted IS NULL AND id = ?", (rule_id,)
        )
        return dict(rows[0]) | {"clauses": json.loads(rows[0]["clauses"])} if rows else None

    def rule_clause_count(self, kind: str | None = None) -> int:
        """Clauses of the rules in force, all together, or those of one ``kind``."""
        rows = self._exec(
            "SELECT COUNT(*) AS n FROM rules, json_each(rules.clauses) AS c"
            " WHERE deleted IS NULL AND (? IS NULL OR json_extract(c.value, '$.kind') = ?)",
            (kind, kind),
        )
        return int(rows[0]["n"])

    def rule_chars(self) -> int:
        """Characters of the texts of the rules in force, all together."""
        rows = self._exec(
            f"SELECT COALESCE(SUM(LENGTH({RULE_TEXT})), 0) AS n FROM rules WHERE deleted IS NULL"
        )
        return int(rows[0]["n"])

    def rule_set(self, version: int) -> dict[str, Any] | None:
        """The rules in force in rule set ``version``, or None if there is no such version."""
        if version < 0 or version > self.rule_version():
            return None
        rows = self._exec(
            f"SELECT rules.id, kind, name, {RULE_TEXT} AS text, created FROM rules WHERE"
            " (SELECT op FROM rule_versions v WHERE v.rule_id = rules.id AND v.version <= ?"
            "  ORDER BY v.version DESC LIMIT 1) = 'add' ORDER BY rules.created, rules.id",
            (version,),
        )
        when = self._exec("SELECT time FROM rule_versions WHERE version = ?", (version,))
        return {
            "version": version,
            "since": when[0]["time"] if when else None,
            "rules": [dict(r) for r in rows],
        }


def _version_row(
    version: int, rule_id: str, op: str, reason: str | None = None
) -> tuple[str, tuple[Any, ...]]:
    assert op in RULE_OPS
    return (
        "INSERT INTO rule_versions (version, rule_id, op, reason, time) VALUES (?, ?, ?, ?, ?)",
        (version, rule_id, op, reason, time.time()),
    )


# The rows after the one whose id is the second and third argument (the first: none given).
_AFTER = "(? IS NULL OR (created, id) > (SELECT created, id FROM {table} WHERE id = ?))"


# The bookkeeping a full store still takes: a rule removed, the runs a stop left marked,
# how rules fared (small; what users store is refused past the quota).
_BOOKKEEPING = ("RULE_VERSIONS", "RULE_HEALTH")


def _grows(sql: str) -> bool:
    """Whether the statement stores something new (what the quota bounds)."""
    head = sql.lstrip().upper()
    return head.startswith("INSERT") and not any(t in head[:60] for t in _BOOKKEEPING)


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()


def _program(row: sqlite3.Row) -> dict[str, Any]:
    return dict(row) | {"instructions": json.loads(row["instructions"])}


def _run(row: sqlite3.Row) -> dict[str, Any]:
    d = dict(row)
    d["faults"] = json.loads(d["faults"])
    for key in ("final_models", "final_world", "costs"):
        if key in d:
            d[key] = json.loads(d[key]) if d[key] else None
    return d


def _campaign(row: sqlite3.Row) -> dict[str, Any]:
    d = dict(row)
    d["request"] = json.loads(d["request"])
    if "report" in d:
        d["report"] = json.loads(d["report"]) if d["report"] else None
    return d
