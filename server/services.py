"""What the HTTP service does, apart from HTTP: rules that persist, runs in the background.

:class:`RuleBook` keeps the rules users add in the knowledge base and in
the store; :class:`RunManager` has programs run by worker processes
(``bridge/executor.py``: each worker its own SWI-Prolog and PyBullet),
records every event as it arrives, keeps each live run's latest models,
and lets request handlers follow a run live. The service's own knowledge
base only checks programs and rules: no run and no user's goal is
evaluated in it.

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

import asyncio
import contextlib
import json
import logging
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import AsyncGenerator, Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from reprise.bridge.engines.executor import Executor, Limits
from reprise.bridge.engines.messages import Picture, QueryJob, RuleChange, RunJob
from reprise.bridge.errors import (
    BusyError,
    ConflictError,
    NotFoundError,
    QuotaError,
    RepriseError,
    StorageError,
)
from reprise.bridge.knowledge import cell_check
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import Program, parse_program
from reprise.bridge.runtime.events import Event, rule_outcome
from reprise.bridge.runtime.monitor import parse_faults
from reprise.server.settings import Settings
from reprise.server.store import Store

FINISHED = ("completed", "halted", "failed", "interrupted")
SentEvent = tuple[int, str, str]  # an event as a follower is sent it: seq, type, JSON
# A page of GET /rules holds at most this much text (read from the store so many at a time):
# a reader asks for the next page after its last rule.
LISTING_CHARS = 2**20
LISTING_ROWS = 50
REMEMBERED_MODELS = 64  # ended runs whose models are kept in memory, the latest read
FOLLOW_PAGE = 16  # events of an ended run read from the store at once (64 KiB each at most)
WATCH_SECONDS = 2.0  # a look at a live run's scene keeps live pictures coming this long

log = logging.getLogger("reprise")


def new_id(prefix: str) -> str:
    return f"{prefix}-{uuid.uuid4().hex[:12]}"


class Gate:
    """At most ``at_once`` holders, and at most ``waiting`` more who wait, each at most
    ``seconds``: the rest are refused at once. Work a request must wait for (a program
    checked, a rule added) holds a thread while it waits; so do the waiters, and the
    thread pool is everyone's."""

    def __init__(self, at_once: int, waiting: int, seconds: float, what: str, limits: str) -> None:
        self._slots = threading.BoundedSemaphore(at_once)
        self._lock = threading.Lock()
        self._waiting = 0
        self.limit = waiting
        self.seconds = seconds
        self.what = what
        self.limits = limits  # the settings, named in a refusal

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Hold a place.

        Raises:
            BusyError: as many wait already, or none came free in time.
        """
        if not self._slots.acquire(blocking=False):
            with self._lock:
                if self._waiting >= self.limit:
                    raise BusyError(
                        f"{self.what}: the service is busy with {self.limit} more waiting "
                        f"({self.limits}), try again"
                    )
                self._waiting += 1
            try:
                came = self._slots.acquire(timeout=self.seconds)
            finally:
                with self._lock:
                    self._waiting -= 1
            if not came:
                raise BusyError(
                    f"{self.what}: waited {self.seconds:g} s for those under way ({self.limits}), "
                    "try again"
                )
        try:
            yield
        finally:
            self._slots.release()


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


@dataclass
class _Active:
    """A run that has not ended: what the service knows of it while a worker runs it."""

    program: Program
    events: list[Event] = field(default_factory=list)
    texts: list[SentEvent] = field(default_factory=list)  # the same, as they are sent
    lock: threading.Lock = field(default_factory=threading.Lock)
    status: str = "pending"
    worker: str | None = None
    models: dict[str, list[str]] | None = None  # the latest the worker sent
    models_json: bytes | None = None  # the same, as GET /runs/{id}/models answers it
    failure: str | None = None  # why the service ends the run failed (its store broke)
    pictured: set[int] = field(default_factory=set)  # events with a picture of the scene
    live_picture: bytes | None = None  # the latest while someone watches
    watched_until: float = 0.0  # when the worker stops taking live pictures
    done: bool = False
    subscribers: int = 0  # touched only on the event loop
    waiters: set[asyncio.Future[None]] = field(default_factory=set)  # ditto


class RunManager:
    """Has programs run by worker processes, at most ``max_concurrent_runs`` at once.

    It is the executor's listener: the executor's threads call
    :meth:`started`, :meth:`event`, :meth:`models_changed` and
    :meth:`finished`, in order for each run.
    """

    def __init__(
        self, kb: KnowledgeBase, store: Store, settings: Settings, rules: RuleBook
    ) -> None:
        self.kb = kb
        self.store = store
        self.settings = settings
        self._active: dict[str, _Active] = {}
        self._lock = threading.Lock()
        self._queries = threading.BoundedSemaphore(settings.max_concurrent_queries)
        self._unsaved: dict[str, dict[str, Any]] = {}  # ends the store could not record
        self._ended_models: OrderedDict[str, bytes] = OrderedDict()
        self._subscribers = 0
        self._replays = 0  # streams of ended runs (touched only on the event loop)
        self._loop: asyncio.AbstractEventLoop | None = None
        self.executor = Executor(
            settings.executor,
            settings.max_concurrent_runs,
            settings.max_concurrent_queries,
            rules.in_force(),
            rules.version(),
            listener=self,
            limits=Limits(
                silence_seconds=settings.worker_silence_seconds,
                cancel_grace_seconds=settings.cancel_grace_seconds,
                query_seconds=settings.query_worker_seconds,
            ),
            address=settings.ray_address,
        )
        rules.on_change = self.executor.rule_changed
        self._checks = Gate(
            settings.max_concurrent_checks,
            settings.max_waiting_checks,
            settings.rule_lock_seconds,
            "checking a program",
            "max_concurrent_checks, max_waiting_checks, rule_lock_seconds",
        )

    def parse(self, source: str, check_cell: bool = True) -> Program:
        """A program checked (bridge.language.parse_program), and against the cell
        (bridge.cell_check) unless ``check_cell`` is False (it ran: it is read again), a few
        at a time: each takes a core for as long as its text and the knowledge make it take.

        Raises:
            ProgramError; BusyError when as many are being checked and waiting already.
        """
        with self._checks.held():
            program = parse_program(source, self.kb)
            if check_cell:
                cell_check.check_cell(program, self.kb)
            return program

    def attach(self, loop: asyncio.AbstractEventLoop) -> None:
        """The event loop live followers wait on (set when the app starts)."""
        self._loop = loop

    # -- starting and stopping ------------------------------------------

    def submit(
        self,
        program: Program,
        program_id: str | None,
        faults: list[str],
        seed: int,
        mode: str,
        pace: float | None = None,
    ) -> dict[str, Any]:
        """Queue a run.

        Raises:
            FaultSpecError for bad faults, BusyError when the queue is full,
            StorageError when it cannot be stored (then nothing is queued).
        """
        parse_faults(faults, program, self.kb)  # bad specs: refused before anything is stored
        with self._lock:
            waiting = max(0, len(self._active) - self.settings.max_concurrent_runs)
            if waiting >= self.settings.max_pending_runs:
                raise BusyError(
                    f"{waiting} runs are already waiting (max_pending_runs): "
                    "try again when some finish"
                )
            rid = new_id("run")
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
            self._active[rid] = _Active(program)
        self.executor.submit(
            RunJob(
                rid,
                program.source,
                tuple(faults),
                seed,
                mode,
                pace=pace,
                paced_seconds=self.settings.max_paced_seconds,
            )
        )
        return self.run(rid)

    def cancel(self, rid: str) -> dict[str, Any]:
        run = self.run(rid)
        active = self._active.get(rid)
        if active is None or active.done:
            raise ConflictError(f"run {rid} has already ended ({run['status']})")
        reason = "cancelled by the user"
        self.executor.cancel(rid, reason)
        if active.status == "pending":  # no worker has it: it ends now
            self._finish(rid, "halted", f"{reason} before it started", None, None)
        return self.run(rid)

    def shutdown(self) -> None:
        """Stop every run safely and end the workers (each run ends within a control
        period, or its worker is ended)."""
        self.executor.shutdown()
        for rid in list(self._active):  # runs no worker took
            self._finish(rid, "halted", "the server stopped before it started", None, None)

    # -- what the executor tells ------------------------------------------

    def started(self, run_id: str, worker: str) -> None:
        active = self._active.get(run_id)
        if active is None or active.done:
            return
        active.worker = worker
        self._set_status(run_id, "running")

    def event(self, run_id: str, event: Event) -> None:
        active = self._active.get(run_id)
        if active is None or active.done or active.failure is not None:
            return
        if event["seq"] in active.pictured:  # its picture came first
            at = f"/runs/{run_id}"
            event = event | {
                "picture": f"{at}/pictures/{event['seq']}.png",
                "moment": f"{at}/moments/{event['seq']}",
            }
        text = json.dumps(event)  # once: what is stored is what followers are sent
        try:
            self.store.add_event(run_id, event, text)  # persisted before anyone can see it
        except StorageError as e:
            active.failure = f"the store cannot record its events: {e}"
            self.executor.cancel(run_id, active.failure)
            return
        with active.lock:
            active.events.append(event)
            active.texts.append((int(event["seq"]), str(event["type"]), text))
        self._wake(active)
        if event["type"] == "recovery_planned":
            self._set_status(run_id, "recovering")
        elif event["type"] == "resumed":
            self._set_status(run_id, "running")

    def models_changed(self, run_id: str, models: dict[str, list[str]]) -> None:
        active = self._active.get(run_id)
        if active is not None:
            before = active.models or {"initial": [], "expected": [], "current": []}
            active.models = before | models  # a new dict: readers see one or the other
            active.models_json = None

    def picture(self, run_id: str, picture: Picture) -> None:
        active = self._active.get(run_id)
        if active is None or active.done:
            return
        if picture.seq is None:
            active.live_picture = picture.png
            return
        assert picture.models is not None and picture.differences is not None
        with contextlib.suppress(StorageError):  # the event that follows says so
            self.store.add_picture(
                run_id, picture.seq, picture.t, picture.png, picture.models, picture.differences
            )
            active.pictured.add(picture.seq)

    def finished(
        self,
        run_id: str,
        status: str,
        reason: str | None,
        final_models: dict[str, list[str]] | None,
        final_world: dict[str, Any] | None,
        *,
        costs: dict[str, Any] | None = None,
    ) -> None:
        active = self._active.get(run_id)
        if active is None or active.done:
            return
        if active.failure is not None:
            status, reason = "failed", active.failure
        self._finish(run_id, status, reason, final_models or active.models, final_world, costs)

    def _set_status(self, rid: str, status: str) -> None:
        active = self._active.get(rid)
        if active is None:
            return
        with active.lock:  # never after its end is written (_finish marks it done first)
            if active.done:
                return
            with contextlib.suppress(StorageError):  # the next event or the end says so
                self.store.set_status(rid, status)
            active.status = status

    def _finish(
        self,
        rid: str,
        status: str,
        reason: str | None,
        models: dict[str, list[str]] | None,
        world: dict[str, Any] | None,
        costs: dict[str, Any] | None = None,
    ) -> None:
        """The run has ended: recorded, or kept here when the store cannot take it (a
        run never stays ``running`` in the listing after it ended)."""
        active = self._active[rid]
        with active.lock:
            if active.done:
                return
            active.done = True
            active.status = status
            events = list(active.events)
        silent = self.kb.verdict(status, world).silent_failure  # judged once, as it ends
        try:
            self.store.finish_run(rid, status, reason, models, world, silent, costs)
            self.store.rule_outcomes(rid, *rule_outcome(events, costs))
        except StorageError as e:
            log.error("run %s ended %s but the store cannot record it: %s", rid, status, e)
            self._unsaved[rid] = {
                "status": status,
                "reason": f"{reason} (not stored: {e})" if reason else f"not stored: {e}",
                "final_models": models,
                "final_world": world,
                "silent_failure": silent,
                "finished": time.time(),
            }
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
        active = self._active.get(rid)
        worker = {"worker": active.worker} if active is not None and active.worker else {}
        return run | worker | self._unsaved.get(rid, {})

    def runs(self, limit: int, before: str | None = None) -> list[dict[str, Any]]:
        return [r | self._unsaved.get(r["id"], {}) for r in self.store.runs(limit, before)]

    def active_count(self) -> int:
        return len(self._active)

    async def follow(self, rid: str, after: int) -> AsyncGenerator[list[SentEvent], None]:
        """The run's events after seq ``after``, as they happen: each item a batch of
        events (seq, type, JSON), or an empty batch when nothing happened for
        ``keepalive_seconds``. An ended run's, a page at a time from the store.

        Costs no thread while it waits. Raises BusyError when the run, or the
        service, has as many followers as it takes.
        """
        self.run(rid)  # 404 before anything else
        active = self._active.get(rid)
        if active is None:
            async for page in self._replay(rid, after):
                yield page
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
                    seq = batch[-1][0]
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

    async def _replay(self, rid: str, after: int) -> AsyncGenerator[list[SentEvent], None]:
        """An ended run's events, a page at a time from the store (read in a thread): at
        most max_replays at once, each holding one page (a reader that does not read holds
        up its own stream only)."""
        if self._replays >= self.settings.max_replays:
            raise BusyError(
                f"{self._replays} streams of ended runs already (max_replays): read "
                "GET /runs/{id}/trace, or try again later"
            )
        self._replays += 1
        try:
            while True:
                page = await asyncio.to_thread(self.store.event_rows, rid, after, FOLLOW_PAGE)
                if page:
                    yield page
                if len(page) < FOLLOW_PAGE:
                    return
                after = page[-1][0]
        finally:
            self._replays -= 1

    @staticmethod
    def _since(active: _Active, seq: int) -> tuple[list[SentEvent], bool]:
        with active.lock:
            return active.texts[seq:], active.done

    @staticmethod
    def _pending(active: _Active, seq: int) -> bool:
        with active.lock:
            return len(active.events) > seq or active.done

    def scene(self, rid: str) -> bytes:
        """The scene of a run: while it goes, the latest live picture (asking its worker
        for more, for WATCH_SECONDS: nothing is rendered for a run nobody watches),
        or the latest key moment's until one comes; after it, the last key moment's.

        Raises:
            NotFoundError: no such run, or no picture of it yet.
        """
        self.run(rid)
        active = self._active.get(rid)
        if active is not None and not active.done:
            now = time.monotonic()
            started = active.worker is not None  # before that, there is nobody to ask
            lapsing = active.watched_until - now < WATCH_SECONDS / 2  # ask again before then
            if started and lapsing:
                active.watched_until = now + WATCH_SECONDS
                self.executor.watch(rid, WATCH_SECONDS)
            if active.live_picture is not None:
                return active.live_picture
        found = self.store.last_picture(rid)
        if found is None:
            raise NotFoundError(f"run {rid} has no picture yet")
        return found

    def models(self, rid: str) -> dict[str, list[str]]:
        """The three models: the latest a run's worker sent while it goes, the ones
        it ended with afterwards."""
        active = self._active.get(rid)
        if active is not None:
            if active.models is None:
                raise ConflictError(f"run {rid} has not started: it has no models yet")
            return active.models
        run = self.run(rid)
        if run["final_models"] is None:
            raise ConflictError(f"run {rid} ended ({run['status']}) without models")
        models: dict[str, list[str]] = run["final_models"]
        return models

    def models_json(self, rid: str) -> bytes:
        """:meth:`models` as JSON, from memory (no thread, no Prolog) but for the
        first read of an ended run's models, which are then remembered."""
        active = self._active.get(rid)
        if active is not None:
            encoded = active.models_json
            if encoded is None:
                encoded = active.models_json = json.dumps(self.models(rid)).encode()
            return encoded
        with self._lock:
            encoded = self._ended_models.get(rid)
            if encoded is not None:
                self._ended_models.move_to_end(rid)
                return encoded
        encoded = json.dumps(self.models(rid)).encode()
        with self._lock:
            self._ended_models[rid] = encoded
            while len(self._ended_models) > REMEMBERED_MODELS:
                self._ended_models.popitem(last=False)
        return encoded

    def query(self, rid: str, goal: str, max_answers: int) -> dict[str, Any]:
        """A read-only query of the run's models (the latest, or the ones it ended
        with), answered in a query worker; at most ``max_concurrent_queries`` at once
        (BusyError beyond)."""
        models = self.models(rid)
        active = self._active.get(rid)
        if active is not None:
            program = active.program
        else:
            program = self.parse(self.run(rid)["source"], check_cell=False)  # it ran
        if not self._queries.acquire(blocking=False):
            raise BusyError(
                f"{self.settings.max_concurrent_queries} queries are running "
                "(max_concurrent_queries): try again"
            )
        try:
            job = QueryJob(new_id("q"), program.kb_declarations(), models, goal, max_answers)
            return self.executor.query(job)
        finally:
            self._queries.release()
