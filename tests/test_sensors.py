"""The sensors of the simulated cell, read from real PyBullet physics."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from reprise.sim.faults import parse_fault
from reprise.sim.layout import Layout
from reprise.sim.sensors import Sensors
from reprise.sim.world import World

CUBE = 0.05
PICK = (0.45, -0.2, CUBE / 2)
LAYOUT = Layout(parts=(("cube1", PICK, CUBE, 1),), fixtures=(("fixture", (0.45, 0.25, 0.01)),))


def finish(motion: Iterator[float]) -> None:
    for _ in motion:
        pass


@pytest.fixture
def world() -> Iterator[World]:
    w = World(LAYOUT)
    w.setup()
    yield w
    w.shutdown()


def grasp(world: World) -> None:
    x, y, z = PICK
    finish(world.move((x, y, z + 0.12), directly=False))
    finish(world.set_hand(0.08, grip=False))
    finish(world.move(PICK, directly=True))
    finish(world.set_hand(CUBE, grip=True))


def test_arm_goes_where_it_is_sent(world: World) -> None:
    finish(world.move((0.5, 0.1, 0.2), directly=False))
    x, y, z = Sensors(world).read()["arm_position"]
    assert abs(x - 0.5) < 0.001 and abs(y - 0.1) < 0.001 and abs(z - 0.2) < 0.001


def test_directly_follows_a_straight_line(world: World) -> None:
    finish(world.move((0.45, 0.0, 0.3), directly=False))
    deviations = []
    for _ in world.move((0.45, 0.0, 0.1), directly=True):
        x, y, _z = world.grasp_position()
        deviations.append(max(abs(x - 0.45), abs(y)))
    assert max(deviations) < 0.005


def test_open_hand_touches_nothing(world: World) -> None:
    r = Sensors(world).read()
    assert r["touching"] == []
    assert r["gripper_width"] == pytest.approx(0.08, abs=0.001)
    assert r["parts"][0][0] == "cube1"
    assert r["parts"][0][4] < 1.0  # upright


def test_grasp_is_felt_by_both_fingers_and_the_width(world: World) -> None:
    grasp(world)
    r = Sensors(world).read()
    assert r["touching"] == ["left", "right"]
    assert r["gripper_width"] == pytest.approx(CUBE, abs=0.002)
    assert r["gripper_target"] == pytest.approx(CUBE - 0.01)  # squeezing: driven past the part
    finish(world.move((0.45, 0.0, 0.2), directly=False))
    assert world.holding() == "cube1"
    assert Sensors(world).read()["parts"][0][3] > 0.15  # carried up with the hand


def test_closing_on_nothing_reaches_the_target(world: World) -> None:
    finish(world.move((0.3, 0.2, 0.2), directly=False))
    finish(world.set_hand(CUBE, grip=True))
    r = Sensors(world).read()
    assert r["touching"] == []
    assert r["gripper_width"] == pytest.approx(r["gripper_target"], abs=0.001)


def test_stuck_touch_sensor_lies_while_the_width_tells_the_truth(world: World) -> None:
    stuck = parse_fault("touch_sensor_stuck@1", ["hand"], [])
    stuck.start(world, (1, None), "hand")
    grasp(world)
    r = Sensors(world, [stuck]).read()
    assert world.finger_contacts() == ["left", "right"]  # the fingers do touch
    assert r["touching"] == []  # the sensor says they do not
    assert r["gripper_width"] > r["gripper_target"] + 0.005
