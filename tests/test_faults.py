"""Every fault type happens in the physics (PyBullet), never in a model."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from reprise.sim.faults import Fault, parse_fault
from reprise.sim.layout import Layout
from reprise.sim.world import FLOOR_DEPTH, World

CUBE = 0.05
SLOTS = [(0.45, -0.2, CUBE / 2), (0.55, -0.2, CUBE / 2)]
LAYOUT = Layout(
    parts=tuple((f"cube{k + 1}", p, CUBE, k + 1) for k, p in enumerate(SLOTS)),
    fixtures=(("fixture", (0.45, 0.25, 0.01)),),
)
KINDS = ["move", "hand", "move", "hand", "move", "move"]


@pytest.fixture
def world() -> Iterator[World]:
    w = World(LAYOUT)
    w.setup()
    yield w
    w.shutdown()


def finish(
    motion: Iterator[float], fault: Fault | None = None, world: World | None = None, index: int = 0
) -> None:
    for progress in motion:
        if fault is not None and world is not None:
            fault.during(world, (index, None), progress)


def pick(world: World) -> None:
    x, y, z = SLOTS[0]
    finish(world.move((x, y, z + 0.12), directly=False))
    finish(world.set_hand(0.08, grip=False))
    finish(world.move(SLOTS[0], directly=True))
    finish(world.set_hand(CUBE, grip=True))
    finish(world.move((x, y, z + 0.12), directly=True))


def test_slip_drops_the_part_during_the_move(world: World) -> None:
    pick(world)
    assert world.holding() == "cube1"
    slip = parse_fault("slip@6", KINDS, [CUBE, CUBE])
    finish(world.move((0.45, 0.25, 0.2), directly=False), slip, world, 6)
    assert slip.happened
    assert world.holding() is None
    (_, _, z), _ = world.part_pose("cube1")
    assert z < 0.05  # on the table, not in the hand


def test_slip_without_a_held_part_does_nothing(world: World) -> None:
    slip = parse_fault("slip@1", KINDS, [CUBE, CUBE])
    finish(world.move((0.45, 0.0, 0.3), directly=False), slip, world, 1)
    assert not slip.happened and "nothing was held" in str(slip.missed)


def test_missing_part_is_gone_from_the_world(world: World) -> None:
    fault = parse_fault("missing_part:slot=1", KINDS, [CUBE, CUBE])
    fault.start(world, (1, None), "move")
    assert "cube1" not in world.parts
    assert world.feeder_part(2) is not None


def test_displaced_part_is_knocked_aside(world: World) -> None:
    parse_fault("displaced_part@1:dx=0.04", KINDS, [CUBE, CUBE]).start(world, (1, None), "move")
    (x, y, _), _ = world.part_pose("cube1")
    assert x == pytest.approx(0.49, abs=1e-3) and y == pytest.approx(-0.2, abs=1e-3)


def test_size_variation_makes_a_bigger_part(world: World) -> None:
    parse_fault("size_variation:ds=0.006", KINDS, [CUBE, CUBE]).start(world, (1, None), "move")
    pick(world)
    assert world.parts["cube1"].size == pytest.approx(0.056)
    assert world.gripper_width() == pytest.approx(0.056, abs=0.002)


def test_arm_offset_leaves_the_arm_off_its_frame(world: World) -> None:
    fault = parse_fault("arm_offset@1:dx=0.008", ["move"], [CUBE, CUBE])
    fault.start(world, (1, None), "move")
    finish(world.move((0.45, 0.0, 0.3), directly=False))
    fault.finish(world, (1, None))
    x, _, _ = world.grasp_position()
    assert x == pytest.approx(0.458, abs=0.001)
    finish(world.move((0.45, 0.0, 0.3), directly=True))  # the fault is over
    assert world.grasp_position()[0] == pytest.approx(0.45, abs=0.001)


def test_obstacle_leaves_the_arm_short_and_is_taken_away(world: World) -> None:
    fault = parse_fault("obstacle@1", ["move"], [CUBE, CUBE])
    goal = (0.45, 0.0, 0.3)
    finish(world.move(goal, directly=False), fault, world, 1)
    assert fault.body is not None
    x, y, z = world.grasp_position()
    assert ((x - goal[0]) ** 2 + (y - goal[1]) ** 2 + (z - goal[2]) ** 2) ** 0.5 > 0.02
    fault.finish(world, (1, None))
    assert fault.body is None
    finish(world.move(goal, directly=False))
    assert world.grasp_position() == pytest.approx(goal, abs=0.001)


def test_over_close_closes_the_hand_further(world: World) -> None:
    fault = parse_fault("over_close@2", KINDS, [CUBE, CUBE])
    fault.start(world, (2, None), "hand")
    finish(world.set_hand(0.08, grip=False))
    fault.finish(world, (2, None))
    assert world.gripper_width() == pytest.approx(0.05, abs=0.001)
    finish(world.set_hand(0.08, grip=False))
    assert world.gripper_width() == pytest.approx(0.08, abs=0.001)


def test_gripper_jam_stops_the_fingers(world: World) -> None:
    parse_fault("gripper_jam@1", KINDS, [CUBE, CUBE]).start(world, (1, None), "move")
    before = world.gripper_width()
    finish(world.set_hand(0.02, grip=True))
    assert world.gripper_width() == pytest.approx(before, abs=0.001)


def test_touch_sensor_stuck_changes_only_what_is_reported(world: World) -> None:
    fault = parse_fault("touch_sensor_stuck:value=1", KINDS, [CUBE, CUBE])
    assert fault.filter_touch([]) == []  # not yet happened
    fault.start(world, (1, None), "move")
    assert fault.filter_touch([]) == ["left", "right"]
    assert world.finger_contacts() == []


def test_same_seed_same_physics() -> None:
    positions = []
    for _ in range(2):
        w = World(LAYOUT)
        w.setup()
        pick(w)
        slip = parse_fault("slip@6", KINDS, [CUBE, CUBE])
        finish(w.move((0.45, 0.25, 0.2), directly=False), slip, w, 6)
        positions.append(w.part_pose("cube1"))
        w.shutdown()
    assert positions[0] == positions[1]


def test_a_part_that_falls_off_the_table_lands_on_the_floor(world: World) -> None:
    # it fell for ever (z = -633 m) before the cell had a floor
    world.add_part("cube1", (0.3, 0.81, 0.2), CUBE, None)  # just past the table's edge
    finish(world.rest(3.0))
    (_, _, z), _ = world.part_pose("cube1")
    assert z == pytest.approx(-FLOOR_DEPTH + CUBE / 2, abs=0.005)
    assert world.on_floor("cube1") and not world.on_floor("cube2")
