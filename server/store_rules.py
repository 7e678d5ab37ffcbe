"""The rules users added, the versions of the rule set, and how each rule fared.

The rule set has versions: every rule added or removed makes a new one,
recorded in ``rule_versions`` in the same transaction as the rule, so a
decision's ``rules_in_force`` can be resolved to the rules in force then.
"""

from __future__ import annotations

import json
import sqlite3
import time
from typing import Any

from reprise.server.database import _AFTER, Database, _digest

# A rule's text: from sources where it is kept once, or the row's own (an older database's).
RULE_TEXT = "COALESCE((SELECT text FROM sources WHERE hash = rules.text_hash), rules.text)"
RULE_COLUMNS = f"id, {RULE_TEXT} AS text, kind, name, clauses, created, deleted"

RULE_OPS = ("add", "delete", "unload")  # unload: a stored rule that no longer loads


class RuleRecords(Database):
    """The ``rules``, ``rule_versions`` and ``rule_health`` tables."""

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
            f" AND {_AFTER.format(table='rules')} ORDER BY created, id LIMIT ?",
            (after, after, limit),
        )
        return [_rule(r) for r in rows]

    def rule(self, rule_id: str) -> dict[str, Any] | None:
        rows = self._exec(
            f"SELECT {RULE_COLUMNS} FROM rules WHERE deleted IS NULL AND id = ?", (rule_id,)
        )
        return _rule(rows[0]) if rows else None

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


def _rule(row: sqlite3.Row) -> dict[str, Any]:
    return dict(row) | {"clauses": json.loads(row["clauses"])}
