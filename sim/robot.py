"""Robot descriptions: what the simulator knows of an arm and its gripper, as data.

A robot is one TOML file under ``sim/robots/`` (``panda.toml`` and
``xarm6.toml`` explain every key between them): the model file from
``pybullet_data``, the arm's joints and tool link by their names in the
model, the gripper's kind and joints, the links that carry the touch
sensors, the largest opening, the base's footprint, the home pose and the
speeds. Nothing else in Reprise names a robot: the cell (:mod:`sim.world`)
builds whichever it is given, the checks (:mod:`sim.cell`) ask its inverse
kinematics, and the knowledge base is told what its rules need of it
(:meth:`Robot.facts`) when a run starts.

Two kinds of gripper:

- ``parallel``: fingers on prismatic joints, each driven to half the
  opening (the Panda's hand).
- ``linkage``: fingers on a linkage driven by one joint, the others held
  to it by gear constraints (``gears``: the model's mimic joints, which
  PyBullet does not follow by itself; their loops closed by ``loops``), and
  the opening a measured function of the drive angle (``opening``: a table
  of drive angle and opening).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import cache, cached_property
from pathlib import Path
from typing import Any

import numpy as np

from reprise.bridge.errors import RepriseError

ROBOTS_DIR = Path(__file__).with_name("robots")
DEFAULT_ROBOT = "panda"
GRIPPER_KINDS = ("parallel", "linkage")


@dataclass(frozen=True)
class Gripper:
    kind: str
    joints: tuple[str, ...]  # the joints the motors drive (parallel: left, right; linkage: one)
    touch_links: tuple[str, str]  # left, right
    max_opening: float  # m
    force: float  # the motors' force: N per finger, or N m of the drive joint
    grip_force: float  # N the pads squeeze a part with, driven at force
    squeeze: float  # m: closing on a part drives this much past it
    finger_depth: float  # m the pads reach below the tool link, hand down
    # joints held in step by PyBullet gear constraints: (joint, other, ratio), each meaning
    # joint + ratio * other = 0 (-1: they move alike), with at most gear_force
    gears: tuple[tuple[str, str, float], ...] = ()
    gear_force: float = 0.0
    # points of two links pinned together (a linkage's loops): (link, xyz, link, xyz)
    loops: tuple[tuple[str, tuple[float, ...], str, tuple[float, ...]], ...] = ()
    loop_force: float = 0.0
    no_contact: tuple[str, ...] = ()  # links that collide with nothing
    friction_anchor: bool = False  # on the pads and the parts: static friction that holds
    opening: tuple[tuple[float, float], ...] = ()  # linkage: (drive angle, opening m)

    def joint_targets(self, opening: float) -> list[float]:
        """The driven joints' positions for ``opening`` (m, within 0 .. max_opening)."""
        if self.kind == "parallel":
            return [opening / 2] * len(self.joints)
        angles, openings = self._by_opening
        return [float(np.interp(opening, openings, angles))]

    def opening_of(self, positions: list[float]) -> float:
        """The opening (m) of the driven joints at ``positions``."""
        if self.kind == "parallel":
            return float(sum(positions))
        angles, openings = self._by_angle
        return float(np.interp(positions[0], angles, openings))

    def finger_speed(self, positions: list[float], speeds: list[float]) -> float:
        """How fast (m/s) the fastest finger moves, the driven joints at ``positions``
        moving at ``speeds`` (each finger of a linkage moves half the opening)."""
        if self.kind == "parallel":
            return max(abs(v) for v in speeds)
        step = 0.01
        slope = (self.opening_of([positions[0] + step]) - self.opening_of([positions[0]])) / step
        return abs(slope * speeds[0]) / 2

    # The opening table's angles and openings, in increasing order of one of them (np.interp
    # wants it so), made once: the width is read at every physics step.
    @cached_property
    def _by_opening(self) -> tuple[np.ndarray, np.ndarray]:
        return _columns(sorted(self.opening, key=lambda r: r[1]))

    @cached_property
    def _by_angle(self) -> tuple[np.ndarray, np.ndarray]:
        return _columns(sorted(self.opening))


def _columns(rows: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    return np.array([a for a, _ in rows]), np.array([w for _, w in rows])


@dataclass(frozen=True)
class Robot:
    """One robot, as its description file says.

    Attributes:
        name: What users call it (``--robot``, ``ROBOT``, ``GET /robots``).
        title: Its maker's name for it.
        model: The model file, in ``pybullet_data``.
        joints: The arm's joints, base first.
        forces, lower, upper, home: Per arm joint: the motor force, the range inverse
            kinematics keeps to, the parked pose.
        tool_link: The link the arm moves (between the finger pads, or with them at
            ``tool_offset`` in its frame: the grasp point).
        hand_down: The tool link's roll, pitch and yaw when the hand points down.
        joint_speed: rad/s of the joint that moves most in a joint-space move.
        cartesian_speed: m/s along a straight path.
        reach: m, the maker's figure (what ``GET /robots`` says; the checks solve the
            inverse kinematics).
        base_radius, base_height: The robot's own body around the base's axis.
        gripper: The hand.
    """

    name: str
    title: str
    model: str
    joints: tuple[str, ...]
    forces: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    home: tuple[float, ...]
    tool_link: str
    tool_offset: tuple[float, float, float]
    hand_down: tuple[float, float, float]
    joint_speed: float
    cartesian_speed: float
    reach: float
    base_radius: float
    base_height: float
    gripper: Gripper

    def facts(self) -> dict[str, float]:
        """What the knowledge base's rules need of this robot (kb_world:robot_quantity/2)."""
        return {"max_hand_opening": self.gripper.max_opening}

    def summary(self) -> dict[str, Any]:
        """What ``GET /robots`` says of it."""
        return {
            "name": self.name,
            "title": self.title,
            "model": self.model,
            "arm_joints": len(self.joints),
            "gripper": self.gripper.kind,
            "max_opening": self.gripper.max_opening,
            "reach": self.reach,
        }


def robot_names() -> list[str]:
    """Every robot there is a description of, the default first."""
    names = sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))
    return sorted(names, key=lambda n: n != DEFAULT_ROBOT)


@cache
def describe(name: str = DEFAULT_ROBOT) -> Robot:
    """The robot called ``name``.

    Raises:
        RepriseError: no description of it, or a description that is not right (naming
            the file and the key).
    """
    names = robot_names()
    if name not in names:
        raise RepriseError(f"no robot {name!r}: the robots are {', '.join(names)}")
    path = ROBOTS_DIR / f"{name}.toml"
    with path.open("rb") as f:
        data = tomllib.load(f)
    try:
        return _parse(data)
    except (KeyError, TypeError, ValueError) as e:
        raise RepriseError(f"{path.name}: {e}") from None


def _parse(data: dict[str, Any]) -> Robot:
    arm, hand = data["arm"], data["gripper"]
    joints = tuple(str(j) for j in arm["joints"])
    per_joint = {k: tuple(float(v) for v in arm[k]) for k in ("forces", "lower", "upper", "home")}
    for key, values in per_joint.items():
        if len(values) != len(joints):
            raise ValueError(f"arm.{key} has {len(values)} values for {len(joints)} joints")
    kind = str(hand["kind"])
    if kind not in GRIPPER_KINDS:
        raise ValueError(f"gripper.kind {kind!r}: expected one of {', '.join(GRIPPER_KINDS)}")
    gripper = Gripper(
        kind=kind,
        joints=tuple(str(j) for j in hand["joints"]),
        touch_links=(str(hand["touch_links"][0]), str(hand["touch_links"][1])),
        max_opening=float(hand["max_opening"]),
        force=float(hand["force"]),
        grip_force=float(hand["grip_force"]),
        squeeze=float(hand["squeeze"]),
        finger_depth=float(hand["finger_depth"]),
        opening=tuple((float(a), float(w)) for a, w in hand.get("opening", ())),
        gears=tuple((str(a), str(b), float(r)) for a, b, r in hand.get("gears", ())),
        gear_force=float(hand.get("gear_force", 0.0)),
        loops=tuple(
            (str(a), tuple(float(v) for v in pa), str(b), tuple(float(v) for v in pb))
            for a, pa, b, pb in hand.get("loops", ())
        ),
        loop_force=float(hand.get("loop_force", 0.0)),
        no_contact=tuple(str(link) for link in hand.get("no_contact", ())),
        friction_anchor=bool(hand.get("friction_anchor", False)),
    )
    if kind == "linkage" and (len(gripper.joints) != 1 or len(gripper.opening) < 2):
        raise ValueError("a linkage gripper has one driven joint and an opening table")
    roll, pitch, yaw = (float(v) for v in arm["hand_down"])
    return Robot(
        name=str(data["name"]),
        title=str(data["title"]),
        model=str(data["model"]),
        joints=joints,
        forces=per_joint["forces"],
        lower=per_joint["lower"],
        upper=per_joint["upper"],
        home=per_joint["home"],
        tool_link=str(arm["tool_link"]),
        tool_offset=_xyz(arm.get("tool_offset", (0.0, 0.0, 0.0))),
        hand_down=(roll, pitch, yaw),
        joint_speed=float(arm["joint_speed"]),
        cartesian_speed=float(arm["cartesian_speed"]),
        reach=float(arm["reach"]),
        base_radius=float(arm["base_radius"]),
        base_height=float(arm["base_height"]),
        gripper=gripper,
    )


def _xyz(v: Any) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in v)
    return (x, y, z)


@dataclass(frozen=True)
class Indices:
    """A robot's joints and links by their index in one loaded body."""

    arm: tuple[int, ...]
    tool: int
    gripper: tuple[int, ...]
    touch: tuple[int, int]  # left, right
    gears: tuple[tuple[int, int, float], ...]  # gripper.gears by index
    loops: tuple[tuple[int, tuple[float, ...], int, tuple[float, ...]], ...]
    no_contact: tuple[int, ...]


def indices(robot: Robot, pybullet: Any, body: int, client: int) -> Indices:
    """Look up ``robot``'s joint and link names in the loaded ``body``.

    Raises:
        RepriseError: a name the model does not have.
    """
    joints: dict[str, int] = {}
    links: dict[str, int] = {}
    for j in range(pybullet.getNumJoints(body, physicsClientId=client)):
        info = pybullet.getJointInfo(body, j, physicsClientId=client)
        joints[info[1].decode()] = j
        links[info[12].decode()] = j  # a link's index is its parent joint's

    def find(names: dict[str, int], name: str, what: str) -> int:
        if name not in names:
            raise RepriseError(f"robot {robot.name}: {robot.model} has no {what} {name!r}")
        return names[name]

    g = robot.gripper
    return Indices(
        arm=tuple(find(joints, j, "joint") for j in robot.joints),
        tool=find(links, robot.tool_link, "link"),
        gripper=tuple(find(joints, j, "joint") for j in g.joints),
        touch=(find(links, g.touch_links[0], "link"), find(links, g.touch_links[1], "link")),
        gears=tuple((find(joints, a, "joint"), find(joints, b, "joint"), r) for a, b, r in g.gears),
        loops=tuple(
            (find(links, a, "link"), pa, find(links, b, "link"), pb) for a, pa, b, pb in g.loops
        ),
        no_contact=tuple(find(links, link, "link") for link in g.no_contact),
    )


def hand_down(robot: Robot, pybullet: Any) -> tuple[float, float, float, float]:
    """The tool link's orientation, hand pointing down, as a quaternion."""
    x, y, z, w = pybullet.getQuaternionFromEuler(list(robot.hand_down))
    return (float(x), float(y), float(z), float(w))
