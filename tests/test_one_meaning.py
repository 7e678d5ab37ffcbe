"""Where a meaning must be written on two sides of a boundary no import crosses (the physics
below the knowledge base, the dashboard's JavaScript beside the service), the two agree: a
change to one side alone fails here."""

from __future__ import annotations

import re
import tomllib

import pytest

from reprise.bridge.errors import ProgramError, RepriseError
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import parse_program
from reprise.bridge.runtime.events import EVENT_TYPES
from reprise.bridge.runtime.monitor import MONITOR_MODES
from reprise.sim import cell, world
from reprise.sim import robot as robot_module
from reprise.sim.robot import describe, robot_names
from tests.conftest import EXAMPLE, ROOT

UI = ROOT / "server" / "dashboard" / "ui"


@pytest.mark.parametrize(
    ("constant", "setting"),
    [
        (world.SLOT_TOLERANCE, "feeder_slot_tolerance"),
        (cell.SLOT_TOLERANCE, "feeder_slot_tolerance"),
    ],
)
def test_the_physics_numbers_are_the_knowledge_bases(
    kb: KnowledgeBase, constant: float, setting: str
) -> None:
    assert constant == kb.setting(setting)


def test_the_dashboard_says_every_event_of_the_schema_and_no_other() -> None:
    words = (UI / "run-words.js").read_text()
    summary = words[words.index("export const SUMMARY = {") : words.index("\n};")]
    assert set(re.findall(r"^  (\w+):", summary, re.M)) == set(EVENT_TYPES)
    assert set(re.findall(r'case "(\w+)":', words)) <= set(EVENT_TYPES)


def test_the_dashboard_offers_the_monitor_modes_there_are() -> None:
    for page in ("page-runs.js", "page-campaigns.js"):
        offered = re.findall(r"\[((?:\"\w+\",? ?)+)\]\.map\(\(m\)", (UI / page).read_text())
        assert offered, page
        for modes in offered:
            assert set(re.findall(r'"(\w+)"', modes)) <= {*MONITOR_MODES, "all"}, page
            assert set(MONITOR_MODES) <= set(re.findall(r'"(\w+)"', modes)), page


def test_the_knowledge_base_names_no_robot() -> None:
    # what the rules need of a robot its description declares as a run starts
    # (kb_world:robot_quantity/2); a name in kb/ would be knowledge of one robot
    words = set()
    for name in robot_names():
        robot = describe(name)
        words |= {name, robot.model.split("/")[0]}
        words |= {w for w in re.split(r"\W+", robot.title) if len(w) > 2 and not w.isdigit()}
    assert {"panda", "xarm6"} <= words
    for path in sorted((ROOT / "kb").glob("*.pl*")):
        text = path.read_text().lower()
        hits = [w for w in words if re.search(rf"\b{re.escape(w.lower())}", text)]
        assert not hits, (path.name, hits)


@pytest.mark.parametrize("name", robot_names())
def test_what_the_rules_need_of_a_robot_is_its_descriptions(kb: KnowledgeBase, name: str) -> None:
    robot = describe(name)
    source = EXAMPLE.read_text().replace(
        "OPEN HAND TO 0.08", f"OPEN HAND TO {robot.gripper.max_opening}"
    )
    program = parse_program(source, kb, robot)  # the widest its hand opens is in range
    assert f"OPEN HAND TO {robot.gripper.max_opening}" in program.texts
    wider = round(robot.gripper.max_opening + 0.002, 4)
    with pytest.raises(
        ProgramError, match=f"the hand opens from 0 to {robot.gripper.max_opening} m"
    ):
        parse_program(
            source.replace(f"OPEN HAND TO {robot.gripper.max_opening}", f"OPEN HAND TO {wider}"),
            kb,
            robot,
        )


def test_a_description_that_is_not_right_says_what() -> None:
    with pytest.raises(RepriseError, match="no robot 'ur5': the robots are panda, xarm6"):
        describe("ur5")
    data = tomllib.loads((ROOT / "sim" / "robots" / "xarm6.toml").read_text())
    del data["gripper"]["opening"]
    with pytest.raises(ValueError, match="one driven joint and an opening table"):
        robot_module._parse(data)
    data = tomllib.loads((ROOT / "sim" / "robots" / "panda.toml").read_text())
    data["arm"]["home"] = data["arm"]["home"][:3]
    with pytest.raises(ValueError, match=r"arm\.home has 3 values for 7 joints"):
        robot_module._parse(data)
