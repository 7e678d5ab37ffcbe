"""The parser and the knowledge base's check of programs, with the exact errors users see."""

from __future__ import annotations

import pytest

from reprise.bridge.errors import ProgramError
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import declaration_text, outline, parse_program
from tests.conftest import EXAMPLE, ROOT

HEAD = "FRAME park AT (0.3, 0, 0.4)\n"  # line 1 of every bad program below

BAD_PROGRAMS = [
    ("MOVE ARM TO", "line 2, column 12: expected a frame name after MOVE ARM TO"),
    (
        "MOVE ARM TO nowhere",
        "line 2, column 13: frame nowhere is not declared (declare it with FRAME nowhere AT (x, y, z))",
    ),
    ("MOVE HAND TO park", "line 2, column 6: expected ARM after MOVE, found 'HAND'"),
    ("MOVE ARM TO park QUICKLY", "line 2, column 18: unexpected 'QUICKLY' after MOVE ARM TO park"),
    ("MOVE ARM TO 0.5", "line 2, column 13: expected a frame name after MOVE ARM TO, found '0.5'"),
    (
        "OPEN HAND TO park",
        "line 2, column 14: expected a hand opening in metres after OPEN HAND TO, found 'park'",
    ),
    (
        "OPEN HAND TO 0.2",
        "line 2, column 14: hand opening 0.2 is out of range: the hand opens from 0 to 0.08 m",
    ),
    ("CLOSE HAND", "line 2, column 11: expected TO after CLOSE HAND"),
    (
        "JUMP",
        "line 2, column 1: unknown instruction 'JUMP'; expected one of CLOSE, FEEDER, FIXTURE, FRAME, LABEL, MOVE, OPEN, PART, ROBOT",
    ),
    (
        "move arm to park",
        "line 2, column 1: unknown instruction 'move' (keywords are written in capitals); expected one of CLOSE, FEEDER, FIXTURE, FRAME, LABEL, MOVE, OPEN, PART, ROBOT",
    ),
    ("OPEN HAND TO $", "line 2, column 14: unexpected character '$'"),
    (
        "FRAME a AT (1, 2)\nMOVE ARM TO a",
        "line 2, column 17: expected ',' after the y value, found ')'",
    ),
    ("FRAME a (1, 2, 3)\nMOVE ARM TO a", "line 2, column 9: expected AT after FRAME a, found '('"),
    (
        "FRAME AT (1, 2, 3)\nMOVE ARM TO park",
        "line 2, column 7: expected a name for the frame after FRAME, found 'AT'",
    ),
    ("FRAME park AT (1, 1, 1)\nMOVE ARM TO park", "line 2, column 1: park is declared twice"),
    (
        "FRAME a AT b + (0, 0, 1)\nMOVE ARM TO a",
        "line 2, column 1: frame a is relative to b, which is not a declared frame",
    ),
    (
        "FRAME a AT b + (0, 0, 1)\nFRAME b AT a + (0, 0, 1)\nMOVE ARM TO a",
        "line 2, column 1: frame a is defined relative to itself (through other frames); "
        "line 3, column 1: frame b is defined relative to itself (through other frames)",
    ),
    (
        "PART cube SIZE 0.5\nMOVE ARM TO park",
        "line 2, column 1: part cube has size 0.5; the hand holds parts from 0 to 0.08 m",
    ),
    (
        "FEEDER f OF cube AT (0, 0, 0) PITCH (0, 0, 0) COUNT 2\nMOVE ARM TO f",
        "line 2, column 1: feeder f holds cube, which is not a declared part",
    ),
    (
        "PART cube SIZE 0.05\nFEEDER f OF cube AT (0, 0, 0) PITCH (0, 0, 0) COUNT 1.5\nMOVE ARM TO f",
        "line 3, column 53: COUNT must be a whole number from 1",
    ),
    ("# only a comment", "line 2, column 1: the program has no instructions"),
    ("LABEL a\nLABEL a\nMOVE ARM TO park", "line 3, column 1: label a is declared twice"),
    ("MOVE ARM TO park\nLABEL end", "line 3, column 1: label end marks no instruction"),
]


@pytest.mark.parametrize(("text", "error"), BAD_PROGRAMS, ids=[t for t, _ in BAD_PROGRAMS])
def test_bad_program_gets_its_error(kb: KnowledgeBase, text: str, error: str) -> None:
    with pytest.raises(ProgramError) as caught:
        parse_program(HEAD + text, kb)
    assert str(caught.value) == error


def test_every_problem_is_reported_with_its_place(kb: KnowledgeBase) -> None:
    with pytest.raises(ProgramError) as caught:
        parse_program(HEAD + "MOVE ARM\nOPEN HAND TO x\nMOVE ARM TO park", kb)
    assert [(p.line, p.column) for p in caught.value.problems] == [(2, 9), (3, 14)]


def test_the_example_parses_into_instruction_terms(kb: KnowledgeBase) -> None:
    program = parse_program(EXAMPLE.read_text(), kb)
    assert [(i.name, i.args) for i in program.instructions][:4] == [
        ("move", ("above_pickup",)),
        ("open_hand", (0.08,)),
        ("move_directly", ("pickup",)),
        ("close_hand", (0.05,)),
    ]
    assert program.texts[2] == "MOVE ARM TO pickup DIRECTLY"
    assert program.kinds[:4] == ("move", "hand", "move", "hand")
    feeder = program.declared("feeder")[0]
    assert feeder.fields == {
        "part": "cube",
        "at": [0.45, -0.2, 0.025],
        "pitch": [0.1, 0.0, 0.0],
        "count": 3,
    }
    above = next(d for d in program.declared("frame") if d.name == "above_pickup")
    assert above.fields == {"relative_to": "pickup", "offset": [0.0, 0.0, 0.15]}


def test_names_may_look_like_keywords_in_lower_case(kb: KnowledgeBase) -> None:
    program = parse_program(
        "FIXTURE fixture AT (0.4, 0.2, 0.01)\nFRAME frame AT fixture + (0, 0, 0.1)\nMOVE ARM TO frame",
        kb,
    )
    assert program.instructions[0].args == ("frame",)


def test_too_long_a_program_is_refused(kb: KnowledgeBase) -> None:
    with pytest.raises(ProgramError, match="at most 2000 lines"):
        parse_program(HEAD + "MOVE ARM TO park\n" * 2001, kb)


def test_the_parser_imports_no_physics() -> None:
    # the parser and the knowledge base's face are read by the server, the campaigns and
    # the command line; only what runs or checks a cell needs PyBullet
    import subprocess
    import sys

    code = "import sys, reprise.bridge.knowledge.language, reprise.bridge.knowledge.kb; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr


def test_declarations_are_printed_as_the_parser_reads_them(kb: KnowledgeBase) -> None:
    """The printer a campaign's cell variants are written with is the parser's inverse:
    every declaration of every example (and numbers a float prints oddly) reads back the same."""
    sources = [p.read_text() for p in [EXAMPLE, *sorted((ROOT / "examples/layouts").glob("*.rp"))]]
    sources.append(
        "PART odd SIZE 0.030000000000000002\nFEEDER f OF odd AT (1e-05, -0.2, 0.025) "
        "PITCH (0.1, 0, 0) COUNT 2\nFIXTURE x AT (0.45, 0.25, 1)\nFRAME a AT x + (0, 0, 0.15)\n"
        "MOVE ARM TO a"
    )
    seen = set()
    for source in sources:
        program = parse_program(source, kb)
        printed = "\n".join(declaration_text(d) for d in program.declarations)
        again = parse_program(printed + "\nMOVE ARM TO " + program.declarations[-1].name, kb)
        for d, e in zip(program.declarations, again.declarations, strict=True):
            assert (e.kind, e.name, e.fields) == (d.kind, d.name, d.fields)
            seen.add(d.kind if d.kind != "frame" else ("frame", "relative_to" in d.fields))
    assert seen >= {"part", "feeder", "fixture", ("frame", True), ("frame", False)}


def test_the_outline_of_a_program_is_what_the_parser_reads(kb: KnowledgeBase) -> None:
    """The lines and feeder slots the API gives the dashboard, read without the knowledge
    base, are those of the parsed program (its instructions' lines, its layout's slots)."""
    for path in [EXAMPLE, *sorted((ROOT / "examples/layouts").glob("*.rp"))]:
        source = "LABEL top  # a label is no instruction\n" + path.read_text()
        program = parse_program(source, kb)
        shape = outline(source)
        assert list(shape.lines) == [i.line for i in program.instructions], path
        assert shape.slots == len(program.layout.slot_sizes) > 0, path
