"""The robot's sensors, read into the raw readings the knowledge base interprets.

The readings are what a real cell would give: which finger pads touch
something, the gripper width and the width it is driven to, the grasp
point's position, and each part's pose from a camera above the table.
Measurements carry Gaussian noise of the sizes below, drawn from the run's
seeded generator, so that a run is the same for the same seed and the
knowledge base's tolerances are exercised. A fault may make a sensor lie
(sim.faults); that happens here, in what is reported, never in the models.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from sim.faults import Fault
    from sim.world import World

# Standard deviations of the measurement noise (metres, degrees).
WIDTH_NOISE = 0.0002  # finger encoders
ARM_NOISE = 0.0003  # forward kinematics from joint encoders
PART_NOISE = 0.001  # camera localisation
TILT_NOISE = 0.5


SENSORS = ("touching", "parts", "gripper_width", "gripper_target", "arm_position")


def read_sensors(
    world: World,
    faults: Iterable[Fault] = (),
    rng: np.random.Generator | None = None,
    sensors: Iterable[str] = SENSORS,
) -> dict[str, Any]:
    """Read the given sensors (every one by default) once.

    Args:
        world: The cell.
        faults: The run's faults (a lying sensor changes what is reported).
        rng: Where the noise comes from; None for exact readings.
        sensors: Which of :data:`SENSORS` to read.

    Returns:
        Of those, ``touching`` (finger names), ``gripper_width``,
        ``gripper_target`` (metres), ``arm_position`` ([x, y, z]) and ``parts``
        ([name, x, y, z, tilt in degrees] for each part).
    """

    def noisy(value: float, sigma: float) -> float:
        return value + float(rng.normal(0.0, sigma)) if rng is not None else value

    readings: dict[str, Any] = {}
    for sensor in sensors:
        if sensor == "touching":
            touching = world.finger_contacts()
            for fault in faults:
                touching = fault.filter_touch(touching)
            readings[sensor] = touching
        elif sensor == "gripper_width":
            readings[sensor] = round(noisy(world.gripper_width(), WIDTH_NOISE), 5)
        elif sensor == "gripper_target":
            readings[sensor] = round(world.hand_target, 5)
        elif sensor == "arm_position":
            readings[sensor] = [round(noisy(v, ARM_NOISE), 5) for v in world.grasp_position()]
        elif sensor == "parts":
            parts = []
            for name in sorted(world.parts):
                (x, y, z), tilt = world.part_pose(name)
                xyz = [round(noisy(v, PART_NOISE), 4) for v in (x, y, z)]
                parts.append([name, *xyz, round(max(0.0, noisy(tilt, TILT_NOISE)), 1)])
            readings[sensor] = parts
        else:
            raise ValueError(f"no sensor {sensor!r}: the sensors are {', '.join(SENSORS)}")
    return readings
