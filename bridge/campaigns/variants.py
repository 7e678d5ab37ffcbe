"""Cell variants (``--vary cell``): the program's PART, FEEDER and FIXTURE declarations
redrawn within bounds, written back by the language's own printer
(``bridge.knowledge.language.declaration_text``), each variant passing every check of
``reprise check``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from reprise.bridge.errors import CampaignError, ProgramError
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import Declaration, Program, declaration_text, parse_program
from reprise.sim.faults import SMALLEST_PART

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


def vary_cell(
    program: Program, kb: KnowledgeBase, rng: np.random.Generator, bounds: CellBounds, number: int
) -> tuple[Program, dict[str, Any]]:
    """A variant of the program's cell that passes every check of ``reprise check``."""
    problems = ""
    for _ in range(VARIANT_DRAWS):
        source, variant = _variant_source(program, rng, bounds)
        try:
            return parse_program(source, kb, program.robot), variant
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
    opening = program.robot.gripper.max_opening
    new_sizes = {}
    variant: dict[str, Any] = {}
    for d in program.declarations:
        if d.kind == "part":
            size = sizes[d.name] * (1 + rng.uniform(-bounds.size, bounds.size))
            size = round(min(max(size, SMALLEST_PART), opening), 4)
            new_sizes[d.name] = size
            variant[d.name] = {"size": size}
            _replace(lines, dataclasses.replace(d, fields={"size": size}))
    for d in program.declarations:
        if d.kind not in ("feeder", "fixture"):
            continue
        x, y, z = d.fields["at"]
        dx, dy = (round(float(v), 4) for v in rng.uniform(-bounds.shift, bounds.shift, 2))
        if d.kind == "fixture":
            at = (round(x + dx, 4), round(y + dy, 4), z)
            variant[d.name] = {"shift": [dx, dy]}
            _replace(lines, dataclasses.replace(d, fields={"at": at}))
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
            least = max(new + bounds.gap, opening / 2 + new / 2 + bounds.gap)
            factor = max(factor, min(1.0, least / length))
        new_pitch = tuple(round(float(v), 4) for v in pitch * factor)
        variant[d.name] = {"shift": [dx, dy], "pitch": list(new_pitch)}
        if addressed:
            variant[d.name]["pitch_kept_for"] = addressed
        _replace(lines, dataclasses.replace(d, fields=d.fields | {"at": at, "pitch": new_pitch}))
    return "\n".join(lines) + "\n", variant


def _addresses_a_slot(frame: Declaration, feeder: str) -> bool:
    """Whether the frame is the feeder's position moved across (to another slot)."""
    offset = frame.fields.get("offset") or [0, 0, 0]
    return frame.fields.get("relative_to") == feeder and any(abs(v) > 1e-9 for v in offset[:2])


def _replace(lines: list[str], d: Declaration) -> None:
    """Write declaration ``d`` over its line, keeping the line's comment."""
    comment = lines[d.line - 1].partition("#")[2]
    lines[d.line - 1] = declaration_text(d) + (f"  # {comment.strip()}" if comment.strip() else "")
