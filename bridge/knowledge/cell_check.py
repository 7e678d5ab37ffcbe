"""Whether a program fits the cell it is to run in, checked before it runs.

The parser (``bridge.knowledge.language``) checks a program's words and meaning;
this checks its places against the cell (``sim.cell``: reachable by the
arm's inverse kinematics, on the table, clear of the robot, parts apart)
and, followed step by step by the knowledge base from the cell at rest as
declared, what it does there (a hand sent into the table, two parts left
on one fixture, a feeder slot the feeder lacks). It is apart from the
parser because it needs the physics.
"""

from __future__ import annotations

from reprise.bridge.errors import KnowledgeError, Problem, ProgramError
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import Program, parse_program
from reprise.sim.cell import Feeder, Place, cell_problems, park_position, step_problems
from reprise.sim.robot import Robot
from reprise.sim.sensors import readings_at_rest


def load_program(source: str, kb: KnowledgeBase, robot: Robot | None = None) -> Program:
    """A program parsed (``parse_program``) and checked against the cell ``robot`` works in
    (the default robot's, when None): ready to run there.

    Raises:
        ProgramError: with every problem found, each with line and column.
    """
    program = parse_program(source, kb, robot)
    check_cell(program, kb)
    return program


def check_cell(program: Program, kb: KnowledgeBase) -> None:
    """Raise ProgramError, each problem with its line, when the program cannot work in the
    cell its declarations make."""
    places = [
        Place(p["kind"], p["name"], p["line"], tuple(p["at"]), p.get("slot"), p.get("size"))
        for p in program.places
    ]
    misfits = cell_problems(places, program.robot) or _step_problems(program, places, kb)
    if misfits:
        raise ProgramError([Problem(line, 1, message) for line, message in misfits])


def _step_problems(
    program: Program, places: list[Place], kb: KnowledgeBase
) -> list[tuple[int, str]]:
    """What the program does that cannot work in the cell, followed step by step by the
    knowledge base from the cell at rest as declared (sim.cell.step_problems)."""
    layout = program.layout
    robot = program.robot
    readings = readings_at_rest(
        ((name, centre) for name, centre, _, _ in layout.parts),
        park_position(robot),
        robot.gripper.max_opening,
    )
    try:
        steps = kb.walk(program.kb_declarations(), program.kb_instructions(), readings)
    except KnowledgeError:  # a rule errs or is cut off on the way: the run will say so
        return []
    feeders = [
        Feeder(d.name, tuple(d.fields["at"]), tuple(d.fields["pitch"]), int(d.fields["count"]))
        for d in program.declared("feeder")
    ]
    return step_problems(steps, places, feeders, [i.line for i in program.instructions], robot)
