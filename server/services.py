"""What the HTTP service does, apart from HTTP: rules that persist, runs in the background.

:class:`RuleBook` keeps the rules users add in the knowledge base and in
the store; :class:`RunManager` runs programs in worker threads (each run
its own physics client and its own models in Prolog), records every event
as it happens, and lets request handlers follow a run live.

When a rule takes effect: the knowledge base is shared, so a rule added
while runs are going is used by every run from its next monitoring
decision on, that is from the next call the monitor makes into the
knowledge base (the next sensor reading, at most one control period of
1/30 s of simulated time later). The rule set has a version, one more
with every rule added or removed; every decision event of the trace
(``precondition_failed``, ``error_detected``, ``recovery_planned``)
carries ``rules_in_force``, the version the knowledge base made it with,
and ``GET /rules/versions/{version}`` lists the rules of that version.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
import uuid
from collections.abc import AsyncGenerator, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from bridge.errors import (
    BusyError,
    ConflictError,
    NotFoundError,
    RepriseError,
    StorageError,
)
from bridge.kb import KnowledgeBase
from bridge.language import Program, parse_program
from bridge.monitor import Event, Monitor, parse_faults
from server.settings import Settings
from server.store import Store

FINISHED = ("completed", "halted", "failed", "interrupted")

log = logging.getLogger("reprise")


def new_id(prefix: str) -> str:
    return f"{prefix}-{uuid.uuid4().hex[:12]}"


@contextlib.contextmanager
def _holding(lock: threading.Lock, seconds: float, what: str) -> Iterator[None]:
    """Hold ``lock``, waiting at most ``seconds``; BusyError if it stays taken."""
    if not lock.acquire(timeout=seconds):
        raise BusyError(f"{what}: the service is busy with another one, try again")
    try:
        yield
    finally:
        lock.release()


class RuleBook:
    """The rules users added: in the knowledge base (origin = the rule's id) and in the store."""

    def __init__(self, kb: KnowledgeBase, store: Store, settings: Settings) -> None:
        self.kb = kb
        self.store = store
        self.settings = settings
        self._lock = threading.Lock()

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
            try:
                self.kb.add_rules(rule["text"], rule["id"], version)
            except RepriseError as e:
                broken.append(rule["id"])
                version += 1
                self.store.delete_rule(rule["id"], version, op="unload", reason=str(e))
        self.kb.set_rule_set_version(version)
        return broken

    def unload(self) -> None:
        """Take the added rules out of the knowledge base (they stay stored)."""
        with self._lock:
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
        with _holding(self._lock, self.settings.rule_lock_seconds, "adding a rule"):
            before = self.kb.rule_set_version()
            version = before + 1
            self.kb.add_rules(text, rule_id, version)  # raises, nothing added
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
                self.store.add_rule(rule, version)
            except StorageError:
                self.kb.remove_rules(rule_id, before)
                raise
        return rule | {"origin": "user", "version": version}

    def remove(self, rule_id: str) -> int:
        """Remove an added rule; returns the new version of the rule set.

        Raises:
            NotFoundError, ConflictError (built in, or needed by rules that stay),
            StorageError (nothing is removed).
        """
        with _holding(self._lock, self.settings.rule_lock_seconds, "removing a rule"):
            stored = next((r for r in self.store.rules() if r["id"] == rule_id), None)
            if stored is None:
                if any(c["id"] == rule_id and c["origin"] == "builtin" for c in self.kb.rules()):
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
            return version

    def listing(self) -> list[dict[str, Any]]:
        """Added rules (tried first by recovery), then each built-in clause as a rule."""
        builtin = [
            {
                "id": c["id"],
                "kind": c["kind"],
                "name": c["name"],
                "origin": "builtin",
                "created": c["time"],
                "text": c["text"],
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

    def version(self) -> int:
        return self.kb.rule_set_version()

    def rule_set(self, version: int) -> dict[str, Any]:
        found = self.store.rule_set(version)
        if found is None:
            raise NotFoundError(f"no rule set version {version} (the newest is {self.version()})")
        return found

    def _clauses(self, rule_id: str) -> list[dict[str, Any]]:
        return [c_summary(c) for c in self.kb.rules() if c["origin"] == rule_id]


def c_summary(clause: dict[str, Any]) -> dict[str, Any]:
    return {"id": clause["id"], "kind": clause["kind"], "name": clause["name"]}


@dataclass
class _Active:
    """A run this process is running or about to run."""

    monitor: Monitor
    program: Program
    events: list[Event] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    status: str = "pending"
    done: bool = False
    subscribers: int = 0  # touched only on the event loop
    waiters: set[asyncio.Future[None]] = field(default_factory=set)  # ditto


class RunManager:
    """Runs programs in the background, at most ``max_concurrent_runs`` at once."""

    def __init__(self, kb: KnowledgeBase, store: Store, settings: Settings) -> None:
        self.kb = kb
        self.store = store
        self.settings = settings
        self._active: dict[str, _Active] = {}
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(
            max_workers=settings.max_concurrent_runs, thread_name_prefix="reprise-run"
        )
        self._queries = threading.BoundedSemaphore(settings.max_concurrent_queries)
        self._unsaved: dict[str, dict[str, Any]] = {}  # ends the store could not record
        self._subscribers = 0
        self._loop: asyncio.AbstractEventLoop | None = None

    def attach(self, loop: asyncio.AbstractEventLoop) -> None:
        """The event loop live followers wait on (set when the app starts)."""
        self._loop = loop

    # -- starting and stopping ------------------------------------------

    def submit(
        self, program: Program, program_id: str | None, faults: list[str], seed: int, mode: str
    ) -> dict[str, Any]:
        """Queue a run.

        Raises:
            FaultSpecError for bad faults, BusyError when the queue is full,
            StorageError when it cannot be stored (then nothing is queued).
        """
        parse_faults(faults, program)  # bad specs are refused before anything is stored
        with self._lock:
            waiting = max(0, len(self._active) - self.settings.max_concurrent_runs)
            if waiting >= self.settings.max_pending_runs:
                raise BusyError(
                    f"{waiting} runs are already waiting (max_pending_runs): "
                    "try again when some finish"
                )
            rid = new_id("run")
            monitor = Monitor(self.kb, program, faults, seed, mode, rid)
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
            active = _Active(monitor, program)
            monitor.on_event = lambda event: self._on_event(rid, event)
            self._active[rid] = active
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
        """Stop every run safely and wait for the workers (each ends within a control
        period and one knowledge-base call)."""
        for active in list(self._active.values()):
            active.monitor.cancel_reason = "the server is stopping"
            active.monitor.cancel.set()
        self._pool.shutdown(wait=True, cancel_futures=False)

    def _work(self, rid: str) -> None:
        active = self._active[rid]
        try:
            if active.monitor.cancel.is_set():
                reason = f"{active.monitor.cancel_reason} before it started"
                self._finish(rid, "halted", reason, None, None)
                return
            self._set_status(rid, "running")
            result = active.monitor.run()
        except Exception as e:  # the run fails; the service stays up
            self._finish(rid, "failed", f"{type(e).__name__}: {e}", None, None)
            return
        self._finish(rid, result.status, result.reason, result.final_models, result.final_world)

    # -- what happens during a run --------------------------------------

    def _on_event(self, rid: str, event: Event) -> None:
        self.store.add_event(rid, event)  # persisted before anyone can see it
        active = self._active[rid]
        with active.lock:
            active.events.append(event)
        self._wake(active)
        if event["type"] == "recovery_planned":
            self._set_status(rid, "recovering")
        elif event["type"] == "resumed":
            self._set_status(rid, "running")

    def _set_status(self, rid: str, status: str) -> None:
        self.store.set_status(rid, status)
        self._active[rid].status = status

    def _finish(
        self,
        rid: str,
        status: str,
        reason: str | None,
        models: dict[str, Any] | None,
        world: dict[str, Any] | None,
    ) -> None:
        """The run has ended: recorded, or kept here when the store cannot take it (a
        run never stays ``running`` in the listing after it ended)."""
        try:
            self.store.finish_run(rid, status, reason, models, world)
        except StorageError as e:
            log.error("run %s ended %s but the store cannot record it: %s", rid, status, e)
            self._unsaved[rid] = {
                "status": status,
                "reason": f"{reason} (not stored: {e})" if reason else f"not stored: {e}",
                "final_models": models,
                "final_world": world,
                "finished": time.time(),
            }
        active = self._active[rid]
        with active.lock:
            active.status = status
            active.done = True
        self._wake(active)
        with self._lock:
            del self._active[rid]

    def _wake(self, active: _Active) -> None:
        """Tell the followers of a run, on the event loop, that something happened."""
        loop = self._loop
        if loop is None:
            return

        def resolve() -> None:
            for waiter in list(active.waiters):
                if not waiter.done():
                    waiter.set_result(None)

        with contextlib.suppress(RuntimeError):  # the loop has closed: nobody follows
            loop.call_soon_threadsafe(resolve)

    # -- reading runs ---------------------------------------------------

    def run(self, rid: str) -> dict[str, Any]:
        run = self.store.run(rid)
        if run is None:
            raise NotFoundError(f"no run {rid}")
        return run | self._unsaved.get(rid, {})

    def runs(self) -> list[dict[str, Any]]:
        return [r | self._unsaved.get(r["id"], {}) for r in self.store.runs()]

    def active_count(self) -> int:
        return len(self._active)

    async def follow(self, rid: str, after: int) -> AsyncGenerator[list[Event], None]:
        """The run's events after seq ``after``, as they happen: each item a batch of
        events, or an empty batch when nothing happened for ``keepalive_seconds``.

        Costs no thread while it waits. Raises BusyError when the run, or the
        service, has as many followers as it takes.
        """
        self.run(rid)  # 404 before anything else
        active = self._active.get(rid)
        if active is None:  # ended: what the store has
            events = self.store.events(rid, after)
            if events:
                yield events
            return
        if active.subscribers >= self.settings.max_subscribers_per_run:
            raise BusyError(
                f"run {rid} already has {active.subscribers} live followers "
                "(max_subscribers_per_run)"
            )
        if self._subscribers >= self.settings.max_subscribers:
            raise BusyError(
                f"{self._subscribers} live followers already (max_subscribers): try again later"
            )
        loop = asyncio.get_running_loop()
        active.subscribers += 1
        self._subscribers += 1
        try:
            seq = after
            while True:
                batch, done = self._since(active, seq)
                if batch:
                    seq = int(batch[-1]["seq"])
                    yield batch
                    continue
                if done:
                    return
                waiter: asyncio.Future[None] = loop.create_future()
                active.waiters.add(waiter)
                try:
                    if not self._pending(active, seq):  # nothing slipped in meanwhile
                        try:
                            await asyncio.wait_for(waiter, self.settings.keepalive_seconds)
                        except TimeoutError:
                            yield []
                finally:
                    active.waiters.discard(waiter)
        finally:
            active.subscribers -= 1
            self._subscribers -= 1

    @staticmethod
    def _since(active: _Active, seq: int) -> tuple[list[Event], bool]:
        with active.lock:
            return active.events[seq:], active.done

    @staticmethod
    def _pending(active: _Active, seq: int) -> bool:
        with active.lock:
            return len(active.events) > seq or active.done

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
        """A read-only query of the run's models (live, or the ones it ended with), at
        most ``max_concurrent_queries`` at once (BusyError beyond)."""
        if not self._queries.acquire(blocking=False):
            raise BusyError(
                f"{self.settings.max_concurrent_queries} queries are running "
                "(max_concurrent_queries): try again"
            )
        try:
            return self._query(rid, goal, max_answers)
        finally:
            self._queries.release()

    def _query(self, rid: str, goal: str, max_answers: int) -> dict[str, Any]:
        run = self.run(rid)
        active = self._active.get(rid)
        if active is not None and active.status != "pending":
            return self.kb.query(rid, goal, max_answers)
        models = self.models(rid)
        program = parse_program(run["source"], self.kb, check_cell=False)  # it ran
        scratch = new_id("query")
        try:
            self.kb.load_models(scratch, program.kb_declarations(), models)
            return self.kb.query(scratch, goal, max_answers)
        finally:
            self.kb.end_run(scratch)
