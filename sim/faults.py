"""Faults that happen to the robot and its world, in the physics.

A fault is written ``TYPE[@INDEX][:key=value,...]``: ``slip@6``,
``arm_offset@3:dx=0.004``, ``slip@5.3``. INDEX is the 1-based index of the
program instruction during which it happens, ``K.P`` part P of instruction
K when K is defined by others (a compound action). Every key has a range
(FAULT_TYPES) and a spec outside it is refused, naming the key. Every fault acts on the simulation
(friction, forces, bodies, the controller, what a sensor reports), never
on a world model: the monitor has to notice it the way it would notice a
real one.

=====================  =========================  =====================================
type                   during instruction ...     what happens
=====================  =========================  =====================================
slip                   a MOVE (holding a part)    the grip force drops to ``force`` N and
                                                  the part is oily (friction ``friction``)
                                                  from ``at`` (fraction of the move) on
missing_part           any (default 1)            the part in feeder slot ``slot`` is gone
displaced_part         any (default 1)            that part is knocked ``dx``, ``dy`` m
size_variation         any (default 1)            that part is ``ds`` m bigger (or smaller)
arm_offset             a MOVE                     the arm ends off its frame by dx, dy, dz
obstacle               a MOVE                     a block of edge ``size`` stands where the
                                                  hand's body would be at the move's goal
                                                  (``rise`` above it), and is taken away when
                                                  the move ends (a person's hand, a tool)
over_close             OPEN/CLOSE HAND            the fingers go ``dw`` m further closed
touch_sensor_stuck     any (default 1)            from then on the touch sensors read
                                                  ``value`` (0: nothing; 1: contact)
gripper_jam            any (default 1)            from then on the fingers do not move
=====================  =========================  =====================================
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from reprise.bridge.errors import FaultSpecError
from reprise.sim.physics import pybullet
from reprise.sim.robot import Robot, describe

if TYPE_CHECKING:
    from reprise.sim.world import World


@dataclass(frozen=True)
class Key:
    """One key of a fault type: its default and the values it may take."""

    default: float
    low: float
    high: float | None  # None: as many as the program has feeder slots
    unit: str = ""
    whole: bool = False  # a whole number

    def range(self, slots: int | None) -> tuple[float, float]:
        """The values the key takes in a program with ``slots`` feeder slots (None: not
        known yet, so no upper bound where it depends on them)."""
        if self.high is not None:
            return self.low, self.high
        return self.low, float(slots) if slots is not None else math.inf


SLOT = Key(1, 1, None, "(a feeder slot of the program)", whole=True)
LENGTH = 0.2  # m: faults move things by at most this (the cell is about a metre across)
SMALLEST_PART = 0.01  # m: a part smaller than this is not a part the hand can hold
SLIP_FORCE = 20.0  # N: the most a slip leaves of a hand's grip (it loosens it, never tightens)


@dataclass(frozen=True)
class FaultType:
    name: str
    keys: Mapping[str, Key]  # the keys it takes
    needs: str | None = None  # the instruction kind INDEX must name, if any
    default_index: int | None = None  # INDEX when the spec leaves it out
    # What it can take from the world, for `reprise check --coverage`: (goal, when) pairs,
    # the goal a recovery must then obtain (a model fact, Prolog syntax) and the fact that
    # must be expected as it strikes for it to threaten that ("true": always)
    threatens: tuple[tuple[str, str], ...] = ()

    def positions(
        self, kinds: Sequence[str], part_kinds: Sequence[Sequence[str]], slots: int
    ) -> list[str]:
        """Every INDEX a spec of this type may name in a program (what parse_fault
        accepts; a test holds the two together): ``K``, instruction K, when it is of the
        kind the fault needs (any, for a fault that needs none), and ``K.P``, part P of
        an instruction defined by others, when that part is (as far as the parts are known
        before a run: ``part_kinds``, [] for an instruction whose parts are not known).
        None where a key is a feeder slot and the program has no feeder."""
        if slots == 0 and any(k.high is None for k in self.keys.values()):
            return []
        where = []
        for i, kind in enumerate(kinds, start=1):
            if self.needs is None or kind == self.needs:
                where.append(str(i))
            if kind == "compound":
                parts = part_kinds[i - 1] if i <= len(part_kinds) else []
                where += [
                    f"{i}.{p}"
                    for p, pk in enumerate(parts, start=1)
                    if self.needs is None or pk == self.needs
                ]
        return where


FAULT_TYPES: dict[str, FaultType] = {
    t.name: t
    for t in (
        FaultType(
            "slip",
            {
                # a slip loosens the hand's grip, never tightens it
                "force": Key(0.5, 0.0, SLIP_FORCE, "N"),
                "friction": Key(0.2, 0.0, 1.0),  # 1.0: a dry part's friction
                "at": Key(0.3, 0.0, 1.0, "of the move"),
            },
            needs="move",
            threatens=(("object_held", "object_held"), ("not part_misplaced(_)", "object_held")),
        ),
        FaultType(
            "missing_part",
            {"slot": SLOT},
            default_index=1,
            threatens=(("object_held", "clear_hand"),),
        ),
        FaultType(
            "displaced_part",
            {
                "slot": SLOT,
                "dx": Key(0.04, -LENGTH, LENGTH, "m"),
                "dy": Key(0.0, -LENGTH, LENGTH, "m"),
            },
            default_index=1,
            threatens=(("object_held", "clear_hand"),),
        ),
        # ds: the part's size plus ds must be a part the hand can hold (checked with the part)
        FaultType(
            "size_variation",
            {"slot": SLOT, "ds": Key(0.006, -0.07, 0.07, "m")},
            default_index=1,
            threatens=(("hand_opening = _", "clear_hand"), ("object_held", "clear_hand")),
        ),
        FaultType(
            "arm_offset",
            {
                "dx": Key(0.008, -LENGTH, LENGTH, "m"),
                "dy": Key(0.0, -LENGTH, LENGTH, "m"),
                "dz": Key(0.0, -LENGTH, LENGTH, "m"),
            },
            needs="move",
            threatens=(("arm = _", "true"),),
        ),
        FaultType(
            "obstacle",
            {"size": Key(0.06, 0.01, LENGTH, "m"), "rise": Key(0.09, 0.0, 0.3, "m")},
            needs="move",
            threatens=(("arm = _", "true"),),
        ),
        FaultType(
            "over_close",
            {"dw": Key(0.03, 0.0, 0.08, "m")},
            needs="hand",
            threatens=(("hand_opening = _", "true"), ("object_held", "object_held")),
        ),
        FaultType(
            "touch_sensor_stuck",
            {"value": Key(0, 0, 1, "(0: nothing, 1: contact)", whole=True)},
            default_index=1,
            threatens=(("object_held", "object_held"), ("clear_hand", "clear_hand")),
        ),
        FaultType(
            "gripper_jam",
            {},
            default_index=1,
            threatens=(("hand_opening = _", "true"), ("object_held", "clear_hand")),
        ),
    )
}
KIND_NAMES = {"move": "a MOVE", "hand": "an OPEN or CLOSE HAND"}

_SPEC = re.compile(r"(?P<type>[a-z_]+)(?:@(?P<index>[^:]*))?(?::(?P<params>.*))?")
_INDEX = re.compile(r"(?P<instruction>[0-9]+)(?:\.(?P<part>[0-9]+))?")
_NUMBER = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")  # ASCII, no _


@dataclass
class Fault:
    """One fault of a run, parsed from its spec.

    It strikes during program instruction ``index`` (``part``: during that
    part of an instruction defined by others). A fault that cannot strike
    where it was aimed (the part is not a MOVE, say) is ``missed`` there.
    """

    spec: str
    type: str
    index: int
    params: dict[str, float]
    part: int | None = None
    happened: bool = False
    missed: str | None = None  # why it did not happen, once that is known
    effect: str = ""
    body: int | None = None  # what the fault put into the world, while it is there
    _saved: dict[str, float] = field(default_factory=dict, repr=False)

    def aims_at(self, at: tuple[int, int | None]) -> bool:
        """Whether ``at`` (instruction, part) is where this fault strikes."""
        instruction, part = at
        return instruction == self.index and (self.part is None or part == self.part)

    # -- how each type acts ---------------------------------------------

    def start(self, world: World, at: tuple[int, int | None], kind: str) -> str | None:
        """Called as the step ``at`` (instruction, part), of ``kind`` (move, hand),
        starts; returns what happened, if anything."""
        if not self.aims_at(at) or self.happened or self.missed:
            return None
        needs = FAULT_TYPES[self.type].needs
        if needs is not None and kind != needs:  # a part, known only now
            self.missed = (
                f"part {self.part} of instruction {self.index} is not {KIND_NAMES[needs]}: "
                f"{self.type} cannot happen there"
            )
            return None
        p = self.params
        if self.type in ("missing_part", "displaced_part", "size_variation"):
            part = world.feeder_part(int(p["slot"]))
            if part is None:
                self.missed = (
                    f"no part is in feeder slot {int(p['slot'])} any more: nothing to change"
                )
                return None
            if self.type == "missing_part":
                world.remove_part(part.name)
                return self._done(f"{part.name} taken out of feeder slot {int(p['slot'])}")
            (x, y, z), _ = world.part_pose(part.name)
            if self.type == "displaced_part":
                pybullet.resetBasePositionAndOrientation(
                    part.body,
                    [x + p["dx"], y + p["dy"], z],
                    [0, 0, 0, 1],
                    physicsClientId=world.client,
                )
                return self._done(f"{part.name} knocked by ({p['dx']}, {p['dy']}) m")
            size = part.size + p["ds"]
            world.add_part(part.name, (x, y, size / 2), size, part.slot)
            return self._done(f"{part.name} is {size:.3f} m, not {part.size:.3f} m")
        if self.type == "touch_sensor_stuck":
            return self._done(f"touch sensors stuck reading {int(p['value'])}")
        if self.type == "gripper_jam":
            world.jam_hand()
            return self._done("the fingers are jammed")
        if self.type == "over_close":
            world.hand_offset = -p["dw"]
            return self._done(f"the hand closes {p['dw']} m too far")
        if self.type == "arm_offset":
            world.arm_offset = (p["dx"], p["dy"], p["dz"])
            return self._done(
                f"the arm will end off its frame by ({p['dx']}, {p['dy']}, {p['dz']}) m"
            )
        return None

    def during(self, world: World, at: tuple[int, int | None], progress: float) -> str | None:
        """Called each control period of the step ``at`` (faults act at the
        controller's rate; the monitor looks at every physics step)."""
        if not self.aims_at(at) or self.happened or self.missed:
            return None
        if self.type == "obstacle" and world.move_goal is not None:
            # where the hand's body (not its fingers) would be at the goal
            x, y, z = world.move_goal
            z += self.params["rise"]
            self.body = world.add_obstacle((x, y, z), self.params["size"])
            x, y, z = round(x, 3), round(y, 3), round(z, 3)
            return self._done(f"a {self.params['size']} m block stands at ({x}, {y}, {z})")
        if self.type != "slip":
            return None
        if progress < self.params["at"]:
            return None
        held = world.holding()
        if held is None:  # no grip to loosen: it did not happen (campaigns count it so)
            self.missed = "nothing was held as the slip came: there was no grip to loosen"
            return None
        world.loosen_grip(self.params["force"])
        pybullet.changeDynamics(
            world.parts[held].body,
            -1,
            lateralFriction=self.params["friction"],
            physicsClientId=world.client,
        )
        return self._done(f"grip on {held} loosened to {self.params['force']} N, part oily")

    def finish(self, world: World, at: tuple[int, int | None]) -> None:
        """Called as the step ``at`` ends: one-instruction faults end with it."""
        if not self.aims_at(at):
            return
        if self.type == "over_close":
            world.hand_offset = 0.0
        if self.type == "arm_offset":
            world.arm_offset = (0.0, 0.0, 0.0)
        if self.body is not None:
            world.remove_body(self.body)
            self.body = None

    def filter_touch(self, touching: list[str]) -> list[str]:
        """What the touch sensors report, given what they touch."""
        if self.type != "touch_sensor_stuck" or not self.happened:
            return touching
        return ["left", "right"] if self.params["value"] else []

    def _done(self, effect: str) -> str:
        self.happened = True
        self.effect = effect
        return effect


def parse_fault(
    spec: str,
    kinds: list[str],
    slot_sizes: Sequence[float] = (),
    part_kinds: Sequence[Sequence[str]] | None = None,
    robot: Robot | None = None,
) -> Fault:
    """Parse one fault spec against a program.

    Args:
        spec: ``TYPE[@INDEX][:key=value,...]``; INDEX is ``K`` (instruction K)
            or ``K.P`` (part P of instruction K, one defined by others).
        kinds: For each instruction of the program, in order, its kind
            (``move``, ``hand`` or ``compound``).
        slot_sizes: The size of the part in each feeder slot, slot 1 first.
        part_kinds: For each instruction, the kinds of its parts when they are
            known before a run ([] when not, or when it has none): a part
            beyond them, or of the wrong kind, is refused too.
        robot: The robot it happens to (the default's, when None): a part changed in size
            must still fit its hand.

    Raises:
        FaultSpecError: naming the spec, the key and what is wrong with it.
    """
    m = _SPEC.fullmatch(spec)
    if not m:
        raise FaultSpecError(f"fault {spec!r}: expected TYPE[@INDEX][:key=value,...]")
    name = m["type"]
    ftype = FAULT_TYPES.get(name)
    if ftype is None:
        known = ", ".join(sorted(FAULT_TYPES))
        raise FaultSpecError(f"fault {spec!r}: unknown type {name!r} (known: {known})")
    index, part = _position(spec, ftype, m["index"], kinds, part_kinds)
    params = {key: k.default for key, k in ftype.keys.items()}
    given: set[str] = set()
    for item in [] if m["params"] is None else m["params"].split(","):
        key, sep, value = item.partition("=")
        if not sep:
            raise FaultSpecError(f"fault {spec!r}: expected key=value, found {item!r}")
        if key not in ftype.keys:
            keys = ", ".join(ftype.keys) or "none"
            raise FaultSpecError(f"fault {spec!r}: {name} takes no {key!r} (its keys: {keys})")
        if key in given:
            raise FaultSpecError(f"fault {spec!r}: {key} is given twice")
        given.add(key)
        params[key] = _value(spec, key, value, ftype.keys[key])
    for key, k in ftype.keys.items():  # given or by default
        _in_range(spec, key, params[key], k, len(slot_sizes))
    if "ds" in params:
        _check_size(spec, params, slot_sizes, (robot or describe()).gripper.max_opening)
    return Fault(spec=spec, type=name, index=index, params=params, part=part)


def _position(
    spec: str,
    ftype: FaultType,
    text: str | None,
    kinds: list[str],
    part_kinds: Sequence[Sequence[str]] | None,
) -> tuple[int, int | None]:
    """The instruction (and part) INDEX names."""
    if text is None:
        if ftype.default_index is None:
            raise FaultSpecError(
                f"fault {spec!r}: {ftype.name} needs @INDEX, "
                "the instruction during which it happens"
            )
        return ftype.default_index, None
    m = _INDEX.fullmatch(text)
    if m is None or int(m["instruction"]) < 1 or (m["part"] is not None and int(m["part"]) < 1):
        raise FaultSpecError(
            f"fault {spec!r}: INDEX must be K or K.P, whole numbers from 1, not {text!r}"
        )
    index = int(m["instruction"])
    part = int(m["part"]) if m["part"] is not None else None
    if index > len(kinds):
        raise FaultSpecError(
            f"fault {spec!r}: the program has {len(kinds)} instructions, there is no {index}"
        )
    kind = kinds[index - 1]
    if part is not None and kind != "compound":
        raise FaultSpecError(
            f"fault {spec!r}: instruction {index} is not defined by other instructions: "
            f"it has no part {part}"
        )
    parts = part_kinds[index - 1] if part_kinds is not None and part is not None else ()
    if part is not None and parts:
        if part > len(parts):
            raise FaultSpecError(
                f"fault {spec!r}: instruction {index} is made of {len(parts)} instructions, "
                f"there is no part {part}"
            )
        if ftype.needs is not None and parts[part - 1] != ftype.needs:
            raise FaultSpecError(
                f"fault {spec!r}: {ftype.name} happens during {KIND_NAMES[ftype.needs]} "
                f"instruction; part {part} of instruction {index} is not one"
            )
    if ftype.needs is not None and part is None:
        if kind == "compound":
            raise FaultSpecError(
                f"fault {spec!r}: instruction {index} is defined by other instructions: "
                f"name the part during which {ftype.name} happens, @{index}.P"
            )
        if kind != ftype.needs:
            raise FaultSpecError(
                f"fault {spec!r}: {ftype.name} happens during {KIND_NAMES[ftype.needs]} "
                f"instruction; instruction {index} is not one"
            )
    return index, part


def plain_number(text: str) -> float | None:
    """``text`` as a number written plainly (``-0.01``, ``.5``, ``1e-3``: ASCII digits), or
    None: float() would take ``' 1'``, ``'1_0'``, ``'nan'`` and digits of other scripts."""
    return float(text) if _NUMBER.fullmatch(text) else None


def _value(spec: str, key: str, text: str, k: Key) -> float:
    value = plain_number(text)
    if value is None:
        finite = text.lower().lstrip("+-") in ("nan", "inf", "infinity")
        said = "is not a finite number" if finite else "is not a number"
        raise FaultSpecError(f"fault {spec!r}: {key}={text!r} {said}")
    if not math.isfinite(value):
        raise FaultSpecError(f"fault {spec!r}: {key}={text!r} is not a finite number")
    if k.whole and value != int(value):
        raise FaultSpecError(f"fault {spec!r}: {key}={text!r} must be a whole number")
    return value


def _in_range(spec: str, key: str, value: float, k: Key, slots: int) -> None:
    if k.high is None and slots == 0:
        raise FaultSpecError(f"fault {spec!r}: the program has no feeder, so no {key}")
    low, high = k.range(slots)
    if not low <= value <= high:
        unit = f" {k.unit}" if k.unit else ""
        raise FaultSpecError(
            f"fault {spec!r}: {key}={_num(value)} is out of range: from {_num(k.low)} to "
            f"{_num(high)}{unit}"
        )


def _check_size(
    spec: str, params: dict[str, float], slot_sizes: Sequence[float], opening: float
) -> None:
    """A size variation leaves a part the hand (``opening`` at most) can hold."""
    size = slot_sizes[int(params["slot"]) - 1]
    new = size + params["ds"]
    if not SMALLEST_PART <= new <= opening:
        raise FaultSpecError(
            f"fault {spec!r}: ds={_num(params['ds'])} makes the {_num(size)} m part in slot "
            f"{int(params['slot'])} {_num(round(new, 4))} m; parts are from {SMALLEST_PART} to "
            f"{_num(opening)} m (the hand's opening)"
        )


def _num(v: float) -> str:
    return str(int(v)) if v == int(v) else str(v)
