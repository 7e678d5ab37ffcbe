"""The robot language: program text to declarations and instruction terms.

A program is lines; ``#`` starts a comment. Declarations::

    FRAME park AT (0.35, 0.0, 0.45)          # an absolute frame (metres)
    FRAME above_pickup AT pickup + (0, 0, 0.15)   # relative to another frame
    PART cube SIZE 0.05                      # a part and its size
    FEEDER pickup OF cube AT (0.5, -0.2, 0.025) PITCH (0.1, 0, 0) COUNT 3
    FIXTURE fixture AT (0.45, 0.25, 0.01)    # where parts are placed
    LABEL grasp                              # names the instruction that follows
    ROBOT panda                              # the robot it was written for (a note)

A recovery rule may resume the program at a label (``resume(at(grasp))``).

A feeder is a row of COUNT parts, each PITCH further on from the last (the
paper's ``NextPickUp = X + d``); its name is the frame of its first part. A
fixture's name is the frame of its top centre. The robot is the cell's, not
the program's: a program that names the one it was written for runs on
another all the same, and the run says so (:attr:`Program.robot_note`).

Instructions are whatever the knowledge base declares (``instruction/2`` in
``kb/default_rules.pl``), by default::

    MOVE ARM TO frame
    MOVE ARM TO frame DIRECTLY
    OPEN HAND TO d
    CLOSE HAND TO d

Keywords are written in capitals; names (of frames, parts, feeders,
fixtures) are words of letters, digits and ``_``, any but the declarations'
own (FRAME, PART, FEEDER, FIXTURE, LABEL, ROBOT, AT, SIZE, OF, PITCH, COUNT): an
instruction's keyword is told apart by where it stands. Parsing
checks the words; the knowledge base then checks the meaning (every
instruction has semantics, every frame is declared). Whether the places
fit the cell is checked apart (``bridge.knowledge.cell_check``: this module imports
no physics). Every kind of problem is reported with line and column in
one :class:`ProgramError`.
"""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from reprise.bridge.errors import Problem, ProgramError
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.text import unrepresentable
from reprise.sim.layout import Layout
from reprise.sim.robot import Robot, describe, robot_names

_TOKEN = re.compile(
    r"\s*(?:(?P<number>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<punct>[(),+])|(?P<bad>\S))"
)
DECLARATION_WORDS = ("FRAME", "PART", "FEEDER", "FIXTURE", "LABEL", "ROBOT")
MAX_PROGRAM_LINES = 2000  # a longer program is refused: programs are short, typos are not
MAX_NUMBER = 1e6  # metres, counts: anything larger in a program is a typo
MAX_DECLARATIONS = 500  # each place is checked against the cell (inverse kinematics, ~1 ms)


@dataclass(frozen=True)
class Token:
    kind: str  # number, name, punct
    text: str
    column: int

    def describe(self) -> str:
        return f"'{self.text}'"


@dataclass(frozen=True)
class Declaration:
    """A FRAME, PART, FEEDER or FIXTURE line, as the knowledge base takes it."""

    kind: str
    name: str
    line: int
    fields: dict[str, Any]

    def as_kb(self) -> dict[str, Any]:
        return {"kind": self.kind, "name": self.name, "line": self.line, **self.fields}


@dataclass(frozen=True)
class Instruction:
    """One instruction: its term (name and arguments) and where it was written."""

    name: str
    args: tuple[Any, ...]
    line: int
    column: int
    source: str
    arg_columns: tuple[int, ...] = ()

    def as_kb(self) -> dict[str, Any]:
        return {"name": self.name, "args": list(self.args), "line": self.line}


@dataclass(frozen=True)
class Program:
    """A checked program: its declarations, its instructions, and how the KB reads them."""

    declarations: tuple[Declaration, ...]
    instructions: tuple[Instruction, ...]
    texts: tuple[str, ...] = ()  # each instruction as the knowledge base writes it
    kinds: tuple[str, ...] = ()  # what each does: move, hand, compound
    labels: dict[str, int] = field(default_factory=dict)  # label -> 1-based instruction
    source: str = field(default="", repr=False)
    # every place the declarations name, where the knowledge base puts it (places/2):
    # frames, each feeder slot with its part's name and size, fixtures
    places: tuple[dict[str, Any], ...] = field(default=(), repr=False)
    robot: Robot = field(default_factory=describe, repr=False)  # the cell's, checked against
    written_for: str | None = None  # the robot its ROBOT line names

    @property
    def robot_note(self) -> str | None:
        """What a run says when the program was written for another robot than the cell's."""
        if self.written_for is None or self.written_for == self.robot.name:
            return None
        return (
            f"the program was written for the {describe(self.written_for).title} "
            f"(ROBOT {self.written_for}); it runs on the cell's {self.robot.title}"
        )

    @property
    def layout(self) -> Layout:
        """What the declarations put on the table, as the knowledge base places and
        names it: the parts in the feeder slots (slot 1, 2, ... across the feeders, in the
        order they are declared) and the fixtures."""
        slots = [p for p in self.places if p["kind"] == "feeder_slot"]
        return Layout(
            parts=tuple(
                (str(p["part"]), _xyz(p["at"]), float(p["size"]), slot)
                for slot, p in enumerate(slots, start=1)
            ),
            fixtures=tuple(
                (str(p["name"]), _xyz(p["at"])) for p in self.places if p["kind"] == "fixture"
            ),
        )

    def kb_declarations(self) -> list[dict[str, Any]]:
        """The declarations as the knowledge base reads them, with the robot's."""
        return [*(d.as_kb() for d in self.declarations), robot_declaration(self.robot)]

    def kb_instructions(self) -> list[dict[str, Any]]:
        return [i.as_kb() for i in self.instructions]

    def declared(self, kind: str) -> list[Declaration]:
        return [d for d in self.declarations if d.kind == kind]


def robot_declaration(robot: Robot) -> dict[str, Any]:
    """What the knowledge base is told of ``robot`` (kb_world:robot_quantity/2)."""
    return {"kind": "robot", "line": 0, "name": robot.name, "quantities": robot.facts()}


def _xyz(v: Any) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in v)
    return (x, y, z)


class _Line:
    """The tokens of one line, consumed left to right, with errors that say where."""

    def __init__(self, number: int, text: str, keywords: frozenset[str]) -> None:
        self.line_no = number
        self.keywords = keywords
        self.tokens: list[Token] = []
        self.end = len(text.rstrip()) + 1
        for m in _TOKEN.finditer(text):
            kind = m.lastgroup
            if kind is None:
                continue
            column = m.start(kind) + 1
            if kind == "bad":
                raise self.error(column, f"unexpected character '{m.group(kind)}'")
            self.tokens.append(Token(kind, m.group(kind), column))
        self.pos = 0

    def error(self, column: int, message: str) -> ProgramError:
        return ProgramError([Problem(self.line_no, column, message)])

    def peek(self) -> Token | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def expected(self, what: str, after: str) -> ProgramError:
        tok = self.peek()
        found = f", found {tok.describe()}" if tok else ""
        column = tok.column if tok else self.end
        return self.error(column, f"expected {what} after {after}{found}")

    def keyword(self, word: str, after: str) -> None:
        tok = self.peek()
        if tok is None or tok.kind != "name" or tok.text != word:
            raise self.expected(word, after)
        self.pos += 1

    def name(self, what: str, after: str) -> str:
        tok = self.peek()
        if tok is None or tok.kind != "name" or tok.text in self.keywords:
            raise self.expected(what, after)
        self.pos += 1
        return tok.text

    def number(self, what: str, after: str) -> float:
        tok = self.peek()
        if tok is None or tok.kind != "number":
            raise self.expected(what, after)
        value = float(tok.text)
        if not math.isfinite(value) or abs(value) > MAX_NUMBER:
            raise self.error(
                tok.column, f"{tok.text} is too large a number (at most {MAX_NUMBER:g})"
            )
        self.pos += 1
        return value

    def punct(self, p: str, after: str) -> None:
        tok = self.peek()
        if tok is None or tok.text != p:
            raise self.expected(f"'{p}'", after)
        self.pos += 1

    def vector(self, after: str) -> list[float]:
        self.punct("(", after)
        values = [self.number("a number (x)", "'('")]
        for axis in "yz":
            self.punct(",", f"the {'x' if axis == 'y' else 'y'} value")
            values.append(self.number(f"a number ({axis})", "','"))
        self.punct(")", "the z value")
        return values

    def done(self, after: str) -> None:
        tok = self.peek()
        if tok is not None:
            raise self.error(tok.column, f"unexpected {tok.describe()} after {after}")


_DECLARATION_KEYWORDS = frozenset(DECLARATION_WORDS) | {"AT", "SIZE", "OF", "PITCH", "COUNT"}


def parse_program(source: str, kb: KnowledgeBase, robot: Robot | None = None) -> Program:
    """Parse a program and check its meaning (not the cell: ``bridge.knowledge.cell_check``).

    Args:
        source: The program text.
        kb: The knowledge base that gives the instructions their syntax and meaning.
        robot: The cell's robot (the default's when None): its hand's widths.

    Returns:
        The program.

    Raises:
        ProgramError: with every problem found, each with line and column.
    """
    syntax = kb.syntax()
    # Names may be any word but the declarations' own: an instruction's keywords are
    # told apart by where they stand, so a rule that adds a keyword (PARK) takes no
    # name (a frame PARK) from anyone's program.
    keywords = _DECLARATION_KEYWORDS
    _check_characters(source)
    lines = source.splitlines()
    if len(lines) > MAX_PROGRAM_LINES:
        raise ProgramError(
            [
                Problem(
                    MAX_PROGRAM_LINES + 1,
                    1,
                    f"a program may have at most {MAX_PROGRAM_LINES} lines",
                )
            ]
        )
    problems: list[Problem] = []
    decls: list[Declaration] = []
    instrs: list[Instruction] = []
    labels: dict[str, int] = {}
    written_for: str | None = None
    for number, raw in enumerate(lines, start=1):
        try:
            line = _Line(number, raw.split("#", 1)[0], keywords)
            kind = _kind(line)
            if kind is None:
                continue
            first = line.tokens[0]
            if kind == "label":
                line.pos = 1
                name = line.name("a name for the label", "LABEL")
                line.done("the LABEL declaration")
                if name in labels:
                    raise line.error(first.column, f"label {name} is declared twice")
                labels[name] = len(instrs) + 1
            elif kind == "robot":
                line.pos = 1
                name = line.name("the name of the robot it was written for", "ROBOT")
                line.done("the ROBOT line")
                if written_for is not None:
                    raise line.error(first.column, "the program names its robot twice")
                if name not in robot_names():
                    raise line.error(
                        line.tokens[1].column,
                        f"no robot {name}: the robots are {', '.join(robot_names())}",
                    )
                written_for = name
            elif kind == "declaration":
                decls.append(_declaration(line))
            else:
                instrs.append(_instruction(line, syntax, raw.strip()))
        except ProgramError as e:
            problems.extend(e.problems)
    if not problems and not instrs:
        problems.append(Problem(max(1, len(lines)), 1, "the program has no instructions"))
    for name, index in labels.items():
        if index > len(instrs):
            problems.append(Problem(len(lines), 1, f"label {name} marks no instruction"))
    if len(decls) > MAX_DECLARATIONS:
        problems.append(
            Problem(
                decls[MAX_DECLARATIONS].line,
                1,
                f"a program may declare at most {MAX_DECLARATIONS} places and parts",
            )
        )
    if problems:
        raise ProgramError(problems)
    robot = robot or describe()
    result = kb.check(
        [*(d.as_kb() for d in decls), robot_declaration(robot)], [i.as_kb() for i in instrs]
    )
    if result["errors"]:
        by_line = {i.line: i for i in instrs}

        def column(error: dict[str, Any]) -> int:
            if "name" in error:  # a declaration's name, where it is written
                return max(1, lines[error["line"] - 1].find(str(error["name"])) + 1)
            instr = by_line.get(error["line"])
            if instr is None:
                return 1
            arg = int(error.get("arg", 0))
            return instr.arg_columns[arg - 1] if 0 < arg <= len(instr.arg_columns) else instr.column

        raise ProgramError([Problem(e["line"], column(e), e["message"]) for e in result["errors"]])
    return Program(
        tuple(decls),
        tuple(instrs),
        tuple(result["instructions"]),
        tuple(result["kinds"]),
        labels,
        source,
        tuple(result["places"]),
        robot,
        written_for,
    )


def _check_characters(source: str) -> None:
    """Refuse text that cannot be written: a lone surrogate or NUL (JSON can carry either)."""
    found = unrepresentable(source)
    if found is not None:
        raise ProgramError([Problem(*found)])


def _declaration(line: _Line) -> Declaration:
    word = line.tokens[0].text.upper()
    line.pos = 1
    name = line.name(f"a name for the {word.lower()}", word)
    fields: dict[str, Any]
    if word == "FRAME":
        line.keyword("AT", f"FRAME {name}")
        tok = line.peek()
        if tok is not None and tok.kind == "name":
            base = line.name("a frame name", "AT")
            line.punct("+", f"AT {base}")
            fields = {"relative_to": base, "offset": line.vector("'+'")}
        else:
            fields = {"at": line.vector("AT")}
    elif word == "PART":
        line.keyword("SIZE", f"PART {name}")
        fields = {"size": line.number("the part's size in metres", "SIZE")}
    elif word == "FIXTURE":
        line.keyword("AT", f"FIXTURE {name}")
        fields = {"at": line.vector("AT")}
    else:
        line.keyword("OF", f"FEEDER {name}")
        part = line.name("the name of the part it holds", "OF")
        line.keyword("AT", f"OF {part}")
        at = line.vector("AT")
        line.keyword("PITCH", "the feeder's position")
        pitch = line.vector("PITCH")
        line.keyword("COUNT", "the pitch")
        tok = line.peek()
        count = line.number("how many parts it holds", "COUNT")
        if count != int(count) or count < 1:
            raise line.error(tok.column if tok else line.end, "COUNT must be a whole number from 1")
        fields = {"part": part, "at": at, "pitch": pitch, "count": int(count)}
    line.done(f"the {word} declaration")
    return Declaration(word.lower(), name, line.line_no, fields)


def _kind(line: _Line) -> str | None:
    """What a line is: a ``label``, a ``declaration``, an ``instruction``, or None (blank,
    or a comment): the one reading of it, the parser's and :func:`outline`'s."""
    if not line.tokens:
        return None
    first = line.tokens[0]
    if first.kind == "name" and first.text == "LABEL":
        return "label"
    if first.kind == "name" and first.text == "ROBOT":
        return "robot"
    if first.kind == "name" and first.text in DECLARATION_WORDS:
        return "declaration"
    return "instruction"


@dataclass(frozen=True)
class Outline:
    """What a program's text says without the knowledge base: the line of each
    instruction (1 is the first line), and how many feeder slots its FEEDER
    declarations make."""

    lines: tuple[int, ...]
    slots: int


def outline(source: str) -> Outline:
    """The outline of a program as the parser reads it (a line it cannot read counts as
    an instruction's, as the parser would try it: the outline of a checked program is
    exact)."""
    lines, slots = [], 0
    for number, raw in enumerate(source.splitlines(), start=1):
        try:
            line = _Line(number, raw.split("#", 1)[0], _DECLARATION_KEYWORDS)
        except ProgramError:
            lines.append(number)
            continue
        kind = _kind(line)
        if kind == "instruction":
            lines.append(number)
        elif kind == "declaration" and line.tokens[0].text == "FEEDER":
            with contextlib.suppress(ProgramError):
                slots += int(_declaration(line).fields["count"])
    return Outline(tuple(lines), slots)


def declaration_text(d: Declaration) -> str:
    """The declaration as a program writes it: what :func:`parse_program` reads back as
    ``d`` (its kind, name and fields; the line is the caller's)."""
    f = d.fields
    if d.kind == "frame":
        if "relative_to" in f:
            return f"FRAME {d.name} AT {f['relative_to']} + {vector_text(f['offset'])}"
        return f"FRAME {d.name} AT {vector_text(f['at'])}"
    if d.kind == "part":
        return f"PART {d.name} SIZE {number_text(f['size'])}"
    if d.kind == "fixture":
        return f"FIXTURE {d.name} AT {vector_text(f['at'])}"
    return (
        f"FEEDER {d.name} OF {f['part']} AT {vector_text(f['at'])} "
        f"PITCH {vector_text(f['pitch'])} COUNT {int(f['count'])}"
    )


def number_text(v: float) -> str:
    """A number as the language reads it back exactly (whole numbers without a point)."""
    return str(int(v)) if v == int(v) else repr(float(v))


def vector_text(v: Sequence[float]) -> str:
    return "(" + ", ".join(number_text(c) for c in v) + ")"


def _instruction(line: _Line, syntax: list[dict[str, Any]], source: str) -> Instruction:
    """Match the line against every instruction's words; the longest match wins."""
    first = line.tokens[0]
    candidates = [r for r in syntax if r["words"][0] == first.text]
    if not candidates:
        starts = sorted({r["words"][0] for r in syntax} | set(DECLARATION_WORDS))
        hint = " (keywords are written in capitals)" if first.text.upper() in starts else ""
        raise line.error(
            first.column,
            f"unknown instruction {first.describe()}{hint}; expected one of {', '.join(starts)}",
        )
    said: list[str] = []
    for position in range(len(line.tokens) + 1):
        tok = line.tokens[position] if position < len(line.tokens) else None
        if tok is None:
            complete = [r for r in candidates if len(r["words"]) == position]
            if complete:
                return _build(complete[0], line, source)
            wanted = _wanted(candidates, position)
            raise line.error(line.end, f"expected {wanted} after {' '.join(said)}")
        alive = [
            r
            for r in candidates
            if len(r["words"]) > position and _fits(r["words"][position], tok, line.keywords)
        ]
        if not alive:
            if any(len(r["words"]) == position for r in candidates):
                raise line.error(tok.column, f"unexpected {tok.describe()} after {' '.join(said)}")
            wanted = _wanted(candidates, position)
            raise line.error(
                tok.column, f"expected {wanted} after {' '.join(said)}, found {tok.describe()}"
            )
        candidates = alive
        said.append(tok.text)
    raise AssertionError("unreachable: every token was matched or refused")


def _fits(word: str | dict[str, Any], tok: Token, keywords: frozenset[str]) -> bool:
    if isinstance(word, str):
        return tok.kind == "name" and tok.text == word
    if word["type"] == "width":
        return tok.kind == "number"
    return tok.kind == "name" and tok.text not in keywords


def _wanted(candidates: list[dict[str, Any]], position: int) -> str:
    names = []
    for r in candidates:
        if len(r["words"]) > position:
            w = r["words"][position]
            names.append(w if isinstance(w, str) else _slot_name(w["type"]))
        else:
            names.append("the end of the line")
    unique = list(dict.fromkeys(names))
    return " or ".join(unique)


def _slot_name(slot_type: str) -> str:
    return {"frame": "a frame name", "width": "a hand opening in metres"}.get(
        slot_type, f"a {slot_type}"
    )


def _build(row: dict[str, Any], line: _Line, source: str) -> Instruction:
    args: list[Any] = [None] * int(row["arity"])
    columns = [0] * int(row["arity"])
    for word, tok in zip(row["words"], line.tokens, strict=True):
        if isinstance(word, dict):
            n = int(word["arg"]) - 1
            args[n] = float(tok.text) if tok.kind == "number" else tok.text
            columns[n] = tok.column
    return Instruction(
        str(row["name"]), tuple(args), line.line_no, line.tokens[0].column, source, tuple(columns)
    )
