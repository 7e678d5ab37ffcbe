"""No silent failures, over cells of other geometry than the example: each layout with each
fault type where it strikes, judged by the simulator's ground truth. A run may complete or
stop safely; one that says ``completed`` while a fixture the program fills is empty fails.

The full crossing (every fault at every instruction it can strike, several seeds) is
``bench/layouts.py``; its totals are in the README.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bridge.kb import KnowledgeBase
from bridge.language import Program, parse_program
from bridge.monitor import Monitor, RunResult
from sim.faults import FAULT_TYPES
from tests.conftest import EXAMPLE, ROOT

LAYOUTS = [EXAMPLE, *sorted((ROOT / "examples" / "layouts").glob("*.rp"))]


def strike_at(program: Program, fault: str) -> int:
    """Where a fault of this type strikes hardest: the carry (the move after the first
    grasp and lift) for the moves, the first grasp for the hand, else the start."""
    needs = FAULT_TYPES[fault].needs
    grasp = program.kinds.index("hand", program.kinds.index("hand") + 1) + 1  # CLOSE HAND
    if needs == "move":
        return grasp + 2  # past the lift: carrying the part
    if needs == "hand":
        return grasp
    return 1


def placed_as_meant(result: RunResult) -> bool:
    return all(result.final_world["fixtures"].values())


@pytest.fixture(scope="module")
def programs(kb: KnowledgeBase) -> dict[Path, Program]:
    return {path: parse_program(path.read_text(), kb) for path in LAYOUTS}


def test_every_layout_runs_as_meant_without_faults(
    kb: KnowledgeBase, programs: dict[Path, Program]
) -> None:
    for path, program in programs.items():
        r = Monitor(kb, program).run()
        assert r.status == "completed", (path.name, r.reason)
        assert placed_as_meant(r), (path.name, r.final_world["fixtures"])


@pytest.mark.parametrize("fault", sorted(FAULT_TYPES))
@pytest.mark.parametrize("layout", LAYOUTS, ids=[p.stem for p in LAYOUTS])
def test_no_run_says_completed_with_a_part_not_where_it_was_meant(
    kb: KnowledgeBase, programs: dict[Path, Program], layout: Path, fault: str
) -> None:
    program = programs[layout]
    spec = f"{fault}@{strike_at(program, fault)}"
    r = Monitor(kb, program, faults=[spec]).run()
    if r.status == "completed":
        assert placed_as_meant(r), (spec, r.final_world["fixtures"])
    else:
        assert r.status == "halted", (spec, r.status, r.reason)
        assert r.reason and r.events[-1]["type"] == "halted"


def test_a_part_put_down_off_its_place_is_put_there_again(
    kb: KnowledgeBase, programs: dict[Path, Program]
) -> None:
    # 5 cm parts 7 cm apart: knocked 4 cm, the first part leans on the second; the
    # hand takes it off centre, and it lands 3 cm from the fixture's centre
    program = programs[ROOT / "examples" / "layouts" / "two_fixtures.rp"]
    r = Monitor(kb, program, faults=["displaced_part@1"]).run()
    errors = [e for e in r.events if e["type"] == "error_detected"]
    assert errors[0]["unexpected"] == ["part_misplaced(cube1)"]
    assert errors[0]["instruction"] == 8  # noticed as the hand let go
    assert [e["rule"] for e in r.events if e["type"] == "recovery_planned"] == ["place_again"]
    assert r.status == "completed"
    assert r.final_world["fixtures"] == {"left": ["cube1"], "right": ["cube2"]}
