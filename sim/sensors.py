"""The robot's sensors, read into the raw readings the knowledge base interprets.

The readings are what a real cell would give: which finger pads touch
something, the gripper width and the width it is driven to, the grasp
point's position, and each part's pose from a camera above the table. A
fault may make a sensor lie (sim.faults); that happens here, in what is
reported, never in the models.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sim.faults import Fault
    from sim.world import World


def read_sensors(world: World, faults: Iterable[Fault] = ()) -> dict[str, Any]:
    """Read every sensor once.

    Returns:
        ``touching`` (finger names), ``gripper_width``, ``gripper_target``
        (metres), ``arm_position`` ([x, y, z]) and ``parts``
        ([name, x, y, z, tilt in degrees] for each part).
    """
    touching = world.finger_contacts()
    for fault in faults:
        touching = fault.filter_touch(touching)
    parts = []
    for name in sorted(world.parts):
        (x, y, z), tilt = world.part_pose(name)
        parts.append([name, round(x, 4), round(y, 4), round(z, 4), round(tilt, 1)])
    return {
        "touching": touching,
        "gripper_width": round(world.gripper_width(), 5),
        "gripper_target": round(world.hand_target, 5),
        "arm_position": [round(v, 5) for v in world.grasp_position()],
        "parts": parts,
    }
