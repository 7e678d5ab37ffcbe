"""Fault campaigns: many randomized trials of one program, judged by ground truth.

A campaign draws its trials from one seed: for trial K, a generator seeded
with ``(seed, K)`` draws, in this order, the cell variant (``--vary
cell``), the fault type, the instruction it strikes and each of its keys
within its range, and the run's own seed. Trial K is therefore the same
whatever the number of trials, the executor or the order runs finish in.

Each trial is run on the executor (``bridge/executor.py``, local worker
processes or Ray) and judged by the simulator's ground truth, never by
what the run says of itself, as a single run of its command is
(``kb/verdict.pl``, the one judge):

=========  ================================================================
placed     completed, every fixture the program means to fill has a part on
           it, and the hand holds a part exactly when the program ends so
halted     stopped safely, saying why
failed     the knowledge base could not decide, or the worker failed
silent     completed, but the ground truth belies it: the worst bug
=========  ================================================================

With ``--monitor all`` every trial is run under ``full``, ``pre`` and
``none``: the same faults, cell and seed.
"""

from __future__ import annotations

import contextlib
import datetime
import platform
import re
import shlex
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reprise.bridge.engines.executor import Executor, Limits
from reprise.bridge.engines.messages import Picture, RunJob
from reprise.bridge.errors import CampaignError, FaultSpecError, ProgramError
from reprise.bridge.knowledge.kb import KnowledgeBase, Verdict
from reprise.bridge.knowledge.language import Declaration, Program, layout_of, parse_program
from reprise.bridge.runtime.events import rule_outcome
from reprise.bridge.runtime.monitor import MONITOR_MODES
from reprise.sim.faults import FAULT_TYPES, SLOT, SMALLEST_PART, Key, parse_fault, plain_number
from reprise.sim.world import HAND_MAX_OPENING

OUTCOMES = ("placed", "halted", "failed", "silent")
MAX_TRIALS = 100_000
VARIANT_DRAWS = 50  # draws of a cell variant before the campaign gives up on the program


@dataclass(frozen=True)
class CellBounds:
    """How far ``--vary cell`` varies the cell (each uniformly within its bound)."""

    shift: float = 0.02  # m: each feeder and fixture moves this far along x and y at most
    size: float = 0.10  # each part's size, by this fraction of it at most
    # each feeder's pitch, by this fraction at most; never so close that the open hand
    # reaches the next part, and kept when a frame of the program is at another slot
    pitch: float = 0.15
    gap: float = 0.015  # m: parts in a feeder stay at least this far apart

    def as_json(self) -> dict[str, float]:
        return {"shift": self.shift, "size": self.size, "pitch": self.pitch, "gap": self.gap}


CELL = CellBounds()


@dataclass(frozen=True)
class FaultChoice:
    """A fault type a campaign draws, with the range of each key (narrowed or whole)."""

    type: str
    ranges: dict[str, tuple[float, float]]

    def text(self) -> str:
        narrowed = [f"{k}={_text(lo)}..{_text(hi)}" for k, (lo, hi) in self.ranges.items()]
        return self.type + (":" + ";".join(narrowed) if narrowed else "")


@dataclass(frozen=True)
class Trial:
    """One trial: what is run (under each monitor mode of the campaign)."""

    number: int
    seed: int
    faults: tuple[str, ...]
    variant: dict[str, Any] | None  # what --vary cell changed; None: the program's own cell
    source: str = field(repr=False)  # the program (as varied) that is run


def parse_fault_choices(texts: Sequence[str]) -> list[FaultChoice]:
    """``TYPE[:key=LO..HI|key=V;...]`` for each fault type to draw (none: every type);
    ``;`` or ``,`` between keys.

    Raises:
        FaultSpecError: an unknown type or key, or a range outside the key's.
    """
    if not texts:
        return [FaultChoice(name, {}) for name in FAULT_TYPES]
    choices = []
    for text in texts:
        name, _, rest = text.strip().partition(":")
        ftype = FAULT_TYPES.get(name)
        if ftype is None and name.partition("@")[0] in FAULT_TYPES:
            raise FaultSpecError(
                f"faults {text!r}: a campaign draws where each fault strikes: give the type "
                f"{name.partition('@')[0]!r} (and ranges of its keys), not an instruction"
            )
        if ftype is None:
            known = ", ".join(sorted(FAULT_TYPES))
            raise FaultSpecError(f"faults {text!r}: unknown fault type {name!r} (known: {known})")
        ranges: dict[str, tuple[float, float]] = {}
        for item in filter(None, (i.strip() for i in re.split(r"[;,]", rest))):
            key, sep, value = item.partition("=")
            key = key.strip()
            if not sep or key not in ftype.keys:
                keys = ", ".join(ftype.keys) or "none"
                raise FaultSpecError(
                    f"faults {text!r}: expected key=LO..HI or key=VALUE with a key of "
                    f"{name} ({keys}), found {item!r}"
                )
            if key in ranges:
                raise FaultSpecError(f"faults {text!r}: {key} is given twice")
            low, dots, high = value.partition("..")
            lo, hi = plain_number(low), plain_number(high if dots else low)
            if lo is None or hi is None:
                raise FaultSpecError(f"faults {text!r}: {item!r} is not a number or a range")
            k = ftype.keys[key]
            top = k.high if k is not SLOT else float("inf")  # the program's slots: checked later
            within = f"{k.low:g}..{k.high:g}" if k is not SLOT else "1 and the program's slots"
            if not (np.isfinite(lo) and np.isfinite(hi) and k.low <= lo <= hi <= top):
                raise FaultSpecError(
                    f"faults {text!r}: {key} must be within {within}"
                    + (f" {k.unit}" if k.unit and k is not SLOT else "")
                    + ", from low to high"
                )
            if k.whole and np.ceil(lo) > np.floor(hi):
                raise FaultSpecError(
                    f"faults {text!r}: {key} takes whole numbers, and none is in {item!r}"
                )
            ranges[key] = (lo, hi)
        choices.append(FaultChoice(name, ranges))
    return choices


def plan(
    program: Program,
    kb: KnowledgeBase,
    trials: int,
    choices: Sequence[FaultChoice],
    seed: int,
    vary: bool,
    bounds: CellBounds = CELL,
    stop: threading.Event | None = None,
) -> list[Trial]:
    """The campaign's trials (see the module doc for how each is drawn); fewer if
    ``stop`` is set meanwhile.

    Raises:
        CampaignError: too many trials, a program with no fixture, a fault type that
            cannot strike the program anywhere, a range that leaves nothing to draw, or
            a cell no variant of which passes the checks.
    """
    if not 1 <= trials <= MAX_TRIALS:
        raise CampaignError(f"trials {trials}: expected 1 to {MAX_TRIALS}")
    if not program.declared("fixture"):
        raise CampaignError(
            "the program declares no FIXTURE: a campaign judges each trial by the parts on "
            "the fixtures, and there is nothing to judge"
        )
    parts = part_kinds(program, kb)
    usable = strikable(program, choices, parts)
    if not usable:
        raise CampaignError(
            "none of the fault types asked for can strike this program: "
            + ", ".join(c.type for c in choices)
        )
    sizes = _feeder_slots(program)
    for choice in usable:  # every range leaves something to draw, in the program as written
        keys = FAULT_TYPES[choice.type].keys
        if "slot" in keys:
            low, high = key_range(choice, "slot", sizes, {})
            for slot in range(int(np.ceil(low)), int(np.floor(high)) + 1):
                for key in keys:
                    key_range(choice, key, sizes, {"slot": slot})
    result = []
    for number in range(1, trials + 1):
        if stop is not None and stop.is_set():
            break
        result.append(draw(program, kb, number, usable, seed, vary, bounds, parts))
    return result


def draw(
    program: Program,
    kb: KnowledgeBase,
    number: int,
    choices: Sequence[FaultChoice],
    seed: int,
    vary: bool,
    bounds: CellBounds = CELL,
    parts: Sequence[Sequence[str]] | None = None,
) -> Trial:
    """Trial ``number`` of a campaign (the same whatever else the campaign holds);
    ``parts``: the program's part_kinds, if known already."""
    rng = np.random.default_rng([seed, number])
    if parts is None:
        parts = part_kinds(program, kb)
    run_program, variant = program, None
    for _ in range(VARIANT_DRAWS if vary else 1):
        if vary:
            run_program, variant = _vary(program, kb, rng, bounds, number)
        choice = choices[int(rng.integers(len(choices)))]
        try:
            spec = _draw_fault(run_program, choice, rng, parts)
            break
        except CampaignError:  # the fault's range, in this variant, leaves nothing
            if not vary:
                raise
    else:
        raise CampaignError(
            f"trial {number}: in {VARIANT_DRAWS} variants of the cell, the faults asked for "
            "left nothing to draw"
        )
    return Trial(number, int(rng.integers(2**31)), (spec,), variant, run_program.source)


def part_kinds(program: Program, kb: KnowledgeBase) -> list[list[str]]:
    """What the parts of each instruction defined by others do (KnowledgeBase.part_kinds)."""
    return kb.part_kinds(program.kb_declarations(), program.kb_instructions())


def strikable(
    program: Program, choices: Sequence[FaultChoice], parts: Sequence[Sequence[str]]
) -> list[FaultChoice]:
    """The fault types asked for that can strike the program somewhere."""
    return [c for c in choices if _positions(program, c.type, parts)]


def _positions(program: Program, fault_type: str, parts: Sequence[Sequence[str]]) -> list[str]:
    """Where a fault of this type can strike: ``K``, instruction K, or ``K.P``, part P
    of instruction K when K is defined by others and its part P is of the kind the
    fault needs (as far as the parts are known before a run: ``parts``)."""
    needs = FAULT_TYPES[fault_type].needs
    slots = len(_feeder_slots(program))
    if any(k is SLOT for k in FAULT_TYPES[fault_type].keys.values()) and slots == 0:
        return []
    where = []
    for i, kind in enumerate(program.kinds, start=1):
        if needs is None or kind == needs:
            where.append(str(i))
        elif kind == "compound":
            where += [f"{i}.{p}" for p, pk in enumerate(parts[i - 1], start=1) if pk == needs]
    return where


def coverage(program: Program, kb: KnowledgeBase) -> list[dict[str, Any]]:
    """The program's coverage by the knowledge alone: for each instruction, its facts and
    the fault types that can strike it, each with the goals it puts at risk, the
    recovery rules that could obtain each (``KnowledgeBase.coverage``) and ``static``:
    ``gap`` (a goal no rule obtains), ``covered`` or ``nothing at risk``."""
    parts = part_kinds(program, kb)
    where = {
        name: {int(p.partition(".")[0]) for p in _positions(program, name, parts)}
        for name in FAULT_TYPES
    }
    strikes = [
        [
            {"fault": name, "threatens": [{"goal": g, "when": w} for g, w in t.threatens]}
            for name, t in FAULT_TYPES.items()
            if index in where[name]
        ]
        for index in range(1, len(program.instructions) + 1)
    ]
    rows = kb.coverage(program.kb_declarations(), program.kb_instructions(), strikes)
    for row in rows:
        for f in row["faults"]:
            threats = f["threatens"]
            f["static"] = (
                "gap"
                if any(not t["rules"] for t in threats)
                else "covered"
                if threats
                else "nothing at risk"
            )
    return rows


def _feeder_slots(program: Program) -> list[float]:
    return [size for _, _, size, slot in layout_of(program).parts if slot is not None]


def _draw_fault(
    program: Program,
    choice: FaultChoice,
    rng: np.random.Generator,
    parts: Sequence[Sequence[str]],
) -> str:
    ftype = FAULT_TYPES[choice.type]
    positions = _positions(program, choice.type, parts)
    index = positions[int(rng.integers(len(positions)))]
    sizes = _feeder_slots(program)
    params: dict[str, float] = {}
    for key, k in ftype.keys.items():
        lo, hi = key_range(choice, key, sizes, params)
        params[key] = _draw(k, lo, hi, rng)
    spec = f"{choice.type}@{index}" + (
        ":" + ",".join(f"{k}={_text(v)}" for k, v in params.items()) if params else ""
    )
    try:
        parse_fault(spec, list(program.kinds), sizes)  # as the run will read it
    except FaultSpecError as e:
        raise CampaignError(f"faults {choice.text()}: drew {spec}, refused: {e}") from None
    return spec


def key_range(
    choice: FaultChoice, key: str, sizes: Sequence[float], params: dict[str, float]
) -> tuple[float, float]:
    """The values ``key`` of ``choice`` is drawn from in a program with these feeder
    slots (``params``: the keys drawn before it).

    Raises:
        CampaignError: no value is left (a slot the program lacks, a size change that
            leaves no part the hand can hold).
    """
    k = FAULT_TYPES[choice.type].keys[key]
    given = key in choice.ranges
    lo, hi = choice.ranges.get(key, (k.low, k.high))
    what = f"faults {choice.text()}: {key}"
    if k is SLOT:
        if not given:
            hi = len(sizes)
        elif hi > len(sizes):
            raise CampaignError(
                f"{what}={lo:g}..{hi:g}, but the program's feeders have {len(sizes)} slots"
            )
    if key == "ds":  # the part stays one the hand can hold
        size = sizes[int(params["slot"]) - 1]
        lo, hi = max(lo, SMALLEST_PART - size), min(hi, HAND_MAX_OPENING - size)
        if lo > hi:
            raise CampaignError(
                f"{what}: no change of the {size:g} m part in slot {int(params['slot'])} within "
                f"the range leaves a part from {SMALLEST_PART} to {HAND_MAX_OPENING} m"
            )
    return lo, hi


def _draw(k: Key, lo: float, hi: float, rng: np.random.Generator) -> float:
    if k.whole:
        return float(rng.integers(int(np.ceil(lo)), int(np.floor(hi)) + 1))
    # to 4 decimals, and within the range once rounded (rounded inward)
    inner_lo, inner_hi = np.ceil(lo * 1e4) / 1e4, np.floor(hi * 1e4) / 1e4
    if inner_lo > inner_hi:
        return float(lo)
    return float(min(max(round(float(rng.uniform(lo, hi)), 4), inner_lo), inner_hi))


def _text(v: float) -> str:
    return str(int(v)) if v == int(v) else repr(v)


# -- cell variants --------------------------------------------------------


def _vary(
    program: Program, kb: KnowledgeBase, rng: np.random.Generator, bounds: CellBounds, number: int
) -> tuple[Program, dict[str, Any]]:
    """A variant of the program's cell that passes every check of ``reprise check``."""
    problems = ""
    for _ in range(VARIANT_DRAWS):
        source, variant = _variant_source(program, rng, bounds)
        try:
            return parse_program(source, kb), variant
        except ProgramError as e:
            problems = str(e)
    raise CampaignError(
        f"trial {number}: no variant of the cell in {VARIANT_DRAWS} draws passes the checks "
        f"(the last: {problems})"
    )


def _variant_source(
    program: Program, rng: np.random.Generator, bounds: CellBounds
) -> tuple[str, dict[str, Any]]:
    """The program's text with its PART, FEEDER and FIXTURE lines redrawn."""
    lines = program.source.splitlines()
    sizes = {d.name: float(d.fields["size"]) for d in program.declared("part")}
    new_sizes = {}
    variant: dict[str, Any] = {}
    for d in program.declarations:
        if d.kind == "part":
            size = sizes[d.name] * (1 + rng.uniform(-bounds.size, bounds.size))
            size = round(min(max(size, SMALLEST_PART), HAND_MAX_OPENING), 4)
            new_sizes[d.name] = size
            variant[d.name] = {"size": size}
            _replace(lines, d.line, f"PART {d.name} SIZE {_text(size)}")
    for d in program.declarations:
        if d.kind not in ("feeder", "fixture"):
            continue
        x, y, z = d.fields["at"]
        dx, dy = (round(float(v), 4) for v in rng.uniform(-bounds.shift, bounds.shift, 2))
        if d.kind == "fixture":
            at = (round(x + dx, 4), round(y + dy, 4), z)
            variant[d.name] = {"shift": [dx, dy]}
            _replace(lines, d.line, f"FIXTURE {d.name} AT {_vector(at)}")
            continue
        part = d.fields["part"]
        old, new = sizes[part], new_sizes.get(part, sizes[part])
        # the parts rest on what they rested on: their centres rise or sink with their size
        at = (round(x + dx, 4), round(y + dy, 4), round(z + (new - old) / 2, 4))
        pitch = np.array(d.fields["pitch"], dtype=float)
        length = float(np.linalg.norm(pitch))
        factor = 1 + rng.uniform(-bounds.pitch, bounds.pitch)
        # a frame the program puts at another slot (pickup + (0.07, 0, 0)) stays there:
        # the pitch is kept, or the frame would no longer be at a slot
        addressed = [f.name for f in program.declared("frame") if _addresses_a_slot(f, d.name)]
        if addressed or length == 0:
            factor = 1.0
        else:  # the open hand (its fingers either side of a part) clears the next part
            least = max(new + bounds.gap, HAND_MAX_OPENING / 2 + new / 2 + bounds.gap)
            factor = max(factor, min(1.0, least / length))
        new_pitch = tuple(round(float(v), 4) for v in pitch * factor)
        variant[d.name] = {"shift": [dx, dy], "pitch": list(new_pitch)}
        if addressed:
            variant[d.name]["pitch_kept_for"] = addressed
        count = int(d.fields["count"])
        _replace(
            lines,
            d.line,
            f"FEEDER {d.name} OF {part} AT {_vector(at)} PITCH {_vector(new_pitch)} COUNT {count}",
        )
    return "\n".join(lines) + "\n", variant


def _addresses_a_slot(frame: Declaration, feeder: str) -> bool:
    """Whether the frame is the feeder's position moved across (to another slot)."""
    offset = frame.fields.get("offset") or [0, 0, 0]
    return frame.fields.get("relative_to") == feeder and any(abs(v) > 1e-9 for v in offset[:2])


def _replace(lines: list[str], number: int, text: str) -> None:
    comment = lines[number - 1].partition("#")[2]
    lines[number - 1] = text + (f"  # {comment.strip()}" if comment.strip() else "")


def _vector(v: Sequence[float]) -> str:
    return "(" + ", ".join(_text(round(float(c), 4)) for c in v) + ")"


# -- running and judging --------------------------------------------------


def reproduce_command(program_path: str, trial: Trial, mode: str, rules: Sequence[str]) -> str:
    """The ``reprise run`` command that runs the trial again, as it ran."""
    words = ["reprise", "run", program_path]
    for rule in rules:
        words += ["--rules", rule]
    for fault in trial.faults:
        words += ["--fault", fault]
    words += ["--seed", str(trial.seed)]
    if mode != "full":
        words += ["--monitor", mode]
    return shlex.join(words)


def summary(
    trial: Trial,
    mode: str,
    status: str,
    reason: str | None,
    events: list[dict[str, Any]],
    final_world: dict[str, Any] | None,
    seconds: float,
    verdict: Verdict,
    costs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """What the report keeps of one run of a trial (its ``trials_detail`` entry); its
    ``verdict`` (KnowledgeBase.verdict); ``costs``: what it spent in the knowledge base
    (RunResult.costs)."""
    fault = next((e for e in events if e["type"] == "fault_injected"), None)
    missed = next((e for e in events if e["type"] == "fault_missed"), None)
    # what the monitor noticed of the fault: the first discrepancy after it (in mode
    # pre, a precondition that does not hold)
    detected = None
    if fault is not None:
        detected = next(
            (
                e
                for e in events
                if e["type"] in ("error_detected", "precondition_failed")
                and e["seq"] > fault["seq"]
            ),
            None,
        )
    halted = next((e for e in events if e["type"] == "halted"), None)
    resumed = None
    if detected is not None:
        resumed = next(
            (e for e in events if e["type"] == "resumed" and e["seq"] > detected["seq"]), None
        )
    struck = _struck(trial.faults[0]) if trial.faults else 0
    ran, cut, _ = rule_outcome(events, costs)
    detection = None
    if fault is not None and detected is not None:
        detection = {
            "instructions": max(0, int(detected.get("instruction", struck)) - struck),
            "seconds": round(max(0.0, detected["t"] - fault["t"]), 3),
        }
    return {
        "trial": trial.number,
        "monitor": mode,
        "seed": trial.seed,
        "faults": list(trial.faults),
        "fault_type": trial.faults[0].partition("@")[0] if trial.faults else None,
        "instruction": struck,
        "variant": trial.variant,
        "outcome": verdict.outcome,
        "silent_failure": verdict.silent_failure,
        "status": status,
        "reason": reason,
        "fault_happened": fault is not None,
        "fault_effect": fault["effect"] if fault is not None else None,
        "fault_missed": missed.get("reason") if missed is not None else None,
        "detected": detected is not None,
        "lost": (detected or {}).get("missing", [])
        + [f"not {u}" for u in (detected or {}).get("unexpected", []) if "misplaced" in u],
        "detection": detection,
        "recovery_seconds": (
            round(resumed["t"] - detected["t"], 3)
            if resumed is not None and detected is not None
            else None
        ),
        "rules": sorted({e["rule"] for e in events if e["type"] == "recovery_planned"}),
        "recovered_by": sorted({e["rule"] for e in events if e["type"] == "recovery_succeeded"}),
        "halt_goals": (halted or {}).get("goals"),
        "fixtures": (final_world or {}).get("fixtures"),
        "wall_seconds": round(seconds, 3),
        "inferences": (costs or {}).get("inferences"),
        "rules_ran": ran,
        "cut_off_rule": cut,
    }


def _struck(spec: str) -> int:
    m = re.match(r"^[a-z_]+@(\d+)", spec)
    return int(m.group(1)) if m else 1


Progress = Callable[[dict[str, Any]], None]


class _Runs:
    """The executor's listener for a campaign's runs: gathers each run's events and its
    end, and hands the next run to the executor as one ends."""

    def __init__(
        self,
        jobs: dict[str, tuple[Trial, str]],
        pool: Executor,
        window: int,
        on_done: Progress | None,
        kb: KnowledgeBase,
    ) -> None:
        self.jobs = jobs
        self.pool = pool
        self.kb = kb
        self.events: dict[str, list[dict[str, Any]]] = {rid: [] for rid in jobs}
        self.began: dict[str, float] = {}
        self.done: dict[str, dict[str, Any]] = {}
        self.on_done = on_done
        self.lock = threading.Lock()
        self.all_done = threading.Event()
        self.stopping: str | None = None  # why the campaign stops early
        self._waiting = iter(list(jobs))
        self._going: set[str] = set()
        for _ in range(window):
            self._submit_next()

    def _submit_next(self) -> None:
        with self.lock:
            rid = None if self.stopping else next(self._waiting, None)
            if rid is not None:
                self._going.add(rid)
        if rid is not None:
            trial, mode = self.jobs[rid]
            job = RunJob(rid, trial.source, trial.faults, trial.seed, mode, live=False)
            self.pool.submit(job, listener=self)

    def stop(self, reason: str) -> None:
        """Submit no more; stop the runs under way (they are left out of the outcomes)."""
        with self.lock:
            self.stopping = reason
            going = list(self._going)
        for rid in going:
            self.pool.cancel(rid, reason)

    def started(self, run_id: str, worker: str) -> None:
        self.began[run_id] = time.monotonic()

    def event(self, run_id: str, event: dict[str, Any]) -> None:
        self.events[run_id].append(event)

    def models_changed(self, run_id: str, models: dict[str, list[str]]) -> None:
        pass

    def picture(self, run_id: str, picture: Picture) -> None:
        pass  # a trial is not live: it takes no pictures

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
        trial, mode = self.jobs[run_id]
        took = time.monotonic() - self.began.get(run_id, time.monotonic())
        events = self.events.pop(run_id)
        verdict = self.kb.verdict(status, final_world)  # the single run's judge
        entry = summary(trial, mode, status, reason, events, final_world, took, verdict, costs)
        with self.lock:
            counted = self.stopping is None
        if counted and self.on_done is not None:
            self.on_done(entry)  # before the entry is counted: the report waits for it
        with self.lock:
            self._going.discard(run_id)
            if counted:
                self.done[run_id] = entry
            ended = len(self.done) == len(self.jobs) or not (counted or self._going)
        if ended:
            self.all_done.set()
        else:
            self._submit_next()


def run_trials(
    trials: Sequence[Trial],
    modes: Sequence[str],
    pool: Executor,
    window: int,
    kb: KnowledgeBase,
    on_done: Progress | None = None,
    stop: threading.Event | None = None,
) -> list[dict[str, Any]]:
    """Run every trial under every mode on the executor, ``window`` runs at a time (so
    that other runs given to the same executor are not held up behind the campaign);
    the trials' entries, in trial order, each judged as a single run is
    (KnowledgeBase.verdict: by what its own program means, the hand included).

    ``stop`` set (or Ctrl-C) ends the campaign early: the runs finished are kept, the
    runs under way are stopped safely and left out with those not begun.
    """
    for mode in modes:
        if mode not in MONITOR_MODES:
            raise CampaignError(
                f"monitor mode {mode!r}: expected one of {', '.join(MONITOR_MODES)}"
            )
    token = uuid.uuid4().hex[:12]  # run ids of this campaign alone, on a shared executor
    jobs = {f"campaign-{token}-{t.number}-{mode}": (t, mode) for t in trials for mode in modes}
    runs = _Runs(jobs, pool, max(1, window), on_done, kb)
    try:
        while not runs.all_done.wait(0.2):
            if stop is not None and stop.is_set():
                runs.stop("the campaign was stopped")
                break
    except KeyboardInterrupt:  # Ctrl-C: the campaign stops, what was done is kept
        runs.stop("the campaign was interrupted")
    with runs.lock:
        done = dict(runs.done)
    order = {rid: n for n, rid in enumerate(jobs)}
    return [done[rid] for rid in sorted(done, key=order.__getitem__)]


def baseline(program: Program, pool: Executor, kb: KnowledgeBase) -> list[str]:
    """The fixtures the program fills in a run without a fault (the report's
    ``fixtures_meant``): there is something to judge trials by only when that run is
    placed, by the same judge as the trials, and fills a fixture.

    Raises:
        CampaignError: without a fault, the run is not placed, or fills no fixture.
    """
    trial = Trial(0, 0, (), None, program.source)
    done = run_trials([trial], ["full"], pool, 1, kb)
    if not done:
        raise CampaignError("the campaign was stopped before its run without a fault")
    entry = done[0]
    filled = [f for f, parts in (entry["fixtures"] or {}).items() if parts]
    if entry["outcome"] != "placed" or not filled:
        why = entry["reason"] or entry["silent_failure"]
        said = f"{entry['outcome']}: {why}" if why else entry["outcome"]
        raise CampaignError(
            "without any fault the program does not put a part on a fixture as it means "
            f"({said}): there is nothing to judge trials by"
        )
    return filled


@contextlib.contextmanager
def executor(
    engine: str, workers: int, rules: list[tuple[str, str]], address: str | None = None
) -> Iterator[Executor]:
    """An executor of ``workers`` run workers with ``rules`` in force, for a campaign of its
    own (the command line); shut down at the end."""
    pool = Executor(
        engine,
        run_workers=workers,
        query_workers=0,
        rules=rules,
        rules_version=len(rules),
        listener=_Nobody(),
        limits=Limits(silence_seconds=30.0),
        address=address,
    )
    try:
        yield pool
    finally:
        pool.shutdown()


class _Nobody:
    """The listener of an executor whose every run has one of its own."""

    def started(self, run_id: str, worker: str) -> None:
        pass

    def event(self, run_id: str, event: dict[str, Any]) -> None:
        pass

    def models_changed(self, run_id: str, models: dict[str, list[str]]) -> None:
        pass

    def picture(self, run_id: str, picture: Picture) -> None:
        pass  # a trial is not live: it takes no pictures

    def finished(self, *args: Any, **more: Any) -> None:
        pass


def describe(
    program: str,
    choices: Sequence[FaultChoice],
    trials: int,
    seed: int,
    vary: bool,
    modes: Sequence[str],
    executor: str,
    workers: int,
    rules: Sequence[str],
) -> dict[str, Any]:
    """The report's ``campaign``: what was run, how and where."""
    return {
        "program": program,
        "trials": trials,
        "seed": seed,
        "faults": [c.text() for c in choices],
        "vary": CELL.as_json() if vary else None,
        "monitor": list(modes),
        "executor": executor,
        "workers": workers,
        "rules": list(rules),
        "started": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": f"{platform.node()} {platform.machine()}, {platform.python_version()}",
    }


@contextlib.contextmanager
def progress(total: int, enabled: bool) -> Iterator[Progress]:
    """A progress bar (rich) on the terminal while runs finish; nothing when not ``enabled``."""
    if not enabled:
        yield lambda entry: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    counts = dict.fromkeys(OUTCOMES, 0)
    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),  # stdout is the report's (--json)
        transient=False,
    ) as bar:
        task = bar.add_task("trials", total=total)

        def advance(entry: dict[str, Any]) -> None:
            counts[entry["outcome"]] += 1
            said = ", ".join(f"{n} {o}" for o, n in counts.items() if n)
            bar.update(task, advance=1, description=f"trials ({said})")

        yield advance
