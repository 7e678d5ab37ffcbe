"""The cell's camera: pictures of a :class:`~sim.world.World` from PyBullet's CPU renderer.

PyBullet's TinyRenderer needs no display and no GPU, so pictures come out
the same on any machine. A picture is a PNG (8-bit RGB), encoded here with
zlib: nothing beyond what the simulator already needs.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from reprise.sim.physics import pybullet
from reprise.sim.world import World

WIDTH, HEIGHT = 480, 320  # pixels
# Looking at the work area (feeders and fixtures) from the robot's left, above the table.
TARGET = (0.42, 0.02, 0.18)
DISTANCE = 1.3  # m
YAW, PITCH = 55.0, -30.0  # degrees
FIELD_OF_VIEW = 55.0  # degrees, vertical
NEAR, FAR = 0.05, 5.0


def picture(world: World, width: int = WIDTH, height: int = HEIGHT) -> bytes:
    """The cell as the camera sees it now, as PNG bytes."""
    view = pybullet.computeViewMatrixFromYawPitchRoll(
        TARGET, DISTANCE, YAW, PITCH, 0.0, 2, physicsClientId=world.client
    )
    projection = pybullet.computeProjectionMatrixFOV(
        FIELD_OF_VIEW, width / height, NEAR, FAR, physicsClientId=world.client
    )
    _, _, rgba, _, _ = pybullet.getCameraImage(
        width,
        height,
        view,
        projection,
        renderer=pybullet.ER_TINY_RENDERER,
        flags=pybullet.ER_NO_SEGMENTATION_MASK,
        physicsClientId=world.client,
    )
    pixels = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
    return png(pixels)


def png(rgb: np.ndarray) -> bytes:
    """An (height, width, 3) uint8 array as a PNG file."""
    height, width, _ = rgb.shape
    rows = np.hstack([np.zeros((height, 1), np.uint8), rgb.reshape(height, width * 3)])

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + chunk(b"IEND", b"")
    )
