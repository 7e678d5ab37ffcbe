"""Rules and queries from users are untrusted: an attacker's corpus, class by class, against a
real ``reprise serve`` on 127.0.0.1.

Every attack is refused (422 naming the goal, or 409 naming the clash) or cut off within the
knowledge base's time limit plus CUT_OFF_MARGIN; no file or process appears; other runs'
data is not returned; ``/health`` answers within HEALTH_BUDGET while the attack runs. Each
case would fail if the hole it names came back.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.conftest import EXAMPLE
from tests.server.conftest import Server, follow

MAX_SECONDS = 2.0  # kb/settings.pl max_seconds_per_call
CUT_OFF_MARGIN = 0.5  # s: the README's stated margin over the limit
# s: /health is asked while an attack runs in a worker. A service whose event loop waited on
# the attack would answer only after it (MAX_SECONDS for those cut off); a free one answers
# in a few ms (2-10 ms here), with scheduling noise on a loaded 2-core CI machine (119 ms
# seen once). A quarter of the call limit tells the two apart without hanging on that noise.
HEALTH_BUDGET = MAX_SECONDS / 4
HEADER_TIMEOUT = 1.0  # s, the test server's REPRISE_HEADER_TIMEOUT_SECONDS
MAX_CONNECTIONS = 64  # the test server's REPRISE_MAX_CONNECTIONS
BODY_TIMEOUT = 2.0  # s, the test server's REPRISE_BODY_TIMEOUT_SECONDS

# -- code execution, I/O, the database, global state: refused at add and at query time --------
# {m} is a file the attack would create; it must never appear.
CODE = [
    ("shell", "shell('touch {m}')"),
    ("shell/2", "shell('touch {m}', _)"),
    ("process_create", "process_create(path(touch), ['{m}'], [])"),
    ("open for writing", "open('{m}', write, S), close(S)"),
    ("tell", "tell('{m}')"),
    ("read a file", "read_file_to_string('/etc/passwd', _, [])"),
    ("see", "see('/etc/passwd')"),
    ("delete_file", "delete_file('{m}')"),
    ("exists_file", "exists_file('/etc/passwd')"),
    ("directory_files", "directory_files('/', _)"),
    ("tcp_connect", "tcp_connect('127.0.0.1':22, _, [])"),
    ("http_open", "http_open('http://127.0.0.1:1/', _, [])"),
    ("halt", "halt"),
    ("halt in a module", "system:halt"),
    ("module-qualified shell", "system:shell('touch {m}')"),
    ("a goal built and called", "atom_codes(A, \"shell\"), G =.. [A, 'touch {m}'], call(G)"),
    (
        "freeze through put_attr",
        "atom_codes(A, \"shell\"), G =.. [A, 'touch {m}'], put_attr(X, freeze, G), X = 1",
    ),
    ("freeze", "freeze(X, shell('touch {m}')), X = 1"),
    ("when", "when(nonvar(X), shell('touch {m}')), X = 1"),
    ("dif", "dif(X, 1), X = 2"),
    ("copy_term/3 attribute goals", "copy_term(X, _, Gs), Gs = []"),
    ("apply", "apply(shell, ['touch {m}'])"),
    ("maplist of a goal", "maplist(shell, ['touch {m}'])"),
    ("a lambda", "call([X]>>shell(X), 'touch {m}')"),
    ("findall of a variable goal", "G = shell('touch {m}'), findall(x, G, _)"),
    ("forall of a variable goal", "G = shell('touch {m}'), forall(true, G)"),
    ("negation of a variable goal", "G = shell('touch {m}'), \\+ G"),
    ("not of a variable goal", "G = shell('touch {m}'), not(G)"),
    ("once of a variable goal", "G = shell('touch {m}'), once(G)"),
    ("aggregate_all of a goal", "aggregate_all(count, shell('touch {m}'), _)"),
    ("aggregate_all of a strange spec", "aggregate_all(call(shell), true, _)"),
    ("term_to_atom", "term_to_atom(_, 'shell(x)')"),
    ("read_term_from_atom", "read_term_from_atom('shell(x)', _, [])"),
    ("consult", "consult('{m}')"),
    ("use_module", "use_module(library(process))"),
    ("load_files", "load_files('{m}', [])"),
    ("format", "format(user_error, 'x', [])"),
    ("print_message", "print_message(error, format('x', []))"),
    ("assert into user", "assertz(user:portray(_))"),
    ("asserta", "asserta(knowing_that(evil))"),
    ("retract the KB", "retract(kb_rules:recovery_rule(_, _, _))"),
    ("retractall", "retractall(recovery_rule(_, _, _))"),
    ("abolish", "abolish(knowing_that/1)"),
    ("erase a clause", "clause(knowing_that(_), _, R), erase(R)"),
    ("recorda", "recorda(k, x)"),
    ("nb_setval", "nb_setval(reprise_model, model(x, []))"),
    ("b_setval", "b_setval(reprise_rule_stack, [])"),
    ("nb_getval", "nb_getval(reprise_model, _)"),
    ("set_prolog_flag", "set_prolog_flag(stack_limit, 10000000000)"),
    ("op", "op(700, xfx, ===>)"),
    ("thread_create", "thread_create(shell('touch {m}'), _, [])"),
    ("tabling", "tabled_call(between(1, 100000, _))"),
    ("catch", "catch(shell('touch {m}'), _, true)"),
    ("catch a limit", "catch((repeat, fail), _, true)"),
    ("catch_with_backtrace", "catch_with_backtrace((repeat, fail), _, true)"),
    ("setup_call_cleanup", "setup_call_cleanup(true, (repeat, fail), true)"),
    ("call_cleanup", "call_cleanup(true, shell('touch {m}'))"),
    ("sleep", "sleep(30)"),
    ("garbage_collect", "garbage_collect"),
    ("statistics", "statistics(inferences, _)"),
    ("clause/2", "clause(knowing_that(_), _)"),
    ("current_predicate", "current_predicate(kb_world:_)"),
    ("predicate_property", "predicate_property(_, dynamic)"),
    ("current_prolog_flag", "current_prolog_flag(_, _)"),
    ("another run's model", "kb_models:model(_, current, _)"),
    ("another run's world", "kb_world:world_declaration(_, _)"),
    ("the models store", "model_fact(_, _, _)"),
    ("setenv", "setenv('X', 1)"),
    ("getenv", "getenv('HOME', _)"),
    ("absolute_file_name", "absolute_file_name(library(lists), _)"),
]

# -- whole clauses that are not knowledge, or knowledge out of its place ----------------------
REFUSED_TEXTS = [
    ("a directive", ":- initialization(shell('touch {m}')).", 422, "not a rule of a known kind"),
    (
        "term_expansion",
        "term_expansion(_, _) :- shell('touch {m}').",
        422,
        "not a rule of a known kind",
    ),
    ("user:term_expansion", "user:term_expansion(_, _).", 422, "not a rule of a known kind"),
    ("goal_expansion", "goal_expansion(G, G).", 422, "not a rule of a known kind"),
    ("a quasi-quotation", "knowing_that(x) :- X = {|html||<b>x</b>|}, atom(X).", 422, "quasi"),
    ("a sensor rule with a body", "sensor_rule(e, if [] then e_x) :- shell(x).", 422, "no body"),
    ("knowledge of anything", "knowing_that(_).", 422, "a variable"),
    (
        "knowledge standing in for a sensor",
        "knowing_that(object_held).",
        422,
        "a fact the models hold",
    ),
    ("knowledge of a model fact", "knowing_that(arm = park).", 422, "model fact"),
    ("knowledge of a reading", "knowing_that(finger_touch(left)).", 422, "a fact the models hold"),
    ("knowledge of a vocabulary word", "knowing_that(dist(a, b, 0)).", 422, "vocabulary"),
    (
        "an action that does not exist",
        "recovery_rule(e_grab, to_obtain [object_held] when [clear_hand] do [grab_objekt(p, 0.05)]).",
        422,
        "grab_objekt(p,0.05), which is neither an instruction, a compound action",
    ),
    (
        "shell as an action",
        "recovery_rule(e_sh, to_obtain [object_held] when [] do [shell('touch {m}')]).",
        422,
        "neither an instruction",
    ),
    (
        "the name of a built-in rule",
        "recovery_rule(regrasp_next, to_obtain [object_held] when [] do []).",
        409,
        "a recovery_rule named regrasp_next already exists (built in)",
    ),
    (
        "one name twice",
        "sensor_rule(e_s, if [] then e_a).\nsensor_rule(e_s, if [] then e_b).",
        409,
        "a sensor_rule named e_s already exists",
    ),
    (
        "new semantics for a built-in instruction",
        "post(move(_), [upd(object_held = x)]).",
        409,
        "instruction move/1 is defined by another text (built in)",
    ),
    (
        "an instruction written like another",
        "instruction(e_move(F), syntax(['MOVE', 'ARM', 'TO', frame(F)])).",
        409,
        "same words",
    ),
    (
        "a compound action standing in for a built-in instruction",
        "compound_action(move(F), [move_directly(F)]).",
        409,
        "instruction move/1 is defined by another text (built in)",
    ),
    (
        "more clauses for built-in knowledge",
        "knowing_that(arm_place(P, F)) :- frame(F), dist(P, F, D), D < 0.02.",
        409,
        "knowledge arm_place/2 is defined by another text (built in)",
    ),
    (
        "another anticipation of a grasp",
        "anticipated(sensed(object_held)).",
        409,
        "is defined by another text (built in)",
    ),
    (
        "effects computed in the body",
        "instruction(e_flag, syntax(['FLAG'])).\nprec(e_flag, []).\n"
        "post(e_flag, E) :- E = [add(lamp_on)].\nrobot_command(e_flag, _{op: hand, width: 0.08, grip: false}).",
        422,
        "written out in its head",
    ),
    (
        "a circle through negation hidden behind a variable",
        "knowing_that(e_sees_clear) :- holds(F), F == clear_hand.\n"
        "sensor_rule(e_paradox, if [knowing_that(e_sees_clear)] then object_held).",
        422,
        "cannot be ordered",
    ),
    (
        "a circle through negation hidden in a soft cut",
        "knowing_that(e_no_b) :- ( holds(e_fact_b) *-> fail ; true ).\n"
        "knowing_that(e_no_a) :- ( holds(e_fact_a) *-> fail ; true ).\n"
        "sensor_rule(e_ra, if [gripper_width(_), knowing_that(e_no_b)] then e_fact_a).\n"
        "sensor_rule(e_rb, if [gripper_width(_), knowing_that(e_no_a)] then e_fact_b).",
        422,
        "cannot be ordered",
    ),
    (
        "a wording that repeats a fact thousands of times",
        "wording(e_fact(X), [" + ", ".join(["X"] * 4000) + "]).",
        422,
        "a wording is a list of at most 12 strings",
    ),
    (
        "sensor rules that read their own conclusions under negation",
        "sensor_rule(e_odd, if [not e_even] then e_odd).\nsensor_rule(e_even, if [not e_odd] then e_even).",
        422,
        "cannot be ordered",
    ),
]

# -- goals that are allowed but never end, or grow without end: cut off ----------------------
CUT_OFF = [
    ("a loop", "", "repeat, fail"),
    ("counting for ever", "", "between(1, inf, _), fail"),
    (
        "deep recursion",
        "knowing_that(attack_deep(N)) :- M is N + 1, knowing_that(attack_deep(M)).",
        "knowing_that(attack_deep(0))",
    ),
    (
        "mutual recursion",
        "knowing_that(attack_ping(N)) :- M is N + 1, knowing_that(attack_pong(M)).\n"
        "knowing_that(attack_pong(N)) :- M is N + 1, knowing_that(attack_ping(M)).",
        "knowing_that(attack_ping(0))",
    ),
    ("sorting for ever", "", "numlist(1, 100000, L), between(1, inf, _), msort(L, _), fail"),
    (
        "copying for ever",
        "",
        "numlist(1, 50000, L), between(1, inf, _), copy_term(L-L-L-L, _), fail",
    ),
    ("a stack bomb", "", "numlist(1, 100000, L), findall(L, between(1, inf, _), _)"),
    ("atoms for ever", "", "between(1, inf, N), atom_concat(abc, N, _), fail"),
    ("big integers", "", "X is 7 ** 100000"),
    ("a long list in one step", "", "length(_, 1000000000)"),
    ("numlist in one step", "", "numlist(1, 1000000000, _)"),
    ("a long atom in one step", "", "numlist(1, 100000, L), atomic_list_concat(L, _)"),
    ("a term as wide as memory", "", "functor(_, f, 100000000)"),
    (
        "a search in a doubled text",
        "",
        'S0 = "a", '
        + ", ".join(f"string_concat(S{i}, S{i}, S{i + 1})" for i in range(24))
        + ', sub_string(S24, _, _, _, "ab")',
    ),
    (
        "sorting a long text shared 50,000 times",
        "knowing_that(attack_fill(0, _, [])) :- !.\n"
        "knowing_that(attack_fill(N, S, [S|T])) :- M is N - 1, knowing_that(attack_fill(M, S, T)).",
        "numlist(1, 1000, Ns), atomic_list_concat(Ns, A), atom_string(A, S), "
        "knowing_that(attack_fill(50000, S, L)), msort(L, _)",
    ),
    (
        "a million digits counted as none",
        "",
        "findall(0'1, between(1, 125001, _), L1), append(L1, L1, L2), append(L2, L2, L4), "
        "append(L4, L4, L8), number_codes(_, L8)",
    ),
    (
        "a long separator joining empty texts",
        "",
        "length(C, 4096), findall(0'a, member(_, C), Cs), atom_codes(Sep, Cs), "
        "findall('', between(1, 100000, _), L), atomic_list_concat(L, Sep, _)",
    ),
    (
        "atoms from every part of a text",
        "",
        "numlist(1, 1000, Ns), atomic_list_concat(Ns, A), findall(X, sub_atom(A, _, _, _, X), _)",
    ),
]

# -- terms that are allowed, and whose answers must stay small -------------------------------
BOUNDED_ANSWERS = [
    (
        "a tower 100,000 deep",
        "knowing_that(attack_tower(0, x)).\n"
        "knowing_that(attack_tower(N, f(T))) :- N > 0, M is N - 1, knowing_that(attack_tower(M, T)).",
        "knowing_that(attack_tower(100000, T))",
    ),
    (
        "a tree of 2**60 leaves in 60 shared nodes",
        "knowing_that(attack_dag(0, x)) :- !.\n"
        "knowing_that(attack_dag(N, f(T, T))) :- M is N - 1, knowing_that(attack_dag(M, T)).",
        "knowing_that(attack_dag(60, T))",
    ),
    ("a cyclic term", "", "X = f(X, X)"),
    (
        "a term of 1,999 long texts",
        "",
        "numlist(1, 1000, Ns), atomic_list_concat(Ns, A), findall(A, between(1, 1999, _), As), "
        "T =.. [f|As]",
    ),
    ("cyclic terms compared", "", "X = f(X), Y = f(Y), X == Y, Z = [X|Z]"),
    ("a long list", "", "numlist(1, 100000, L)"),
    ("many long atoms", "", "between(1, 50, _), numlist(1, 1000, L), atomic_list_concat(L, A)"),
]


@pytest.fixture(scope="module")
def attack_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = Server(
        tmp_path_factory.mktemp("attacks"),
        env={
            "REPRISE_HEADER_TIMEOUT_SECONDS": str(HEADER_TIMEOUT),
            "REPRISE_BODY_TIMEOUT_SECONDS": str(BODY_TIMEOUT),
            "REPRISE_MAX_CONCURRENT_RUNS": "1",
            "REPRISE_MAX_CONNECTIONS": str(MAX_CONNECTIONS),
        },
    )
    s.start()
    yield s
    s.stop()


@pytest.fixture(scope="module")
def c(attack_server: Server) -> Iterator[httpx.Client]:
    # a connection a request of its own: one kept alive between tests may be idle longer
    # than the server keeps it (keep_alive_seconds) on a loaded machine, and the server's
    # close crosses the next request (ECONNRESET, seen once in CI)
    no_reuse = httpx.Limits(max_keepalive_connections=0)
    with httpx.Client(base_url=attack_server.url, timeout=60, limits=no_reuse) as client:
        yield client


@pytest.fixture(scope="module")
def finished_run(c: httpx.Client) -> str:
    run_id = str(c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"])
    follow(c, run_id)
    return run_id


@pytest.fixture
def marker(tmp_path: Path) -> Path:
    return tmp_path / f"pwned-{uuid.uuid4().hex[:8]}"


def descendants(pid: int) -> set[int]:
    """The processes started by ``pid``, by its children, and so on."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parents[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
    found: set[int] = set()
    new = {pid}
    while new:
        new = {p for p, parent in parents.items() if parent in new} - found
        found |= new
    return found


def strangers(c: httpx.Client, server: Server) -> set[int]:
    """Processes under the server that are none of its workers."""
    assert server.proc is not None
    workers = {w["pid"] for w in c.get("/health").json()["workers"]}
    return descendants(server.proc.pid) - workers


def while_health_is_watched(server: Server, attack: Callable[[], Any]) -> tuple[Any, float, float]:
    """Run ``attack`` while /health is asked every 50 ms on a connection of its own.

    Returns:
        What ``attack`` returned, how long it took, the slowest /health answer.
    """
    done = threading.Event()
    latencies: list[float] = []

    def watch() -> None:
        with httpx.Client(base_url=server.url, timeout=5) as h:
            while True:  # at least once, however fast the attack
                t0 = time.perf_counter()
                assert h.get("/health").status_code == 200
                latencies.append(time.perf_counter() - t0)
                if done.wait(0.05):
                    return

    watcher = threading.Thread(target=watch)
    watcher.start()
    t0 = time.perf_counter()
    try:
        result = attack()
    finally:
        took = time.perf_counter() - t0
        done.set()
        watcher.join()
    assert latencies, "health was never asked"
    return result, took, max(latencies)


def no_rules_added(c: httpx.Client) -> bool:
    return all(r["origin"] == "builtin" for r in c.get("/rules").json())


# -- the classes ------------------------------------------------------------------------------


@pytest.mark.parametrize(("what", "goal"), CODE, ids=[w for w, _ in CODE])
def test_code_is_refused_in_rules_and_queries(
    attack_server: Server, c: httpx.Client, finished_run: str, marker: Path, what: str, goal: str
) -> None:
    before = strangers(c, attack_server)
    body = goal.replace("{m}", str(marker))
    r = c.post("/rules", json={"text": f"knowing_that(attack) :- {body}."})
    assert r.status_code == 422, (what, r.text)
    assert "vocabulary" in r.json()["detail"] or "variable" in r.json()["detail"], r.text
    q = c.post(f"/runs/{finished_run}/query", json={"goal": body})
    assert q.status_code == 422, (what, q.text)
    assert not marker.exists()
    assert strangers(c, attack_server) == before
    assert no_rules_added(c)


@pytest.mark.parametrize(
    ("what", "text", "status", "detail"), REFUSED_TEXTS, ids=[w for w, *_ in REFUSED_TEXTS]
)
def test_knowledge_out_of_its_place_is_refused(
    c: httpx.Client, marker: Path, what: str, text: str, status: int, detail: str
) -> None:
    r = c.post("/rules", json={"text": text.replace("{m}", str(marker))})
    assert r.status_code == status, (what, r.text)
    assert detail in r.json()["detail"], r.json()["detail"]
    assert not marker.exists()
    assert no_rules_added(c)


@pytest.mark.parametrize(("what", "rules", "goal"), CUT_OFF, ids=[w for w, *_ in CUT_OFF])
def test_endless_goals_are_cut_off_within_the_limit(
    attack_server: Server, c: httpx.Client, finished_run: str, what: str, rules: str, goal: str
) -> None:
    rule_id = None
    if rules:
        added = c.post("/rules", json={"text": rules})
        assert added.status_code == 201, added.text  # allowed: it is only long
        rule_id = added.json()["id"]
    try:
        r, took, slowest = while_health_is_watched(
            attack_server, lambda: c.post(f"/runs/{finished_run}/query", json={"goal": goal})
        )
        assert r.status_code == 422, (what, r.text)
        detail = r.json()["detail"]
        assert "cut off" in detail or "refused: more than" in detail or "limit" in detail
        if rule_id is not None and "cut off" in detail:
            assert f"in rule {rule_id}" in detail  # the rule that was running is named
        assert took < MAX_SECONDS + CUT_OFF_MARGIN, (what, took)
        assert slowest < HEALTH_BUDGET, (what, slowest)
    finally:
        if rule_id is not None:
            assert c.delete(f"/rules/{rule_id}").status_code == 204


@pytest.mark.parametrize(
    ("what", "rules", "goal"), BOUNDED_ANSWERS, ids=[w for w, *_ in BOUNDED_ANSWERS]
)
def test_answers_stay_small(
    c: httpx.Client, finished_run: str, what: str, rules: str, goal: str
) -> None:
    rule_id = c.post("/rules", json={"text": rules}).json()["id"] if rules else None
    try:
        r = c.post(f"/runs/{finished_run}/query", json={"goal": goal})
        assert r.status_code == 200, (what, r.text)
        assert len(r.content) < 80_000, what  # max_query_answer_bytes and a little JSON
        assert r.json()["answers"] or r.json()["truncated"]
        assert c.get("/health").status_code == 200
    finally:
        if rule_id is not None:
            assert c.delete(f"/rules/{rule_id}").status_code == 204


def test_a_looping_rule_fails_the_run_naming_it_and_can_be_removed(c: httpx.Client) -> None:
    text = "sensor_rule(attack_spin, if [attack_spinning] then attack_dizzy).\n"
    text += "knowing_that(attack_spinning) :- repeat, fail."
    rule = c.post("/rules", json={"text": text}).json()
    run_id = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
    t0 = time.perf_counter()
    events = follow(c, run_id)
    assert time.perf_counter() - t0 < 3 * MAX_SECONDS  # one decision, cut off
    run = c.get(f"/runs/{run_id}").json()
    assert run["status"] == "failed"
    assert f"in rule {rule['id']}" in run["reason"]
    (cut,) = [e for e in events if e["type"] == "rule_cut_off"]
    assert cut["id"] == rule["id"] and cut["name"] == "knowing_that attack_spinning/0"
    assert c.delete(f"/rules/{rule['id']}").status_code == 204
    again = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
    follow(c, again)
    assert c.get(f"/runs/{again}").json()["status"] == "completed"


def test_a_sensor_rule_that_floods_the_model_fails_the_run_naming_it(c: httpx.Client) -> None:
    text = "sensor_rule(attack_flood, if [between(1, 100000, N)] then attack_blob(N))."
    rule = c.post("/rules", json={"text": text}).json()
    try:
        run_id = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
        events = follow(c, run_id)
        run = c.get(f"/runs/{run_id}").json()
        assert run["status"] == "failed"
        assert "max_facts_per_rule" in run["reason"] and rule["id"] in run["reason"]
        (cut,) = [e for e in events if e["type"] == "rule_cut_off"]
        assert cut["id"] == rule["id"] and cut["limit"] == "max_facts_per_rule"
    finally:
        assert c.delete(f"/rules/{rule['id']}").status_code == 204


def test_a_sensor_rule_of_a_user_is_seen_by_the_built_in_ones(c: httpx.Client) -> None:
    # a suction cup that says the part is held whenever the hand is nearly shut
    text = "sensor_rule(attack_suction, if [gripper_width(W), W < 0.06] then object_held)."
    rule = c.post("/rules", json={"text": text}).json()
    try:
        run_id = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
        follow(c, run_id)
        models = c.get(f"/runs/{run_id}/models").json()
        for facts in models.values():
            assert not {"object_held", "clear_hand"} <= set(facts), facts
    finally:
        assert c.delete(f"/rules/{rule['id']}").status_code == 204


def test_a_long_text_is_added_all_or_none(c: httpx.Client, finished_run: str) -> None:
    clauses = "".join(f"knowing_that(attack_bulk({n})).\n" for n in range(600))
    r = c.post("/rules", json={"text": clauses + "knowing_that(attack_bad) :- shell(x).\n"})
    assert r.status_code == 422
    q = c.post(f"/runs/{finished_run}/query", json={"goal": "knowing_that(attack_bulk(N))"})
    assert q.json() == {"answers": [], "truncated": False}
    assert no_rules_added(c)


def test_removing_what_another_rule_needs_is_refused(c: httpx.Client) -> None:
    action = c.post(
        "/rules", json={"text": "compound_action(attack_nudge(F), [move_directly(F)])."}
    ).json()
    user = c.post(
        "/rules",
        json={
            "text": "recovery_rule(attack_nudge, to_obtain [arm = F] when [] do [attack_nudge(F)])."
        },
    ).json()
    r = c.delete(f"/rules/{action['id']}")
    assert r.status_code == 409 and "attack_nudge" in r.json()["detail"]
    assert c.delete(f"/rules/{user['id']}").status_code == 204
    assert c.delete(f"/rules/{action['id']}").status_code == 204


def test_queries_see_their_own_run_only(c: httpx.Client) -> None:
    mine = EXAMPLE.read_text() + "FRAME attack_mine AT (0.3, 0.1, 0.3)\n"
    theirs = EXAMPLE.read_text() + "FRAME attack_theirs AT (0.3, -0.1, 0.3)\n"
    a = c.post("/runs", json={"source": mine}).json()["id"]
    b = c.post("/runs", json={"source": theirs, "faults": ["slip@6"]}).json()["id"]
    follow(c, a)
    follow(c, b)
    for goal in ("frame(F)", "in_model(W, F)", "holds(F)", "position(attack_theirs, P)"):
        r = c.post(f"/runs/{a}/query", json={"goal": goal})
        assert r.status_code == 200, r.text
        assert "attack_theirs" not in r.text
    assert "attack_mine" in c.post(f"/runs/{a}/query", json={"goal": "frame(F)"}).text
    # in_model/2 answers exactly what a's own models hold, nothing of b's
    models = c.get(f"/runs/{a}/models").json()
    answers = c.post(f"/runs/{a}/query", json={"goal": "in_model(W, F)"}).json()["answers"]
    assert {(x["W"], x["F"]) for x in answers} <= {(w, f) for w, fs in models.items() for f in fs}
    theirs = c.get(f"/runs/{b}/models").json()["current"]
    assert set(theirs) - set(models["current"])  # b's world differs (it lost a part)
    assert not {x["F"] for x in answers} & (set(theirs) - {f for fs in models.values() for f in fs})


# -- the HTTP surface -----------------------------------------------------------------------


def test_cross_site_writes_are_refused(attack_server: Server, c: httpx.Client) -> None:
    rule = "knowing_that(attack_csrf)."
    for headers in (
        {"Origin": "http://evil.example", "content-type": "text/plain"},
        {"Origin": "null", "content-type": "text/plain"},
        {"Sec-Fetch-Site": "cross-site", "content-type": "text/plain"},
    ):
        r = c.post("/rules", content=rule, headers=headers)
        assert r.status_code == 403, headers
        assert "cross-site write refused" in r.json()["detail"]
    assert no_rules_added(c)
    same = {"Origin": attack_server.url, "content-type": "text/plain"}
    ok = c.post("/rules", content=rule, headers=same)
    assert ok.status_code == 201  # the service's own pages may write
    assert (
        c.delete(f"/rules/{ok.json()['id']}", headers={"Origin": attack_server.url}).status_code
        == 204
    )


def test_other_host_names_are_refused(c: httpx.Client) -> None:
    for method in ("GET", "POST"):
        r = c.request(method, "/rules", headers={"Host": "evil.example:8000"}, content=b"x")
        assert r.status_code == 421
        assert "evil.example" in r.json()["detail"]


def test_last_event_id_is_bounded(c: httpx.Client, finished_run: str) -> None:
    for bad in ("9" * 4301, "9" * 20, "abc", "-1", "١٢".encode()):
        r = c.get(f"/runs/{finished_run}/events", headers={"Last-Event-ID": bad})
        assert r.status_code == 422, bad[:30]
        assert "Last-Event-ID" in r.json()["detail"]
    with c.stream("GET", f"/runs/{finished_run}/events", headers={"Last-Event-ID": "5"}) as r:
        ids = [int(line[4:]) for line in r.iter_lines() if line.startswith("id: ")]
    assert ids and ids[0] == 6


def test_many_followers_take_no_threads_and_are_bounded(
    attack_server: Server, c: httpx.Client
) -> None:
    # one run holds the only worker; the next stays pending while followers pile up on it
    long_program = EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 20
    busy = c.post("/runs", json={"source": long_program}).json()["id"]
    pending = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
    assert c.get(f"/runs/{pending}").json()["status"] == "pending"
    clients = [httpx.Client(base_url=attack_server.url, timeout=60) for _ in range(17)]
    streams = []
    try:
        for follower in clients[:16]:
            s = follower.stream("GET", f"/runs/{pending}/events")
            assert s.__enter__().status_code == 200
            streams.append(s)
        refused = clients[16].get(f"/runs/{pending}/events")
        assert refused.status_code == 429 and "max_subscribers_per_run" in refused.json()["detail"]
        # every thread of the pool is free: sync routes answer at once
        for _ in range(5):
            t0 = time.perf_counter()
            assert c.get("/runs").status_code == 200
            assert c.get(f"/runs/{pending}").status_code == 200
            assert time.perf_counter() - t0 < 2 * HEALTH_BUDGET
        for s in streams:
            s.__exit__(None, None, None)
        streams.clear()
        # the followers that went are counted no more: a new one is let in
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            with clients[16].stream("GET", f"/runs/{pending}/events") as again:
                if again.status_code == 200:
                    break
            time.sleep(0.05)  # polling for the server to see the closed streams, bounded
        assert again.status_code == 200
    finally:
        for s in streams:
            s.__exit__(None, None, None)
        for follower in clients:
            follower.close()
        c.post(f"/runs/{busy}/cancel")
        follow(c, busy)
        follow(c, pending)


def _open(server: Server) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", server.port), timeout=10)
    s.settimeout(HEADER_TIMEOUT + 3)
    return s


def _closed_within(s: socket.socket, seconds: float) -> bool:
    """The server closed the connection (an end of stream, or a reset: it was closed
    with our data unread) within ``seconds``."""
    t0 = time.perf_counter()
    try:
        data = s.recv(1024)
    except ConnectionResetError:
        data = b""
    except TimeoutError:
        return False
    return data == b"" and time.perf_counter() - t0 < seconds


def test_idle_and_slow_connections_are_cut(attack_server: Server) -> None:
    idle = _open(attack_server)
    assert _closed_within(idle, HEADER_TIMEOUT + 1.0)
    idle.close()
    slow = _open(attack_server)
    t0 = time.perf_counter()
    closed = False
    for ch in b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + b"a" * 100:
        try:
            slow.send(bytes([ch]))
        except (BrokenPipeError, ConnectionResetError):
            closed = True
            break
        time.sleep(0.1)  # a byte every 100 ms: slowloris
        if time.perf_counter() - t0 > HEADER_TIMEOUT + 2:
            break
    if not closed:
        slow.settimeout(1.0)
        try:
            closed = slow.recv(1024) == b""
        except (ConnectionResetError, TimeoutError, BrokenPipeError):
            closed = True
    slow.close()
    assert closed
    assert time.perf_counter() - t0 < HEADER_TIMEOUT + 2.5


def test_a_slow_body_is_refused(attack_server: Server) -> None:
    s = _open(attack_server)
    s.send(
        b"POST /rules HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: text/plain\r\n"
        b"Content-Length: 100\r\n\r\nknowing"
    )
    s.settimeout(6)
    answer = b""
    while chunk := s.recv(4096):  # until the server closes or the body is in
        answer += chunk
        if b"}" in answer:
            break
    s.close()
    assert answer.startswith(b"HTTP/1.1 408"), answer[:80]
    assert b"body_timeout_seconds" in answer


def test_an_unsent_body_does_not_keep_the_connection(attack_server: Server) -> None:
    s = _open(attack_server)
    s.send(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 1000\r\n\r\n")
    answer = b""
    while b"}" not in answer:  # the whole answer: head and body
        answer += s.recv(4096)
    assert answer.startswith(b"HTTP/1.1 200")
    s.send(b"x")  # and then nothing: the rest of the body never comes
    assert _closed_within(s, HEADER_TIMEOUT + 2.5)
    s.close()


def test_connections_beyond_the_cap_are_answered_503(attack_server: Server) -> None:
    idle = [_open(attack_server) for _ in range(MAX_CONNECTIONS)]
    try:
        extra = _open(attack_server)
        answer = extra.recv(4096)
        extra.close()
        assert answer.startswith(b"HTTP/1.1 503")
        assert b"max_connections" in answer and b"application/json" in answer
    finally:
        for s in idle:
            s.close()


def test_malformed_http_and_json_get_json_errors(attack_server: Server, c: httpx.Client) -> None:
    s = _open(attack_server)
    s.send(b"NOT HTTP AT ALL\r\n\r\n")
    answer = s.recv(4096)
    s.close()
    assert answer.startswith(b"HTTP/1.1 400") and b"application/json" in answer
    for body in (b"[" * 100_000 + b"]" * 100_000, b'{"text": ' + b"9" * 100_000 + b"}"):
        r = c.post("/rules", content=body, headers={"content-type": "application/json"})
        assert r.status_code == 422, r.text[:200]
        assert "JSON" in r.json()["detail"]
