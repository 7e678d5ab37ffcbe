"""The rule vocabulary is an allow-list: bodies made only of its words are accepted, and a body
with any goal outside it, however deep inside control constructs, is refused (real Prolog)."""

from __future__ import annotations

import re
import uuid

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reprise.bridge.errors import RuleError
from reprise.bridge.knowledge.kb import KnowledgeBase
from tests.conftest import ROOT

ALLOWED = [
    "holds(F)",
    "in_model(current, F)",
    "knowing_that(next_pickup(P))",
    "position(park, P)",
    "dist(park, pickup, D)",
    "part_near(pickup, Q)",
    "X is 1 + 2 * 3",
    "X < 3",
    "X =:= Y",
    "member(X, [a, b])",
    "memberchk(a, [a])",
    "atom_length(abc, N)",
    "length(L, 3)",
    "msort([b, a], S)",
    "sort(0, @>=, [1, 2], S)",
    "atom_concat(a, b, C)",
    "atomic_list_concat([a, b], '-', C)",
    "sub_atom(abc, B, 1, A, S)",
    'string_concat("a", "b", S)',
    'number_codes(N, "12")',
    "nth1(1, [a], X)",
    "between(1, 3, X)",
    "X = f(Y)",
    "X \\== Y",
    "T =.. [f, a]",
    "true",
    "fail",
    "!",
    "repeat",
]
FORBIDDEN = [
    "shell(ls)",
    "assertz(x)",
    "retract(knowing_that(_))",
    "catch(true, _, true)",
    "setup_call_cleanup(true, true, true)",
    "freeze(X, true)",
    "put_attr(X, m, 1)",
    "dif(X, Y)",
    "when(nonvar(X), true)",
    "call(true)",
    "G",
    "nb_setval(k, 1)",
    "b_getval(k, V)",
    "format(x)",
    "write(x)",
    "sleep(0)",
    "tabled_call(true)",
    "thread_self(T)",
    "kb_world:holds(F)",
    "lists:member(X, [a])",
    "term_to_atom(T, x)",
    "read_term(T, [])",
    "open(f, read, S)",
    "halt",
    "clause(H, B)",
    "statistics(runtime, T)",
    "set_prolog_flag(x, y)",
    "consult(f)",
    "apply(true, [])",
    "maplist(atom, [])",
    "forall(G, true)",
    "findall(x, G, L)",
    "copy_term(X, Y, G)",
    "current_op(P, T, O)",
    "permutation([a], P)",
]
# each makes one goal of one to three (the leaves are filled in in order)
COMBINATORS = [
    (2, "({}, {})"),
    (2, "({} ; {})"),
    (3, "({} -> {} ; {})"),
    (2, "({} *-> {})"),
    (1, "\\+ {}"),
    (1, "not({})"),
    (1, "once({})"),
    (1, "ignore({})"),
    (1, "findall(x, {}, _)"),
    (2, "forall({}, {})"),
    (1, "aggregate_all(count, {}, _)"),
]

Body = tuple[str, bool]  # text, and whether every goal in it is allowed

leaves = st.one_of(
    st.sampled_from(ALLOWED).map(lambda g: (g, True)),
    st.sampled_from(FORBIDDEN).map(lambda g: (g, False)),
)


def combine(children: st.SearchStrategy[Body]) -> st.SearchStrategy[Body]:
    @st.composite
    def make(draw: st.DrawFn) -> Body:
        arity, pattern = draw(st.sampled_from(COMBINATORS))
        parts = [draw(children) for _ in range(arity)]
        return pattern.format(*(p for p, _ in parts)), all(ok for _, ok in parts)

    return make()


bodies = st.recursive(leaves, combine, max_leaves=8)


@settings(
    max_examples=300,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(body=bodies)
def test_only_the_vocabulary_is_accepted(kb: KnowledgeBase, body: Body) -> None:
    text, allowed = body
    origin = f"prop-{uuid.uuid4().hex[:8]}"
    rule = f"knowing_that(prop_case) :- {text}."
    try:
        kb.add_rules(rule, origin, kb.rule_set_version())
    except RuleError as e:
        assert not allowed, f"refused an allowed body: {rule}: {e}"
        assert e.kind == "unsafe", (rule, str(e))
    else:
        assert kb.remove_rules(origin, kb.rule_set_version())
        assert allowed, f"accepted a forbidden body: {rule}"


@given(body=bodies)
@settings(
    max_examples=100,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
def test_queries_pass_the_same_wall(kb: KnowledgeBase, body: Body) -> None:
    text, allowed = body
    run = "prop-query"
    kb.load_models(
        run,
        [{"kind": "frame", "name": "park", "line": 1, "at": [0.3, 0.0, 0.4]}],
        {"initial": [], "expected": [], "current": ["arm = park"]},
    )
    try:
        kb.query(run, text, 5)
    except RuleError:
        pytest.fail("queries raise KnowledgeError, not RuleError")
    except Exception as e:  # a refusal, or an error of an allowed goal (X < 3 unbound)
        refused = "not in the rule vocabulary" in str(e) or "called as a goal" in str(e)
        assert refused != allowed, (text, str(e))
    else:
        assert allowed, f"answered a forbidden query: {text}"
    finally:
        kb.end_run(run)


def test_the_readme_documents_every_word(kb: KnowledgeBase) -> None:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("may\ncall only these words", 1)[1].split(
        "Everything else is refused", 1
    )[0]
    documented = set(re.findall(r"`([a-z_]+|[^` ]+)/(\d)`", section))
    words = {(w["name"], str(w["arity"])) for w in kb.vocabulary()}
    missing = {f"{n}/{a}" for n, a in words - documented}
    assert not missing, f"README lacks {sorted(missing)}"
    extra = {f"{n}/{a}" for n, a in documented - words}
    assert not extra, f"README names what the vocabulary lacks: {sorted(extra)}"
