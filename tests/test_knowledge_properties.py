"""Knowledge of every kind, generated: refused when it is added, or harmless to every reader.

Hypothesis writes rule texts of each kind a user can add (instruction syntax and
semantics, robot commands, compound actions, anticipations, sensed and watched
attributes, tolerances, sensor and recovery rules, knowledge, wordings, fact forms)
out of odd but well-formed terms. Each text is added; then:

- refused (a RuleError or ConflictError): the knowledge base is as it was before;
- accepted: every reader of the knowledge takes it without an error of its own: the
  parser (the example program still parses, and a line in the text's own instruction
  words is refused with a line and a column, or parses), coverage, the campaign drawer,
  the listings; and, over HTTP in the real app (fewer examples: runs take seconds), a
  program posted, run, tried in a two-trial campaign, its coverage, the run's trace and
  moments: never a 5xx, never a run that fails with a Python error for its reason.

The examples are drawn from a fixed seed (derandomize): the same in CI as here.
"""

from __future__ import annotations

import re
import uuid
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reprise.bridge.campaigns import draws
from reprise.bridge.errors import ProgramError, RepriseError
from reprise.bridge.knowledge.cell_check import load_program
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.server.main import create_app
from tests.conftest import EXAMPLE
from tests.server.conftest import follow, settings_for
from tests.server.test_campaigns import ended, until

# -- the terms rules are made of -----------------------------------------------------------

NAMES = st.sampled_from(
    [
        "a",
        "b",
        "x1",
        "'MOVE'",
        "'GO'",
        "'FRAME'",
        "''",
        "'a b'",
        "arm",
        "object_held",
        "clear_hand",
        "hand_opening",
        "part_placed",
        "pickup",
        "park",
        "above_pickup",
        "'$v'",
        "[]",
        "true",
        "none",
        "not",
        "f",
        "xyz",
        "grab_object",
        "move",
        "open_hand",
    ]
)
NUMBERS = st.sampled_from(["0", "-1", "0.05", "1.0e300", "-0.0", "10", "99999999999999999999"])
TEXTS = st.sampled_from(['"s"', '""', '"x y"', "'\\x41\\'"])
VARIABLES = st.sampled_from(["X", "Y", "F", "W", "_"])
LEAVES = st.one_of(NAMES, NUMBERS, TEXTS, VARIABLES)


def _extend(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    args = st.lists(inner, min_size=1, max_size=3).map(", ".join)
    return st.one_of(
        st.tuples(st.sampled_from(["f", "xyz", "g", "part_seen", "arm"]), args).map(
            lambda t: f"{t[0]}({t[1]})"
        ),
        st.lists(inner, max_size=3).map(lambda xs: "[" + ", ".join(xs) + "]"),
        st.tuples(inner, st.sampled_from(["=", "+", "<", ">=", "is", "-"]), inner).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"
        ),
        inner.map(lambda x: f"not {x}" if not x.startswith("-") else x),
        st.tuples(st.sampled_from(["k", "op", "target"]), inner).map(
            lambda t: f"_{{{t[0]}: {t[1]}}}"
        ),
    )


TERMS = st.recursive(LEAVES, _extend, max_leaves=6)
LISTS = st.lists(TERMS, max_size=3).map(lambda xs: "[" + ", ".join(xs) + "]")
HEADS = st.one_of(
    st.sampled_from(["t_go", "t_go(F)", "t_go(F, W)", "t_go(x)", "stop(F)", "move(F)"]), TERMS
)
WORDS = st.lists(
    st.sampled_from(
        [
            "'GO'",
            "'TO'",
            "'MOVE'",
            "'FRAME'",
            "'go'",
            "frame(F)",
            "width(W)",
            "place(F)",
            "frame(x)",
            "'A-B'",
            "F",
            "1",
        ]
    ),
    max_size=5,
).map(lambda xs: "[" + ", ".join(xs) + "]")
BODIES = st.sampled_from(
    [
        "",
        " :- true",
        " :- position(F, xyz(X, Y, Z))",
        " :- X = [X]",
        " :- fail",
        " :- between(1, 100000, _), fail",
        " :- holds(arm = F)",
        " :- X is 1 / 0",
    ]
)
OPS = st.sampled_from(["move", "hand", "fly", "X"])
# Mostly what the built-in knowledge writes, and now and then something odd.
CONDITIONS = st.lists(
    st.one_of(
        st.sampled_from(
            [
                "clear_hand",
                "object_held",
                "arm = F",
                "hand_opening = W",
                "W < 0.07",
                "gripper_width(W)",
                "not object_held",
                "frame(F)",
                "part_seen(P, S)",
                "knowing_that(t_k(X))",
                "X is W * 2",
                "dist(F, pickup) < small_arm_error",
            ]
        ),
        TERMS,
    ),
    max_size=3,
).map(lambda xs: "[" + ", ".join(xs) + "]")
FACTS = st.one_of(
    st.sampled_from(
        [
            "object_held",
            "clear_hand",
            "arm = F",
            "arm = xyz(1, 2, 3)",
            "hand_opening = W",
            "t_fact(W)",
            "part_placed(cube9, xyz(0.4, 0, 0.1))",
            "part_seen(cube9, S)",
            "grasp_missed_at = F",
            "held_part = X",
        ]
    ),
    TERMS,
)
EFFECTS = st.lists(
    st.one_of(
        st.sampled_from(
            [
                "upd(arm = F)",
                "add(object_held)",
                "del(clear_hand)",
                "upd(hand_opening = W)",
                "if object_held then [add(t_done)]",
                "if sensed(object_held) then [add(object_held)] else [del(t_x)]",
            ]
        ),
        st.tuples(st.sampled_from(["add", "del", "upd"]), TERMS).map(lambda t: f"{t[0]}({t[1]})"),
    ),
    max_size=3,
).map(lambda xs: "[" + ", ".join(xs) + "]")
COMMANDS = st.one_of(
    st.just("_{op: move, target: [X, Y, Z], directly: @(false)}"),
    st.just("_{op: hand, width: 0.05, grip: @(true)}"),
    st.tuples(OPS, TERMS, TERMS).map(
        lambda t: f"_{{op: {t[0]}, target: {t[1]}, directly: {t[2]}}}"
    ),
)
ACTIONS = st.lists(
    st.one_of(
        st.sampled_from(
            [
                "move(F)",
                "move_directly(F)",
                "open_hand(W)",
                "open_hand(0.08)",
                "close_hand(0.05)",
                "stop(X)",
                "stop('why')",
                "resume(retry)",
                "resume(at(X))",
                "compute(t_k(X))",
                "revise(hand_opening = W)",
                "forget(part_placed(P, S))",
                "grab_object(F, 0.05)",
                "put_object(F)",
                "t_go1(F)",
                "t_hop1(F)",
            ]
        ),
        TERMS,
    ),
    min_size=1,
    max_size=3,
).map(lambda xs: "[" + ", ".join(xs) + "]")
GOALS = st.one_of(
    st.sampled_from(
        [
            "[object_held]",
            "[arm = F]",
            "[not part_misplaced(P)]",
            "[X]",
            "[hand_opening = W]",
            "[clear_hand]",
        ]
    ),
    LISTS,
)


def _kind_texts(n: str) -> st.SearchStrategy[str]:
    """A text of one kind (an instruction: with its semantics), its names made unique
    with ``n``."""
    go, hop = f"t_go{n}", f"t_hop{n}"
    return st.one_of(
        # an instruction the program can use, and what it means
        st.tuples(CONDITIONS, EFFECTS, BODIES, COMMANDS, BODIES).map(
            lambda t: (
                f"instruction({go}(F), syntax(['GO', frame(F)])).\n"
                f"prec({go}(_), {t[0]}).\npost({go}(F), {t[1]}){t[2]}.\n"
                f"robot_command({go}(F), {t[3]}){t[4]}."
            )
        ),
        st.tuples(ACTIONS, BODIES).map(
            lambda t: (
                f"instruction({hop}(F), syntax(['HOP', frame(F)])).\n"
                f"prec({hop}(_), []).\npost({hop}(F), [upd(arm = F)]).\n"
                f"compound_action({hop}(F), {t[0]}){t[1]}."
            )
        ),
        st.tuples(HEADS, WORDS).map(lambda t: f"instruction({t[0]}, syntax({t[1]}))."),
        st.tuples(HEADS, COMMANDS, BODIES).map(lambda t: f"robot_command({t[0]}, {t[1]}){t[2]}."),
        st.tuples(TERMS, BODIES).map(lambda t: f"anticipated({t[0]}){t[1]}."),
        TERMS.map(lambda t: f"sensed_attribute({t})."),
        TERMS.map(lambda t: f"watched_during({t})."),
        st.tuples(TERMS, st.sampled_from(["arm_position_tolerance", "nothing", "X"])).map(
            lambda t: f"tolerance({t[0]}, {t[1]})."
        ),
        st.tuples(CONDITIONS, FACTS).map(
            lambda t: (
                f"sensor_rule(t_s{n}, if [gripper_width(W) | {t[0]}] then {t[1]}).".replace(
                    "| []", ""
                )
                .replace("| [", ", ")
                .replace("]] then", "] then")
            )
        ),
        st.tuples(GOALS, CONDITIONS, ACTIONS).map(
            lambda t: f"recovery_rule(t_r{n}, to_obtain {t[0]} when {t[1]} do {t[2]})."
        ),
        st.tuples(TERMS, BODIES).map(lambda t: f"knowing_that(t_k({t[0]})){t[1]}."),
        st.tuples(TERMS, LISTS).map(lambda t: f"wording({t[0]}, {t[1]})."),
        TERMS.map(lambda t: f"fact_form({t})."),
    )


# A text of one kind or two (an instruction and a rule that uses it, say).
RULE_TEXTS = st.lists(_kind_texts("1"), min_size=1, max_size=2).map("\n".join)

CHEAP = settings(
    max_examples=150,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
COSTLY = settings(CHEAP, max_examples=10)


def a_line_of(rows: list[dict[str, Any]]) -> list[str]:
    """A program line in each instruction's words (a slot filled as the example would)."""
    lines = []
    for row in rows:
        words = []
        for w in row["words"]:
            if isinstance(w, str):
                words.append(w)
            else:
                words.append("above_pickup" if w["type"] == "frame" else "0.05")
        lines.append(" ".join(words))
    return lines


def python_error(reason: str | None) -> bool:
    """A reason that is a Python exception's, not the service's words."""
    return (
        reason is not None and re.match(r"^[A-Z][A-Za-z]*(Error|Exception): ", reason) is not None
    )


@given(text=RULE_TEXTS)
@CHEAP
def test_knowledge_is_refused_or_every_reader_takes_it(kb: KnowledgeBase, text: str) -> None:
    syntax, rules = kb.syntax(), kb.rules()
    origin = f"prop-{uuid.uuid4().hex[:8]}"
    try:
        kb.add_rules(text, origin, kb.rule_set_version() + 1)
    except RepriseError:
        assert kb.syntax() == syntax and kb.rules() == rules  # as it was
        return
    try:
        program = load_program(EXAMPLE.read_text(), kb)  # nobody's program breaks
        draws.coverage(program, kb)
        draws.part_kinds(program, kb)
        draws.plan(program, kb, 2, draws.parse_fault_choices([]), 1, False)
        for line in a_line_of([r for r in kb.syntax() if r not in syntax]):
            try:
                own = load_program(EXAMPLE.read_text() + line + "\n", kb)
            except ProgramError as e:
                assert all(p.line >= 1 and p.column >= 1 for p in e.problems)
            else:
                draws.coverage(own, kb)
        kb.rules()
    except RepriseError:
        pass  # said in words, as every reader may: what matters is that none raised its own
    finally:
        kb.remove_rules(origin, kb.rule_set_version() + 1)
    assert kb.syntax() == syntax


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Any:
    tmp: Path = tmp_path_factory.mktemp("properties")
    with TestClient(create_app(settings_for(tmp))) as c:
        yield c


@given(text=RULE_TEXTS)
@COSTLY
def test_over_http_no_knowledge_makes_a_5xx_or_a_crashed_run(app: TestClient, text: str) -> None:
    added = app.post("/rules", json={"text": text})
    assert added.status_code in (201, 409, 422), added.text
    try:
        posted = app.post("/programs", json={"name": "p", "source": EXAMPLE.read_text()})
        assert posted.status_code == 201, posted.text  # intake is everyone's
        pid = posted.json()["id"]
        run = app.post("/runs", json={"program_id": pid, "faults": ["slip@6"]}).json()
        follow(app, run["id"])
        result = app.get(f"/runs/{run['id']}").json()
        assert result["status"] in ("completed", "halted", "failed"), result
        assert not python_error(result["reason"]), result["reason"]
        for path in ("trace", "moments", "models"):
            got = app.get(f"/runs/{run['id']}/{path}")
            assert got.status_code < 500, (path, got.text)
        assert app.get(f"/programs/{pid}/coverage").status_code < 500
        started = app.post("/campaigns", json={"program_id": pid, "trials": 2, "seed": 1})
        assert started.status_code < 500, started.text
        if started.status_code == 201:
            done = until(ended(app, started.json()["id"]), seconds=120)
            assert done["status"] in ("done", "failed"), done
            assert not python_error(done["reason"]), done["reason"]
        assert app.get("/rules").status_code == 200
    finally:
        if added.status_code == 201:
            assert app.delete(f"/rules/{added.json()['id']}").status_code in (204, 409)
