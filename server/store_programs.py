"""The programs stored: each text kept once (in ``sources``), however often it is posted."""

from __future__ import annotations

import json
import sqlite3
import time
from typing import Any

from reprise.server.database import _AFTER, Database, _digest

# A program's text: from sources where it is kept once, or the row's own (an older
# database's).
PROGRAM_SOURCE = (
    "COALESCE((SELECT text FROM sources WHERE hash = programs.source_hash), programs.source)"
)


class ProgramRecords(Database):
    """The ``programs`` table."""

    def add_program(
        self, pid: str, name: str, source: str, instructions: list[str], kinds: list[str]
    ) -> str:
        """Store a program (its instructions as the knowledge base reads them, and what
        each does), its text kept once however often it is posted; the id of the program:
        ``pid``, or that of the same program (name and text) stored before."""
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
                    "INSERT INTO programs"
                    " (id, name, source, instructions, created, source_hash, kinds)"
                    " VALUES (?, ?, '', ?, ?, ?, ?)",
                    (pid, name, json.dumps(instructions), time.time(), digest, json.dumps(kinds)),
                ),
            ]
        )
        return pid

    def program(self, pid: str) -> dict[str, Any] | None:
        rows = self._exec(
            f"SELECT id, name, {PROGRAM_SOURCE} AS source, instructions, kinds, created"
            " FROM programs WHERE id = ?",
            (pid,),
        )
        return _program(rows[0]) if rows else None

    def programs(self, limit: int, after: str | None = None) -> list[dict[str, Any]]:
        """The programs in the order they were stored, ``limit`` of them, after the
        program ``after`` (from the first without one)."""
        rows = self._exec(
            f"SELECT id, name, {PROGRAM_SOURCE} AS source, instructions, kinds, created"
            f" FROM programs WHERE {_AFTER.format(table='programs')} ORDER BY created, id LIMIT ?",
            (after, after, limit),
        )
        return [_program(r) for r in rows]


def _program(row: sqlite3.Row) -> dict[str, Any]:
    kinds = json.loads(row["kinds"]) if row["kinds"] is not None else None
    return dict(row) | {"instructions": json.loads(row["instructions"]), "kinds": kinds}
