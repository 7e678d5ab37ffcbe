"""Persistence on an embedded SQLite database under ``REPRISE_DATA_DIR``.

Programs, runs, each run's events and the rules users added are written
as they happen, each in its own transaction (WAL journal), so that after
the server is killed everything it had acknowledged is still there. A run
the server was in the middle of when it stopped is marked ``interrupted``
when it starts again.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any

SCHEMA = """
CREATE TABLE IF NOT EXISTS programs (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, source TEXT NOT NULL,
    instructions TEXT NOT NULL, created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY, program_id TEXT, source TEXT NOT NULL, faults TEXT NOT NULL,
    seed INTEGER NOT NULL, monitor TEXT NOT NULL, status TEXT NOT NULL, reason TEXT,
    created REAL NOT NULL, started REAL, finished REAL,
    final_models TEXT, final_world TEXT);
CREATE TABLE IF NOT EXISTS events (
    run_id TEXT NOT NULL, seq INTEGER NOT NULL, body TEXT NOT NULL,
    PRIMARY KEY (run_id, seq));
CREATE TABLE IF NOT EXISTS rules (
    id TEXT PRIMARY KEY, text TEXT NOT NULL, kind TEXT NOT NULL, name TEXT NOT NULL,
    clauses TEXT NOT NULL, created REAL NOT NULL, deleted REAL);
"""
ACTIVE = ("pending", "running", "recovering")


class Store:
    """One SQLite database, shared by the request handlers and the run threads."""

    def __init__(self, data_dir: Path) -> None:
        self.path = data_dir / "reprise.sqlite3"
        self._db: sqlite3.Connection | None = None
        self._lock = threading.Lock()

    def open(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        db.row_factory = sqlite3.Row
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=NORMAL")  # durable against a killed process
        db.executescript(SCHEMA)
        self._db = db

    def close(self) -> None:
        if self._db is not None:
            self._db.close()
            self._db = None

    def _exec(self, sql: str, args: tuple[Any, ...] = ()) -> list[sqlite3.Row]:
        assert self._db is not None, "Store.open() first"
        with self._lock:
            return self._db.execute(sql, args).fetchall()

    # -- programs -------------------------------------------------------

    def add_program(self, pid: str, name: str, source: str, instructions: list[str]) -> None:
        self._exec(
            "INSERT INTO programs VALUES (?, ?, ?, ?, ?)",
            (pid, name, source, json.dumps(instructions), time.time()),
        )

    def program(self, pid: str) -> dict[str, Any] | None:
        rows = self._exec("SELECT * FROM programs WHERE id = ?", (pid,))
        return _program(rows[0]) if rows else None

    def programs(self) -> list[dict[str, Any]]:
        return [_program(r) for r in self._exec("SELECT * FROM programs ORDER BY created")]

    # -- runs -----------------------------------------------------------

    def add_run(self, run: dict[str, Any]) -> None:
        self._exec(
            "INSERT INTO runs (id, program_id, source, faults, seed, monitor, status, created)"
            " VALUES (?, ?, ?, ?, ?, ?, 'pending', ?)",
            (
                run["id"],
                run["program_id"],
                run["source"],
                json.dumps(run["faults"]),
                run["seed"],
                run["monitor"],
                time.time(),
            ),
        )

    def set_status(self, rid: str, status: str, reason: str | None = None) -> None:
        now = time.time()
        if status == "running":
            self._exec(
                "UPDATE runs SET status = ?, started = COALESCE(started, ?) WHERE id = ?",
                (status, now, rid),
            )
        else:
            self._exec("UPDATE runs SET status = ? WHERE id = ?", (status, rid))
        if reason is not None:
            self._exec("UPDATE runs SET reason = ? WHERE id = ?", (reason, rid))

    def finish_run(
        self,
        rid: str,
        status: str,
        reason: str | None,
        models: dict[str, Any] | None,
        world: dict[str, Any] | None,
    ) -> None:
        self._exec(
            "UPDATE runs SET status = ?, reason = ?, finished = ?, final_models = ?,"
            " final_world = ? WHERE id = ?",
            (status, reason, time.time(), json.dumps(models), json.dumps(world), rid),
        )

    def run(self, rid: str) -> dict[str, Any] | None:
        rows = self._exec("SELECT * FROM runs WHERE id = ?", (rid,))
        return _run(rows[0]) if rows else None

    def runs(self) -> list[dict[str, Any]]:
        return [_run(r) for r in self._exec("SELECT * FROM runs ORDER BY created")]

    def interrupt_active_runs(self) -> list[str]:
        """Mark the runs a previous server left unfinished; returns their ids."""
        marks = ",".join("?" * len(ACTIVE))
        rows = self._exec(f"SELECT id FROM runs WHERE status IN ({marks})", ACTIVE)
        self._exec(
            f"UPDATE runs SET status = 'interrupted', finished = ?,"
            f" reason = 'the server stopped during the run' WHERE status IN ({marks})",
            (time.time(), *ACTIVE),
        )
        return [r["id"] for r in rows]

    # -- events ---------------------------------------------------------

    def add_event(self, rid: str, event: dict[str, Any]) -> None:
        self._exec("INSERT INTO events VALUES (?, ?, ?)", (rid, event["seq"], json.dumps(event)))

    def events(self, rid: str, after: int = 0) -> list[dict[str, Any]]:
        rows = self._exec(
            "SELECT body FROM events WHERE run_id = ? AND seq > ? ORDER BY seq", (rid, after)
        )
        return [json.loads(r["body"]) for r in rows]

    # -- rules ----------------------------------------------------------

    def add_rule(self, rule: dict[str, Any]) -> None:
        self._exec(
            "INSERT INTO rules (id, text, kind, name, clauses, created) VALUES (?, ?, ?, ?, ?, ?)",
            (
                rule["id"],
                rule["text"],
                rule["kind"],
                rule["name"],
                json.dumps(rule["clauses"]),
                rule["created"],
            ),
        )

    def delete_rule(self, rule_id: str) -> None:
        self._exec("UPDATE rules SET deleted = ? WHERE id = ?", (time.time(), rule_id))

    def rules(self) -> list[dict[str, Any]]:
        rows = self._exec("SELECT * FROM rules WHERE deleted IS NULL ORDER BY created, id")
        return [dict(r) | {"clauses": json.loads(r["clauses"])} for r in rows]


def _program(row: sqlite3.Row) -> dict[str, Any]:
    return dict(row) | {"instructions": json.loads(row["instructions"])}


def _run(row: sqlite3.Row) -> dict[str, Any]:
    d = dict(row)
    d["faults"] = json.loads(d["faults"])
    for key in ("final_models", "final_world"):
        d[key] = json.loads(d[key]) if d[key] else None
    return d
