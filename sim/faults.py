"""Faults that happen to the robot and its world, in the physics.

A fault is written ``TYPE[@INDEX][:key=value,...]``: ``slip@6``,
``arm_offset@3:dx=0.004``. INDEX is the 1-based index of the program
instruction during which it happens. Every fault acts on the simulation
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

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from sim.physics import pybullet

if TYPE_CHECKING:
    from sim.world import World


class FaultSpecError(ValueError):
    """A fault spec that cannot be understood; the message says what and where."""


@dataclass(frozen=True)
class FaultType:
    name: str
    params: Mapping[str, float]  # the keys it takes, with their defaults
    needs: str | None = None  # the instruction kind INDEX must name, if any
    default_index: int | None = None  # INDEX when the spec leaves it out


FAULT_TYPES: dict[str, FaultType] = {
    t.name: t
    for t in (
        FaultType("slip", {"force": 0.5, "friction": 0.2, "at": 0.3}, needs="move"),
        FaultType("missing_part", {"slot": 1}, default_index=1),
        FaultType("displaced_part", {"slot": 1, "dx": 0.04, "dy": 0.0}, default_index=1),
        FaultType("size_variation", {"slot": 1, "ds": 0.006}, default_index=1),
        FaultType("arm_offset", {"dx": 0.008, "dy": 0.0, "dz": 0.0}, needs="move"),
        FaultType("obstacle", {"size": 0.06, "rise": 0.09}, needs="move"),
        FaultType("over_close", {"dw": 0.03}, needs="hand"),
        FaultType("touch_sensor_stuck", {"value": 0}, default_index=1),
        FaultType("gripper_jam", {}, default_index=1),
    )
}

_SPEC = re.compile(r"^(?P<type>[a-z_]+)(?:@(?P<index>[^:]*))?(?::(?P<params>.*))?$")


@dataclass
class Fault:
    """One fault of a run, parsed from its spec."""

    spec: str
    type: str
    index: int
    params: dict[str, float]
    happened: bool = False
    effect: str = ""
    body: int | None = None  # what the fault put into the world, while it is there
    _saved: dict[str, float] = field(default_factory=dict, repr=False)

    # -- how each type acts ---------------------------------------------

    def start(self, world: World, index: int) -> str | None:
        """Called as instruction ``index`` starts; returns what happened, if anything."""
        if index != self.index or self.happened:
            return None
        p = self.params
        if self.type in ("missing_part", "displaced_part", "size_variation"):
            part = world.feeder_part(int(p["slot"]))
            if part is None:
                return self._done(f"no part in feeder slot {int(p['slot'])}: nothing to change")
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

    def during(self, world: World, index: int, progress: float) -> str | None:
        """Called each control period of instruction ``index``."""
        if index != self.index or self.happened:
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
        if held is None:
            return self._done("nothing was held: the slip had no effect")
        world.loosen_grip(self.params["force"])
        pybullet.changeDynamics(
            world.parts[held].body,
            -1,
            lateralFriction=self.params["friction"],
            physicsClientId=world.client,
        )
        return self._done(f"grip on {held} loosened to {self.params['force']} N, part oily")

    def finish(self, world: World, index: int) -> None:
        """Called as instruction ``index`` ends: one-instruction faults end with it."""
        if index != self.index:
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


def parse_fault(spec: str, kinds: list[str]) -> Fault:
    """Parse one fault spec against a program whose instructions are of ``kinds``.

    Args:
        spec: ``TYPE[@INDEX][:key=value,...]``.
        kinds: For each instruction of the program, in order, its kind
            (``move``, ``hand`` or another).

    Raises:
        FaultSpecError: naming the spec and what is wrong with it.
    """
    m = _SPEC.match(spec.strip())
    if not m:
        raise FaultSpecError(f"fault {spec!r}: expected TYPE[@INDEX][:key=value,...]")
    name = m["type"]
    ftype = FAULT_TYPES.get(name)
    if ftype is None:
        known = ", ".join(sorted(FAULT_TYPES))
        raise FaultSpecError(f"fault {spec!r}: unknown type {name!r} (known: {known})")
    if m["index"] is None:
        if ftype.default_index is None:
            raise FaultSpecError(
                f"fault {spec!r}: {name} needs @INDEX, the instruction during which it happens"
            )
        index = ftype.default_index
    else:
        if not m["index"].isdigit() or int(m["index"]) < 1:
            raise FaultSpecError(
                f"fault {spec!r}: INDEX must be a whole number from 1, not {m['index']!r}"
            )
        index = int(m["index"])
    if index > len(kinds):
        raise FaultSpecError(
            f"fault {spec!r}: the program has {len(kinds)} instructions, there is no {index}"
        )
    if ftype.needs is not None and kinds[index - 1] != ftype.needs:
        what = {"move": "a MOVE", "hand": "an OPEN or CLOSE HAND"}[ftype.needs]
        raise FaultSpecError(
            f"fault {spec!r}: {name} happens during {what} instruction; "
            f"instruction {index} is not one"
        )
    params = dict(ftype.params)
    for item in (m["params"] or "").split(","):
        if not item.strip():
            continue
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep:
            raise FaultSpecError(f"fault {spec!r}: expected key=value, found {item.strip()!r}")
        if key not in ftype.params:
            keys = ", ".join(ftype.params) or "none"
            raise FaultSpecError(f"fault {spec!r}: {name} takes no {key!r} (its keys: {keys})")
        try:
            params[key] = float(value)
        except ValueError:
            raise FaultSpecError(f"fault {spec!r}: {key}={value!r} is not a number") from None
    return Fault(spec=spec, type=name, index=index, params=params)
