"""What the HTTP service does, apart from HTTP: rules that persist, runs in the background.

:class:`RuleBook` keeps the rules users add in the knowledge base and in
the store; :class:`RunManager` runs programs in worker threads (each run
its own physics client and its own models in Prolog), records every event
as it happens, and lets request handlers follow a run live.

When a rule takes effect: the knowledge base is shared, so a rule added
while runs are going is used by every run from its next monitoring
decision on, that is from the next call the monitor makes into the
knowledge base (the next sensor reading, at most one control period of
1/30 s of simulated time later). Every decision event of the trace
(``precondition_failed``, ``error_detected``, ``recovery_planned``) lists
``rules_in_force``, the ids of the added rules the knowledge base held
when the decision was made.
"""

from __future__ import annotations

import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from bridge.errors import BusyError, ConflictError, NotFoundError, RepriseError
from bridge.kb import KnowledgeBase
from bridge.language import Program, parse_program
from bridge.monitor import Event, Monitor, parse_faults
from server.settings import Settings
from server.store import Store

DECISIONS = ("precondition_failed", "error_detected", "recovery_planned")
FINISHED = ("completed", "halted", "failed", "interrupted")


def new_id(prefix: str) -> str:
    return f"{prefix}-{uuid.uuid4().hex[:12]}"


class RuleBook:
    """The rules users added: in the knowledge base (origin = the rule's id) and in the store."""

    def __init__(self, kb: KnowledgeBase, store: Store) -> None:
        self.kb = kb
        self.store = store
        self._lock = threading.Lock()

    def restore(self) -> list[str]:
        """Load the stored rules back into the knowledge base, oldest first.

        Returns:
            The ids of stored rules that no longer load (they are kept, and reported).
        """
        broken = []
        for rule in self.store.rules():
            try:
                self.kb.add_rules(rule["text"], rule["id"])
            except RepriseError:
                broken.append(rule["id"])
        return broken

    def unload(self) -> None:
        """Take the added rules out of the knowledge base (they stay stored)."""
        with self._lock:
            for rule in self.store.rules():
                self._remove_clauses(rule["id"])

    def add(self, text: str) -> dict[str, Any]:
        rule_id = new_id("rule")
        with self._lock:
            self.kb.add_rules(text, rule_id)  # raises RuleError, nothing added
            clauses = self._clauses(rule_id)
            rule = {
                "id": rule_id,
                "text": text,
                "kind": clauses[0]["kind"],
                "name": clauses[0]["name"],
                "clauses": clauses,
                "created": time.time(),
            }
            try:
                self.store.add_rule(rule)
            except Exception:
                self._remove_clauses(rule_id)
                raise
        return rule | {"origin": "user"}

    def remove(self, rule_id: str) -> None:
        with self._lock:
            if not any(r["id"] == rule_id for r in self.store.rules()):
                if any(c["id"] == rule_id and c["origin"] == "builtin" for c in self.kb.rules()):
                    raise ConflictError(
                        f"rule {rule_id} is built in: only added rules can be removed"
                    )
                raise NotFoundError(f"no rule {rule_id}")
            self._remove_clauses(rule_id)
            self.store.delete_rule(rule_id)

    def listing(self) -> list[dict[str, Any]]:
        """Added rules (tried first by recovery), then each built-in clause as a rule."""
        builtin = [
            {
                "id": c["id"],
                "kind": c["kind"],
                "name": c["name"],
                "origin": "builtin",
                "created": c["time"],
                "text": None,
                "clauses": [c_summary(c)],
            }
            for c in self.kb.rules()
            if c["origin"] == "builtin"
        ]
        added = [
            {k: r[k] for k in ("id", "kind", "name", "created", "text", "clauses")}
            | {"origin": "user"}
            for r in self.store.rules()
        ]
        return added + builtin

    def in_force(self) -> list[str]:
        """The ids of the added rules the knowledge base holds now."""
        return sorted({c["origin"] for c in self.kb.rules() if c["origin"] != "builtin"})

    def _clauses(self, rule_id: str) -> list[dict[str, Any]]:
        return [c_summary(c) for c in self.kb.rules() if c["origin"] == rule_id]

    def _remove_clauses(self, rule_id: str) -> None:
        for clause in self._clauses(rule_id):
            self.kb.remove_rules(clause["id"])


def c_summary(clause: dict[str, Any]) -> dict[str, Any]:
    return {"id": clause["id"], "kind": clause["kind"], "name": clause["name"]}


@dataclass
class _Active:
    """A run this process is running or about to run."""

    monitor: Monitor
    program: Program
    events: list[Event] = field(default_factory=list)
    changed: threading.Condition = field(default_factory=threading.Condition)
    status: str = "pending"
    done: bool = False


class RunManager:
    """Runs programs in the background, at most ``max_concurrent_runs`` at once."""

    def __init__(
        self, kb: KnowledgeBase, store: Store, rules: RuleBook, settings: Settings
    ) -> None:
        self.kb = kb
        self.store = store
        self.rules = rules
        self.settings = settings
        self._active: dict[str, _Active] = {}
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(
            max_workers=settings.max_concurrent_runs, thread_name_prefix="reprise-run"
        )

    # -- starting and stopping ------------------------------------------

    def submit(
        self, program: Program, program_id: str | None, faults: list[str], seed: int, mode: str
    ) -> dict[str, Any]:
        """Queue a run; raises FaultSpecError for bad faults, BusyError when the queue is full."""
        parse_faults(faults, program)  # bad specs are refused before anything is stored
        with self._lock:
            waiting = max(0, len(self._active) - self.settings.max_concurrent_runs)
            if waiting >= self.settings.max_pending_runs:
                raise BusyError(
                    f"{waiting} runs are already waiting (max_pending_runs): "
                    "try again when some finish"
                )
            rid = new_id("run")
            active = _Active(Monitor(self.kb, program, faults, seed, mode, rid), program)
            active.monitor.on_event = lambda event: self._on_event(rid, event)
            self._active[rid] = active
        self.store.add_run(
            {
                "id": rid,
                "program_id": program_id,
                "source": program.source,
                "faults": faults,
                "seed": seed,
                "monitor": mode,
            }
        )
        self._pool.submit(self._work, rid)
        return self.run(rid)

    def cancel(self, rid: str) -> dict[str, Any]:
        run = self.run(rid)
        active = self._active.get(rid)
        if active is None or active.done:
            raise ConflictError(f"run {rid} has already ended ({run['status']})")
        active.monitor.cancel.set()
        return run

    def shutdown(self) -> None:
        """Stop every run safely and wait for the workers."""
        for active in list(self._active.values()):
            active.monitor.cancel_reason = "the server is stopping"
            active.monitor.cancel.set()
        self._pool.shutdown(wait=True, cancel_futures=False)

    def _work(self, rid: str) -> None:
        active = self._active[rid]
        if active.monitor.cancel.is_set():
            reason = f"{active.monitor.cancel_reason} before it started"
            self._finish(rid, "halted", reason, None, None)
            return
        self._set_status(rid, "running")
        try:
            result = active.monitor.run()
        except Exception as e:  # the run fails; the service stays up
            self._finish(rid, "failed", f"{type(e).__name__}: {e}", None, None)
            return
        self._finish(rid, result.status, result.reason, result.final_models, result.final_world)

    # -- what happens during a run --------------------------------------

    def _on_event(self, rid: str, event: Event) -> None:
        if event["type"] in DECISIONS:
            event["rules_in_force"] = self.rules.in_force()
        self.store.add_event(rid, event)
        active = self._active[rid]
        with active.changed:
            active.events.append(event)
            active.changed.notify_all()
        if event["type"] == "recovery_planned":
            self._set_status(rid, "recovering")
        elif event["type"] == "resumed":
            self._set_status(rid, "running")

    def _set_status(self, rid: str, status: str) -> None:
        self._active[rid].status = status
        self.store.set_status(rid, status)

    def _finish(
        self,
        rid: str,
        status: str,
        reason: str | None,
        models: dict[str, Any] | None,
        world: dict[str, Any] | None,
    ) -> None:
        self.store.finish_run(rid, status, reason, models, world)
        active = self._active[rid]
        with active.changed:
            active.status = status
            active.done = True
            active.changed.notify_all()
        with self._lock:
            del self._active[rid]

    # -- reading runs ---------------------------------------------------

    def run(self, rid: str) -> dict[str, Any]:
        run = self.store.run(rid)
        if run is None:
            raise NotFoundError(f"no run {rid}")
        return run

    def runs(self) -> list[dict[str, Any]]:
        return self.store.runs()

    def active_count(self) -> int:
        return len(self._active)

    def wait_events(self, rid: str, after: int, timeout: float) -> tuple[list[Event], bool]:
        """Events after seq ``after`` (waiting up to ``timeout`` s), and whether the run ended."""
        active = self._active.get(rid)
        if active is None:
            self.run(rid)  # 404 for an unknown run
            return self.store.events(rid, after), True
        with active.changed:
            active.changed.wait_for(lambda: len(active.events) > after or active.done, timeout)
            return active.events[after:], active.done

    def models(self, rid: str) -> dict[str, list[str]]:
        """The three models: live while the run goes, as they ended afterwards."""
        run = self.run(rid)
        active = self._active.get(rid)
        if active is not None:
            if active.status == "pending":
                raise ConflictError(f"run {rid} has not started: it has no models yet")
            return self.kb.models(rid)
        if run["final_models"] is None:
            raise ConflictError(f"run {rid} ended ({run['status']}) without models")
        models: dict[str, list[str]] = run["final_models"]
        return models

    def query(self, rid: str, goal: str, max_answers: int) -> dict[str, Any]:
        """A read-only query of the run's models (live, or the ones it ended with)."""
        run = self.run(rid)
        active = self._active.get(rid)
        if active is not None and active.status != "pending":
            return self.kb.query(rid, goal, max_answers)
        models = self.models(rid)
        program = parse_program(run["source"], self.kb)
        scratch = new_id("query")
        try:
            self.kb.load_models(scratch, program.kb_declarations(), models)
            return self.kb.query(scratch, goal, max_answers)
        finally:
            self.kb.end_run(scratch)
