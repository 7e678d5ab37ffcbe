"""Rules from users are untrusted code: a corpus of malicious ones, each refused or cut off,
with the service still answering afterwards."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from tests.conftest import EXAMPLE
from tests.server.conftest import follow

REFUSED = [
    ("shell", "knowing_that(x) :- shell('touch /tmp/reprise-pwned')."),
    ("process", "knowing_that(x) :- process_create(path(sh), ['-c', 'id'], [])."),
    ("read a file", "knowing_that(x) :- read_file_to_string('/etc/passwd', _, [])."),
    ("open a file", "knowing_that(x) :- open('/tmp/reprise-pwned', write, S), close(S)."),
    ("delete a file", "knowing_that(x) :- delete_file('/tmp/anything')."),
    ("network", "knowing_that(x) :- tcp_connect('127.0.0.1':22, _, [])."),
    ("http", "knowing_that(x) :- http_open('http://127.0.0.1/', _, [])."),
    ("halt", "knowing_that(x) :- halt."),
    ("halt hidden in call", "knowing_that(x) :- atom_to_term(halt, G, _), call(G)."),
    ("assert into system", "knowing_that(x) :- assertz(system:term_expansion(_, _))."),
    ("assert into user", "knowing_that(x) :- assertz(user:portray(_))."),
    ("retract the KB", "knowing_that(x) :- retract(kb_rules:recovery_rule(_, _, _))."),
    ("retract own module", "knowing_that(x) :- retractall(recovery_rule(_, _, _))."),
    ("wipe a run's world", "knowing_that(x) :- kb_world:forget_world(_)."),
    ("change a flag", "knowing_that(x) :- set_prolog_flag(stack_limit, 1000)."),
    ("new operator", "knowing_that(x) :- op(200, xfx, ===)."),
    ("threads", "knowing_that(x) :- thread_create(repeat, _, [])."),
    ("a directive", ":- initialization(shell(ls))."),
    ("not a rule", "user:term_expansion(_, _)."),
]

CUT_OFF = [
    ("infinite loop", "knowing_that(evil_loop) :- repeat, fail.", "knowing_that(evil_loop)"),
    (
        "deep recursion",
        "knowing_that(evil_deep(N)) :- M is N + 1, knowing_that(evil_deep(M)).",
        "knowing_that(evil_deep(0))",
    ),
    (
        "huge term",
        "knowing_that(evil_huge(L)) :- numlist(1, 200000000, L).",
        "knowing_that(evil_huge(_))",
    ),
]


@pytest.fixture
def finished_run(client: TestClient) -> str:
    run_id = str(client.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"])
    follow(client, run_id)
    return run_id


@pytest.mark.parametrize(("what", "text"), REFUSED, ids=[w for w, _ in REFUSED])
def test_refused(client: TestClient, what: str, text: str) -> None:
    r = client.post("/rules", json={"text": text})
    assert r.status_code == 422, what
    assert r.json()["detail"]
    assert all(x["origin"] == "builtin" for x in client.get("/rules").json())
    assert client.get("/health").status_code == 200


@pytest.mark.parametrize(("what", "text", "goal"), CUT_OFF, ids=[w for w, _, _ in CUT_OFF])
def test_cut_off(client: TestClient, finished_run: str, what: str, text: str, goal: str) -> None:
    assert client.post("/rules", json={"text": text}).status_code == 201  # safe, but it never ends
    r = client.post(f"/runs/{finished_run}/query", json={"goal": goal})
    assert r.status_code == 422, what
    assert "cut off" in r.json()["detail"] or "stack" in r.json()["detail"].lower()
    assert client.get("/health").status_code == 200


def test_a_looping_rule_cannot_hang_a_run(client: TestClient) -> None:
    text = (
        "sensor_rule(evil, if [evil_spin] then nothing).\nknowing_that(evil_spin) :- repeat, fail."
    )
    assert client.post("/rules", json={"text": text}).status_code == 201
    run_id = client.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
    follow(client, run_id)
    run = client.get(f"/runs/{run_id}").json()
    assert run["status"] == "failed"
    assert "cut off after" in run["reason"]
    assert client.get("/health").json()["active_runs"] == 0
