"""Where a meaning must be written on two sides of a boundary no import crosses (the physics
below the knowledge base, the dashboard's JavaScript beside the service), the two agree: a
change to one side alone fails here."""

from __future__ import annotations

import re

import pytest

from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.runtime.events import EVENT_TYPES
from reprise.bridge.runtime.monitor import MONITOR_MODES
from reprise.sim import cell, world
from tests.conftest import ROOT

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
