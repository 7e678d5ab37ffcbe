"""The campaigns stored, and each campaign trial's outcome as it ends.

A campaign the server was in the middle of when it stopped is marked
``interrupted`` when it starts again (it keeps the trials it had done).
"""

from __future__ import annotations

import json
import sqlite3
import time
from typing import Any

from reprise.server.database import _AFTER, Database


class CampaignRecords(Database):
    """The ``campaigns`` and ``campaign_trials`` tables."""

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


def _campaign(row: sqlite3.Row) -> dict[str, Any]:
    d = dict(row)
    d["request"] = json.loads(d["request"])
    if "report" in d:
        d["report"] = json.loads(d["report"]) if d["report"] else None
    return d
