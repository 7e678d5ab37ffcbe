"""The rule book: the rules users add, kept in the knowledge base and in the store.

:class:`RuleBook` adds and removes them, one change at a time and paced
(every run worker applies each change too), within the rule book's quotas;
the service's own knowledge base checks them: no user's goal is evaluated
in it.

When a rule takes effect: every rule added or removed is sent to every
worker, which applies it before its next call into its knowledge base, so
a live run uses it from its next monitoring decision on (its next look,
at most one physics step of 1/240 s of simulated time later: a rule change
waiting makes the look ask the knowledge base).
The rule set has a version, one more with every rule added or removed;
every decision event of the trace (``precondition_failed``,
``error_detected``, ``recovery_planned``) carries ``rules_in_force``, the
version the worker's knowledge base made it with, and ``GET
/rules/versions/{version}`` lists the rules of that version.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

from reprise.bridge.engines.messages import RuleChange
from reprise.bridge.errors import (
    BusyError,
    ConflictError,
    NotFoundError,
    QuotaError,
    RepriseError,
    StorageError,
)
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.server.gate import Gate
from reprise.server.ids import new_id
from reprise.server.settings import Settings
from reprise.server.store import Store

# A page of GET /rules holds at most this much text (read from the store so many at a time):
# a reader asks for the next page after its last rule.
LISTING_CHARS = 2**20
LISTING_ROWS = 50


class RuleBook:
    """The rules users added: in the knowledge base (origin = the rule's id) and in the store."""

    def __init__(self, kb: KnowledgeBase, store: Store, settings: Settings) -> None:
        self.kb = kb
        self.store = store
        self.settings = settings
        # one rule change at a time (each looks over the whole knowledge base), a few waiting
        self._gate = Gate(
            1,
            settings.max_waiting_rule_changes,
            settings.rule_lock_seconds,
            "a rule change",
            "one at a time, max_waiting_rule_changes, rule_lock_seconds",
        )
        self._version = 0  # read without Prolog, by /health
        self._builtin_rules: list[dict[str, Any]] | None = None
        self.on_change: Callable[[RuleChange], None] | None = None  # tells the workers
        self._next_change = 0.0  # (monotonic) when the workers will have caught up

    @contextlib.contextmanager
    def _change(self) -> Iterator[None]:
        """One rule change at a time, paced: every run worker applies each change too, in
        about the time it took here and between the looks of the run it has (no run is
        charged for it), so the next change waits until they could have: the time this one
        took, once for each worker and once for this process. Changes a stranger made in a
        loop piled up in the workers, and a bystander's run waited 20 minutes behind them.

        Raises:
            BusyError: the wait would be longer than rule_lock_seconds (or the gate's).
        """
        with self._gate.held():
            wait = self._next_change - time.monotonic()
            if wait > self.settings.rule_lock_seconds:
                raise BusyError(
                    f"a rule change: the workers are still applying the changes before it for "
                    f"{wait:.1f} s more (rule_lock_seconds), try again"
                )
            if wait > 0:
                time.sleep(wait)
            started = time.monotonic()
            yield  # a change refused reaches no worker: it sets no pace
            took = time.monotonic() - started
            self._next_change = time.monotonic() + took * self.settings.max_concurrent_runs

    def restore(self) -> list[str]:
        """Load the stored rules back into the knowledge base, oldest first.

        A stored rule that no longer loads (the checks grew stricter, say)
        is taken out of the rule set, as a new version that says why.

        Returns:
            The ids of the stored rules that no longer load.
        """
        version = self.store.rule_version()
        broken = []
        for rule in self.store.rules():
            try:  # checked when it was added: given the time a rule change may take
                self.kb.add_rules(rule["text"], rule["id"], version, budget="apply")
            except RepriseError as e:
                broken.append(rule["id"])
                version += 1
                self.store.delete_rule(rule["id"], version, op="unload", reason=str(e))
        self.kb.set_rule_set_version(version)
        self._version = version
        return broken

    def unload(self) -> None:
        """Take the added rules out of the knowledge base (they stay stored)."""
        with self._gate.held():
            for rule in self.store.rules():
                with contextlib.suppress(RepriseError):
                    self.kb.remove_rules(rule["id"], self.kb.rule_set_version())

    def add(self, text: str) -> dict[str, Any]:
        """Add a rule text as a new version of the rule set.

        Raises:
            RuleError: the text is refused (422); ConflictError: it clashes (409);
            StorageError: it cannot be stored (nothing is left in force).
        """
        rule_id = new_id("rule")
        with self._change():
            held = self.store.rule_chars()
            if held + len(text) > self.settings.max_rule_book_chars:
                raise QuotaError(
                    f"the rules in force hold {held:,} characters of text; {len(text):,} more "
                    f"would pass max_rule_book_chars ({self.settings.max_rule_book_chars:,}): "
                    "remove some first"
                )
            before = self.kb.rule_set_version()
            version = before + 1
            try:
                self.kb.add_rules(text, rule_id, version)  # raises, nothing added...
            except RepriseError:
                # ... but for a limit that strikes as the call ends, the text in: taken out
                with contextlib.suppress(RepriseError):
                    self.kb.remove_rules(rule_id, before, budget="apply")
                raise
            clauses = self._clauses(rule_id)
            over = self._over_quota(clauses)
            if over is not None:
                self.kb.remove_rules(rule_id, before, budget="apply")
                raise QuotaError(over)
            rule = {
                "id": rule_id,
                "text": text,
                "kind": clauses[0]["kind"],
                "name": clauses[0]["name"],
                "clauses": clauses,
                "created": time.time(),
            }
            try:
                self.store.add_rule(rule, version)
            except StorageError:
                self.kb.remove_rules(rule_id, before)
                raise
            self._changed(RuleChange("add", rule_id, version, text))
        return rule | {"origin": "user", "version": version}

    def check(self, text: str) -> str | None:
        """Why :meth:`add` would refuse ``text`` (its checks, the text added and taken out
        again, the rule set's version as it was), or None: nothing changes."""
        with self._gate.held():
            before = self.kb.rule_set_version()
            origin = new_id("check")
            try:
                self.kb.add_rules(text, origin, before + 1)
            except RepriseError as e:
                with contextlib.suppress(RepriseError):
                    self.kb.remove_rules(origin, before, budget="apply")
                return str(e)
            finally:
                self.kb.set_rule_set_version(before)
            self.kb.remove_rules(origin, before, budget="apply")
            return None

    def remove(self, rule_id: str) -> int:
        """Remove an added rule; returns the new version of the rule set.

        Raises:
            NotFoundError, ConflictError (built in, or needed by rules that stay),
            StorageError (nothing is removed).
        """
        with self._change():
            stored = self.store.rule(rule_id)
            if stored is None:
                if any(r["id"] == rule_id for r in self._builtin()):
                    raise ConflictError(
                        f"rule {rule_id} is built in: only added rules can be removed"
                    )
                raise NotFoundError(f"no rule {rule_id}")
            before = self.kb.rule_set_version()
            version = before + 1
            self.kb.remove_rules(rule_id, version)
            try:
                self.store.delete_rule(rule_id, version)
            except StorageError:
                self.kb.add_rules(stored["text"], rule_id, before)
                raise
            self._changed(RuleChange("remove", rule_id, version))
            return version

    def listing(self, limit: int, after: str | None = None) -> list[dict[str, Any]]:
        """Added rules (tried first by recovery), then each built-in clause as a rule: a
        page of ``limit`` of them, after the rule ``after``."""
        builtin = self._builtin()
        at = next((k for k, r in enumerate(builtin) if r["id"] == after), None)
        if at is not None:  # past the added rules
            return builtin[at + 1 : at + 1 + limit]
        health = self.store.rule_health()
        added: list[dict[str, Any]] = []
        chars = 0  # a page of at most LISTING_CHARS of text: a text may be 16 Ki characters
        while len(added) < limit and chars < LISTING_CHARS:
            rows = self.store.rules(min(LISTING_ROWS, limit - len(added)), after)
            for r in rows:
                added.append(
                    {k: r[k] for k in ("id", "kind", "name", "created", "text", "clauses")}
                    | {"origin": "user"}
                    | self._cut_offs(health.get(r["id"]))
                )
                chars += len(r["text"]) + 64 * len(r["clauses"])
                if chars >= LISTING_CHARS:
                    return added
            if len(rows) < LISTING_ROWS:
                break
            after = rows[-1]["id"]
        return added + builtin[: limit - len(added)]

    def _builtin(self) -> list[dict[str, Any]]:
        """Each built-in clause as a rule (they never change: read once)."""
        if self._builtin_rules is None:
            self._builtin_rules = [
                {
                    "id": c["id"],
                    "kind": c["kind"],
                    "name": c["name"],
                    "origin": "builtin",
                    "created": c["time"],
                    "text": c["text"],
                    "clauses": [c_summary(c)],
                }
                for c in self.kb.rules("builtin")
            ]
        return self._builtin_rules

    def _cut_offs(self, health: dict[str, Any] | None) -> dict[str, Any]:
        if health is None:
            return {}
        return {
            "cut_offs": {
                "runs": health["cut_offs"],
                "in_a_row": health["in_a_row"],
                "suspect": health["in_a_row"] >= self.settings.rule_suspect_runs,
                "last_run": health["last_run"],
                "last_reason": health["last_reason"],
            }
        }

    def version(self) -> int:
        return self._version

    def in_force(self) -> list[tuple[str, str]]:
        """The added rules, oldest first, as (id, text)."""
        return [(r["id"], r["text"]) for r in self.store.rules()]

    def _changed(self, change: RuleChange) -> None:
        self._version = change.version
        if self.on_change is not None:
            self.on_change(change)

    def rule_set(self, version: int) -> dict[str, Any]:
        found = self.store.rule_set(version)
        if found is None:
            raise NotFoundError(f"no rule set version {version} (the newest is {self.version()})")
        return found

    def _over_quota(self, clauses: list[dict[str, Any]]) -> str | None:
        """Why adding ``clauses`` would take the rules in force past their quota, or None."""
        held = self.store.rule_clause_count()
        if held + len(clauses) > self.settings.max_rule_book_clauses:
            return (
                f"the rules in force have {held:,} clauses; {len(clauses):,} more would pass "
                f"max_rule_book_clauses ({self.settings.max_rule_book_clauses:,}): every "
                "worker holds them all, and restarts with them"
            )
        sensing = sum(c["kind"] == "sensor_rule" for c in clauses)
        held = self.store.rule_clause_count("sensor_rule") if sensing else 0
        if held + sensing > self.settings.max_rule_book_sensor_rules:
            return (
                f"the rules in force have {held:,} sensor rules added; {sensing:,} more would "
                f"pass max_rule_book_sensor_rules ({self.settings.max_rule_book_sensor_rules:,})"
                ": every look at the sensors of every run goes through those that apply to it "
                "(a rule that names a frame, frame(Name), applies only in runs that declare it)"
            )
        return None

    def _clauses(self, rule_id: str) -> list[dict[str, Any]]:
        return [c_summary(c) for c in self.kb.rules(rule_id)]


def c_summary(clause: dict[str, Any]) -> dict[str, Any]:
    return {"id": clause["id"], "kind": clause["kind"], "name": clause["name"]}
