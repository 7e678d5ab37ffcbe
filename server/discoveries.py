"""Discoveries over HTTP: ``reprise discover`` as a background job of the service.

A discovery tries candidate rules in force, one at a time, in the runs it makes: so it
has an executor of its own (``discovery_workers`` worker processes, with the rules in
force as it starts), and the users' runs never meet a candidate. Its progress is what
it says as it goes; its report (``bridge/campaigns/discover.py``) is stored when it ends.
A proposed rule is accepted with POST /discoveries/{id}/accept, which adds it as POST
/rules would (every check, a new rule set version).
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from reprise.bridge.campaigns import discover as discovery
from reprise.bridge.campaigns import draws
from reprise.bridge.campaigns import trials as campaign
from reprise.bridge.errors import (
    BusyError,
    CampaignError,
    ConflictError,
    NotFoundError,
    RepriseError,
)
from reprise.server.ids import new_id
from reprise.server.rulebook import RuleBook
from reprise.server.runs import RunManager
from reprise.server.settings import Settings
from reprise.sim.robot import DEFAULT_ROBOT

log = logging.getLogger("reprise")
SAID_KEPT = 40  # lines of progress kept for GET


@dataclass
class _Going:
    stop: threading.Event = field(default_factory=threading.Event)
    said: deque[str] = field(default_factory=lambda: deque(maxlen=SAID_KEPT))
    cancelled: str | None = None
    thread: threading.Thread | None = None


class DiscoveryManager:
    """Starts discoveries, keeps their reports, accepts their rules."""

    def __init__(self, runs: RunManager, rules: RuleBook, settings: Settings) -> None:
        self.runs = runs
        self.kb = runs.kb
        self.store = runs.store
        self.rules = rules
        self.settings = settings
        self._going: dict[str, _Going] = {}
        self._lock = threading.Lock()

    def interrupt_unfinished(self) -> list[str]:
        return self.store.interrupt_discoveries()

    def submit(self, request: dict[str, Any]) -> dict[str, Any]:
        """Check a discovery and start it in the background.

        With ``run_id`` (a halted run) and no ``faults``, the run's fault types are the
        faults, and its program the program.

        Raises:
            NotFoundError (no such program or run), FaultSpecError or CampaignError (a bad
            discovery: 422), BusyError (another is under way: 429).
        """
        request = dict(request)
        if request.get("run_id"):
            run = self.store.run(request["run_id"])
            if run is None:
                raise NotFoundError(f"no run {request['run_id']}")
            request["robot"] = request.get("robot") or run["robot"]
            if not request.get("program_id"):
                if run["program_id"] is None:
                    raise CampaignError(
                        f"run {request['run_id']} ran a text, not a stored program: post the "
                        "program and give its program_id"
                    )
                request["program_id"] = run["program_id"]
            if not request["faults"]:
                request["faults"] = sorted(
                    {f.partition("@")[0].partition(":")[0] for f in run["faults"]}
                )
        if not request.get("program_id"):
            raise CampaignError("program_id: a program posted before (or run_id: a run of one)")
        if not request["faults"]:
            raise CampaignError("faults: the fault types to find rules for (one at least)")
        stored = self.store.program(request["program_id"])
        if stored is None:
            raise NotFoundError(f"no program {request['program_id']}")
        request["robot"] = request.get("robot") or DEFAULT_ROBOT
        program = self.runs.parse(str(stored["source"]), request["robot"])
        choices = draws.parse_fault_choices(request["faults"])
        for key, most in (
            ("trials", self.settings.max_discovery_trials),
            ("held_out", self.settings.max_discovery_trials),
            ("regression", self.settings.max_discovery_trials),
        ):
            if request[key] > most:
                raise CampaignError(f"{key} {request[key]}: at most {most} (max_discovery_trials)")
        if request["budget_minutes"] > self.settings.max_discovery_minutes:
            raise CampaignError(
                f"budget_minutes {request['budget_minutes']}: at most "
                f"{self.settings.max_discovery_minutes} (max_discovery_minutes)"
            )
        draws.plan(program, self.kb, 1, choices, request["seed"], request["vary"] == "cell")
        request["rules_version"] = self.rules.version()
        with self._lock:
            if self._going:
                raise BusyError("a discovery is under way (one at a time): try when it ends")
            did = new_id("disc")
            self.store.add_discovery(did, request["program_id"], request)
            going = _Going()
            self._going[did] = going
        search = discovery.Search(
            program=program,
            program_path="program.rp",
            choices=choices,
            every=draws.parse_fault_choices([]),
            trials=request["trials"],
            seed=request["seed"],
            vary=request["vary"] == "cell",
            budget_seconds=request["budget_minutes"] * 60,
            held_out=request["held_out"],
            regression=request["regression"],
            prefix=f"discovered_{did[-6:]}",
        )
        going.thread = threading.Thread(
            target=self._carry_out, args=(did, search, going), name=f"reprise-{did}", daemon=True
        )
        going.thread.start()
        return self.get(did)

    def _carry_out(self, did: str, search: discovery.Search, going: _Going) -> None:
        report = None
        try:
            engine = self.runs.executor.engine
            address = self.settings.ray_address if engine == "ray" else None
            workers = self.settings.discovery_workers
            with campaign.executor(engine, workers, self.rules.in_force(), address) as pool:
                going.said.append("the program without a fault")
                campaign.baseline(search.program, pool, self.kb)
                report = discovery.discover(
                    search,
                    self.kb,
                    pool,
                    2 * workers,
                    say=going.said.append,
                    stop=going.stop,
                    refused=self.rules.check,
                )
            if going.cancelled is not None:
                status, reason = "cancelled", going.cancelled
            elif going.stop.is_set():
                status, reason = "interrupted", "the server stopped during it"
            else:
                status, reason = "done", None
        except RepriseError as e:
            status, reason = "failed", str(e)
        except Exception as e:  # a fault of ours: the discovery fails, the service goes on
            log.exception("discovery %s failed", did)
            status, reason = "failed", f"{type(e).__name__}: {e}"
        try:
            self.store.finish_discovery(did, status, reason, report)
        finally:
            with self._lock:
                del self._going[did]

    def shutdown(self) -> None:
        with self._lock:
            going = list(self._going.values())
        for g in going:
            g.stop.set()
        for g in going:
            if g.thread is not None:
                g.thread.join(timeout=60)

    def get(self, did: str) -> dict[str, Any]:
        stored = self.store.discovery(did)
        if stored is None:
            raise NotFoundError(f"no discovery {did}")
        going = self._going.get(did)
        return _out(stored) | {
            "progress": list(going.said) if going is not None else [],
            "report": stored["report"],
        }

    def listing(self, limit: int, after: str | None = None) -> list[dict[str, Any]]:
        return [_out(d) for d in self.store.discoveries(limit, after)]

    def cancel(self, did: str) -> dict[str, Any]:
        stored = self.store.discovery(did)
        if stored is None:
            raise NotFoundError(f"no discovery {did}")
        going = self._going.get(did)
        if going is None:
            raise ConflictError(f"discovery {did} has already ended ({stored['status']})")
        going.cancelled = "cancelled by the user"
        going.stop.set()
        return self.get(did)

    def proposed(self, did: str) -> dict[str, Any]:
        """The ended discovery's report.

        Raises:
            NotFoundError; ConflictError while it runs or when it ended without one."""
        stored = self.store.discovery(did)
        if stored is None:
            raise NotFoundError(f"no discovery {did}")
        if stored["report"] is None:
            raise ConflictError(f"discovery {did} is {stored['status']}: it has no report")
        report: dict[str, Any] = stored["report"]
        return report

    def accept(self, did: str, name: str) -> dict[str, Any]:
        """Add the discovery's rule called ``name`` as POST /rules would.

        Raises:
            NotFoundError (no discovery, or no such rule in its report), ConflictError,
            and what POST /rules raises."""
        report = self.proposed(did)
        rules = discovery.proposed(report)
        for p in rules:
            if p["name"] == name:
                return self.rules.add(p["rule"])
        names = ", ".join(p["name"] for p in rules) or "none"
        raise NotFoundError(f"discovery {did} proposed no rule {name!r} (it proposed: {names})")

    def plot(self, did: str) -> bytes:
        return discovery.plot(self.proposed(did))

    def markdown(self, did: str) -> str:
        return discovery.markdown(self.proposed(did))


def _out(stored: dict[str, Any]) -> dict[str, Any]:
    return {
        k: stored[k] for k in ("id", "program_id", "status", "reason", "created", "finished")
    } | {"request": stored["request"]}
