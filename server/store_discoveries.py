"""The discoveries stored (``reprise discover`` over HTTP), each with its report once ended.

A discovery the server was in the middle of when it stopped is marked ``interrupted``
when it starts again: what it had found is lost with its worker processes (its report
is written when it ends).
"""

from __future__ import annotations

import json
import sqlite3
import time
from typing import Any

from reprise.server.database import _AFTER, Database

_COLUMNS = "id, program_id, request, status, reason, created, finished"


class DiscoveryRecords(Database):
    """The ``discoveries`` table."""

    def add_discovery(self, did: str, program_id: str, request: dict[str, Any]) -> None:
        self._exec(
            "INSERT INTO discoveries (id, program_id, request, status, created)"
            " VALUES (?, ?, ?, 'running', ?)",
            (did, program_id, json.dumps(request), time.time()),
        )

    def finish_discovery(
        self, did: str, status: str, reason: str | None, report: dict[str, Any] | None
    ) -> None:
        self._exec(
            "UPDATE discoveries SET status = ?, reason = ?, finished = ?, report = ? WHERE id = ?",
            (status, reason, time.time(), json.dumps(report) if report else None, did),
        )

    def discovery(self, did: str) -> dict[str, Any] | None:
        rows = self._exec("SELECT * FROM discoveries WHERE id = ?", (did,))
        return _discovery(rows[0]) if rows else None

    def discoveries(self, limit: int, after: str | None = None) -> list[dict[str, Any]]:
        """In the order they began, ``limit`` after ``after``; without their reports."""
        rows = self._exec(
            f"SELECT {_COLUMNS} FROM discoveries WHERE {_AFTER.format(table='discoveries')}"
            " ORDER BY created, id LIMIT ?",
            (after, after, limit),
        )
        return [_discovery(r) for r in rows]

    def interrupt_discoveries(self) -> list[str]:
        """End the discoveries a previous server left running, ``interrupted``."""
        ids = [r["id"] for r in self._exec("SELECT id FROM discoveries WHERE status = 'running'")]
        for did in ids:
            self.finish_discovery(did, "interrupted", "the server stopped during it", None)
        return ids


def _discovery(row: sqlite3.Row) -> dict[str, Any]:
    d = dict(row)
    d["request"] = json.loads(d["request"])
    if "report" in d:
        d["report"] = json.loads(d["report"]) if d["report"] else None
    return d
