"""A campaign's draws: which trials it runs, each drawn from the campaign's seed.

For trial K, a generator seeded with ``(seed, K)`` draws, in this order, the cell variant
(``--vary cell``: ``bridge.campaigns.variants``), the fault type, the instruction it strikes
and each of its keys within its range, and the run's own seed. Trial K is therefore the same
whatever the number of trials, the executor or the order runs finish in.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reprise.bridge.campaigns.variants import CELL, VARIANT_DRAWS, CellBounds, vary_cell
from reprise.bridge.errors import CampaignError, FaultSpecError
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import Program, number_text
from reprise.sim.faults import FAULT_TYPES, SMALLEST_PART, Key, parse_fault, plain_number
from reprise.sim.robot import DEFAULT_ROBOT

MAX_TRIALS = 100_000


@dataclass(frozen=True)
class FaultChoice:
    """A fault type a campaign draws, with the range of each key (narrowed or whole)."""

    type: str
    ranges: dict[str, tuple[float, float]]

    def text(self) -> str:
        narrowed = [
            f"{k}={number_text(lo)}..{number_text(hi)}" for k, (lo, hi) in self.ranges.items()
        ]
        return self.type + (":" + ";".join(narrowed) if narrowed else "")


@dataclass(frozen=True)
class Trial:
    """One trial: what is run (under each monitor mode of the campaign)."""

    number: int
    seed: int
    faults: tuple[str, ...]
    variant: dict[str, Any] | None  # what --vary cell changed; None: the program's own cell
    source: str = field(repr=False)  # the program (as varied) that is run
    robot: str = DEFAULT_ROBOT  # the cell's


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
            top = k.range(None)[1]  # the program's slots: checked later
            within = f"{k.low:g}..{k.high:g}" if k.high is not None else "1 and the program's slots"
            if not (np.isfinite(lo) and np.isfinite(hi) and k.low <= lo <= hi <= top):
                raise FaultSpecError(
                    f"faults {text!r}: {key} must be within {within}"
                    + (f" {k.unit}" if k.unit and k.high is not None else "")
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
    sizes = program.layout.slot_sizes
    for choice in usable:  # every range leaves something to draw, in the program as written
        keys = FAULT_TYPES[choice.type].keys
        if "slot" in keys:
            opening = program.robot.gripper.max_opening
            low, high = key_range(choice, "slot", sizes, {}, opening)
            for slot in range(int(np.ceil(low)), int(np.floor(high)) + 1):
                for key in keys:
                    key_range(choice, key, sizes, {"slot": slot}, opening)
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
            run_program, variant = vary_cell(program, kb, rng, bounds, number)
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
    return Trial(
        number, int(rng.integers(2**31)), (spec,), variant, run_program.source, program.robot.name
    )


def part_kinds(program: Program, kb: KnowledgeBase) -> list[list[str]]:
    """What the parts of each instruction defined by others do (KnowledgeBase.part_kinds)."""
    return kb.part_kinds(program.kb_declarations(), program.kb_instructions())


def strikable(
    program: Program, choices: Sequence[FaultChoice], parts: Sequence[Sequence[str]]
) -> list[FaultChoice]:
    """The fault types asked for that can strike the program somewhere."""
    return [c for c in choices if _positions(program, c.type, parts)]


def _positions(program: Program, fault_type: str, parts: Sequence[Sequence[str]]) -> list[str]:
    """Where a fault of this type can strike in the program (FaultType.positions)."""
    return FAULT_TYPES[fault_type].positions(program.kinds, parts, len(program.layout.slot_sizes))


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


def _draw_fault(
    program: Program,
    choice: FaultChoice,
    rng: np.random.Generator,
    parts: Sequence[Sequence[str]],
) -> str:
    ftype = FAULT_TYPES[choice.type]
    positions = _positions(program, choice.type, parts)
    index = positions[int(rng.integers(len(positions)))]
    sizes = program.layout.slot_sizes
    params: dict[str, float] = {}
    for key, k in ftype.keys.items():
        lo, hi = key_range(choice, key, sizes, params, program.robot.gripper.max_opening)
        params[key] = _draw(k, lo, hi, rng)
    spec = f"{choice.type}@{index}" + (
        ":" + ",".join(f"{k}={number_text(v)}" for k, v in params.items()) if params else ""
    )
    try:
        parse_fault(spec, list(program.kinds), sizes, robot=program.robot)  # as the run reads it
    except FaultSpecError as e:
        raise CampaignError(f"faults {choice.text()}: drew {spec}, refused: {e}") from None
    return spec


def key_range(
    choice: FaultChoice,
    key: str,
    sizes: Sequence[float],
    params: dict[str, float],
    opening: float,
) -> tuple[float, float]:
    """The values ``key`` of ``choice`` is drawn from in a program with these feeder
    slots (``params``: the keys drawn before it), for a hand that opens to ``opening``.

    Raises:
        CampaignError: no value is left (a slot the program lacks, a size change that
            leaves no part the hand can hold).
    """
    k = FAULT_TYPES[choice.type].keys[key]
    given = key in choice.ranges
    lo, hi = choice.ranges.get(key, k.range(len(sizes)))
    what = f"faults {choice.text()}: {key}"
    if k.high is None and given and hi > len(sizes):
        raise CampaignError(
            f"{what}={lo:g}..{hi:g}, but the program's feeders have {len(sizes)} slots"
        )
    if key == "ds":  # the part stays one the hand can hold
        size = sizes[int(params["slot"]) - 1]
        lo, hi = max(lo, SMALLEST_PART - size), min(hi, opening - size)
        if lo > hi:
            raise CampaignError(
                f"{what}: no change of the {size:g} m part in slot {int(params['slot'])} within "
                f"the range leaves a part from {SMALLEST_PART} to {opening:g} m"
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
