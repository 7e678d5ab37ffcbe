"""The programs stored: each text kept once (in ``sources``), however often it is posted."""

from __future__ import annotations

import json
import sqlite3
import time
from typing import TYPE_CHECKING, Any

from reprise.server.database import _AFTER, Database, _digest

if TYPE_CHECKING:
    from reprise.bridge.knowledge.language import Program

# A program's text: from sources where it is kept once, or the row's own (an older
# database's).
PROGRAM_SOURCE = (
    "COALESCE((SELECT text FROM sources WHERE hash = programs.source_hash), programs.source)"
)
# What a program is said with (ProgramOut); a listing reads a text only for a program stored
# before its lines were kept.
DESCRIBED = "instructions, kinds, lines, slots, positions, created"


class ProgramRecords(Database):
    """The ``programs`` table."""

    def add_program(
        self, pid: str, name: str, source: str, program: Program, positions: dict[str, list[str]]
    ) -> str:
        """Store a program (its instructions as the knowledge base reads them, what each
        does and its line, its feeder slots, where each fault type can strike it), its
        text kept once however often it is posted; the id of the program: ``pid``, or that
        of the same program (name and text) stored before."""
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
                    "INSERT INTO programs (id, name, source, instructions, created,"
                    " source_hash, kinds, lines, slots, positions)"
                    " VALUES (?, ?, '', ?, ?, ?, ?, ?, ?, ?)",
                    (
                        pid,
                        name,
                        json.dumps(list(program.texts)),
                        time.time(),
                        digest,
                        json.dumps(list(program.kinds)),
                        json.dumps([i.line for i in program.instructions]),
                        len(program.layout.slot_sizes),
                        json.dumps(positions),
                    ),
                ),
            ]
        )
        return pid

    def program(self, pid: str) -> dict[str, Any] | None:
        rows = self._exec(
            f"SELECT id, name, {PROGRAM_SOURCE} AS source, {DESCRIBED} FROM programs WHERE id = ?",
            (pid,),
        )
        return _program(rows[0]) if rows else None

    def programs(self, limit: int, after: str | None = None) -> list[dict[str, Any]]:
        """The programs in the order they were stored, ``limit`` of them, after the
        program ``after`` (from the first without one)."""
        rows = self._exec(
            f"SELECT id, name, {DESCRIBED}, CASE WHEN lines IS NULL THEN {PROGRAM_SOURCE} END"
            f" AS source FROM programs WHERE {_AFTER.format(table='programs')}"
            " ORDER BY created, id LIMIT ?",
            (after, after, limit),
        )
        return [_program(r) for r in rows]


def _program(row: sqlite3.Row) -> dict[str, Any]:
    def loaded(column: str) -> Any:
        return json.loads(row[column]) if row[column] is not None else None

    return dict(row) | {c: loaded(c) for c in ("instructions", "kinds", "lines", "positions")}
