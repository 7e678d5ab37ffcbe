"""The seam where a real arm plugs in (bridge/runtime/controller.py): the monitor uses a
robot through it and through nothing else, whichever robot the cell has."""

from __future__ import annotations

from collections import Counter
from typing import Any

import pytest

from reprise.bridge.knowledge.cell_check import load_program
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.runtime.controller import Cell, Controller
from reprise.bridge.runtime.monitor import Monitor
from reprise.sim.controller import SimulatedCell
from reprise.sim.robot import describe, robot_names
from tests.conftest import EXAMPLE

CONTROLLER = {n for n in vars(Controller) if not n.startswith("_")}
CELL = CONTROLLER | {n for n in vars(Cell) if not n.startswith("_")}


class Recording:
    """A cell that passes on to the simulator only what the seam names, counting each use;
    anything else the monitor reached for would fail the run."""

    def __init__(self, inner: SimulatedCell) -> None:
        self._inner = inner
        self.used: Counter[str] = Counter()

    def __getattr__(self, name: str) -> Any:
        if name not in CELL:
            raise AssertionError(f"the monitor used {name!r}, which the seam does not have")
        self.used[name] += 1
        return getattr(self._inner, name)


@pytest.mark.parametrize("robot", robot_names())
def test_the_monitor_uses_a_robot_through_the_seam_only(kb: KnowledgeBase, robot: str) -> None:
    program = load_program(EXAMPLE.read_text(), kb, describe(robot))
    cells: list[Recording] = []

    def recorded(program: Any, faults: Any, noise: Any) -> Recording:
        cells.append(Recording(SimulatedCell(program.layout, program.robot, faults, noise)))
        return cells[-1]

    plain = Monitor(kb, program, faults=["slip@6"], seed=3).run()
    seen = Monitor(kb, program, faults=["slip@6"], seed=3, make_cell=recorded).run()  # type: ignore[arg-type]
    assert (seen.status, seen.events) == (plain.status, plain.events)  # the same run
    assert seen.status == "completed", seen.reason
    (cell,) = cells
    # the robot was driven, held, read and let go of through the controller's members
    assert {"start", "stop", "move", "set_hand", "read", "steps", "hold"} <= set(cell.used)
    assert set(cell.used) <= CELL

    cells.clear()
    Monitor(kb, program, seed=3, make_cell=recorded).run()  # type: ignore[arg-type]
    (cell,) = cells
    # no fault: nothing but the controller, and the ground truth the run is judged by
    assert set(cell.used) <= CONTROLLER | {"ground_truth"}
