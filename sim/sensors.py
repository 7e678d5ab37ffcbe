"""The robot's sensors, read into the raw readings the knowledge base interprets.

The readings are what a real cell would give: which finger pads touch
something, the gripper width and the width it is driven to, the grasp
point's position (from the joint encoders, read at every physics step),
and each part's pose from a camera above the table, which takes a frame
every :data:`CAMERA_STEPS` physics steps (30 Hz, as cameras do): between
frames it reports the last one. Measurements carry Gaussian noise of the
sizes below, drawn from the run's seeded generator, so that a run is the
same for the same seed and the knowledge base's tolerances are exercised.
A fault may make a sensor lie (sim.faults); that happens here, in what is
reported, never in the models.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from sim.world import CONTROL_STEPS

if TYPE_CHECKING:
    from sim.faults import Fault
    from sim.world import World

# Standard deviations of the measurement noise (metres, degrees).
WIDTH_NOISE = 0.0002  # finger encoders
ARM_NOISE = 0.0003  # forward kinematics from joint encoders
PART_NOISE = 0.001  # camera localisation
TILT_NOISE = 0.5


SENSORS = ("touching", "parts", "gripper_width", "gripper_target", "arm_position")
NOISE_BLOCK = 4096  # standard normal draws made at a time
CAMERA_STEPS = CONTROL_STEPS  # physics steps between camera frames (1/30 s): at each period's end


class Noise:
    """Measurement noise from a seeded generator: the same seed gives the same
    noise. Draws are made a block at a time (a reading at every physics step
    would otherwise pay for a call into numpy per number)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._block: list[float] = []
        self._next = 0

    def draw(self, sigma: float) -> float:
        if self._next == len(self._block):
            self._block = self._rng.standard_normal(NOISE_BLOCK).tolist()
            self._next = 0
        self._next += 1
        return sigma * self._block[self._next - 1]


class Sensors:
    """The sensors of one cell, read as the monitor reads them.

    Args:
        world: The cell.
        faults: The run's faults (a lying sensor changes what is reported).
        noise: Where the noise comes from; None for exact readings.
    """

    def __init__(
        self, world: World, faults: Iterable[Fault] = (), noise: Noise | None = None
    ) -> None:
        self.world = world
        self.faults = list(faults)
        self._draw = noise.draw if noise is not None else lambda _: 0.0
        self._frame: tuple[int, list[list[Any]]] | None = None  # (step, poses)

    def read(self, sensors: Iterable[str] = SENSORS) -> dict[str, Any]:
        """Read the given sensors (every one by default) once.

        Returns:
            Of those, ``touching`` (finger names), ``gripper_width``,
            ``gripper_target`` (metres), ``arm_position`` ([x, y, z]) and
            ``parts`` ([name, x, y, z, tilt in degrees] for each part, as the
            camera's last frame shows them).
        """
        world, draw = self.world, self._draw
        readings: dict[str, Any] = {}
        for sensor in sensors:
            if sensor == "touching":
                touching = world.finger_contacts()
                for fault in self.faults:
                    touching = fault.filter_touch(touching)
                readings[sensor] = touching
            elif sensor == "gripper_width":
                readings[sensor] = round(world.gripper_width() + draw(WIDTH_NOISE), 5)
            elif sensor == "gripper_target":
                readings[sensor] = round(world.hand_target, 5)
            elif sensor == "arm_position":
                readings[sensor] = [round(v + draw(ARM_NOISE), 5) for v in world.grasp_position()]
            elif sensor == "parts":
                readings[sensor] = [list(pose) for pose in self._camera()]
            else:
                raise ValueError(f"no sensor {sensor!r}: the sensors are {', '.join(SENSORS)}")
        return readings

    def _camera(self) -> list[list[Any]]:
        """The last frame: taken now when none was taken since the last frame time."""
        world, draw = self.world, self._draw
        due = world.steps - world.steps % CAMERA_STEPS
        if self._frame is None or self._frame[0] != due:
            poses = []
            for name in sorted(world.parts):
                (x, y, z), tilt = world.part_pose(name)
                poses.append(
                    [
                        name,
                        round(x + draw(PART_NOISE), 4),
                        round(y + draw(PART_NOISE), 4),
                        round(z + draw(PART_NOISE), 4),
                        round(max(0.0, tilt + draw(TILT_NOISE)), 1),
                    ]
                )
            self._frame = (due, poses)
        return self._frame[1]
