"""Knowledge and requests that are each allowed but cost everyone else: an attacker's corpus,
class by class, against a real ``reprise serve`` on 127.0.0.1.

Each case asserts the service's answer to the attack (refused, or cut off naming the rule
that took it past its budget or bound), and that a plain run by someone else, started while
the attack goes on, still completes with its part placed in normal time (BYSTANDER_SECONDS:
a plain run takes 1 to 3 s here; the attacks above stalled such runs for minutes, or for
ever). Rules the attacker adds are scoped to the attacker's own program (``frame(attack_zone)``
first), as a rule that only hurts its author would be: what is measured is the cost to
everyone else of the service's shared parts (its workers, its store, its memory, its intake).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import pytest

from tests.conftest import EXAMPLE
from tests.server.conftest import Server, follow

pytestmark = pytest.mark.serial  # a look's and a run's budgets are wall-clock too: alone

BYSTANDER_SECONDS = 30.0
# The attacker's program: the example, with a frame of its own that its rules look for.
ATTACKER = EXAMPLE.read_text().replace(
    "FRAME park AT", "FRAME attack_zone AT (0.3, 0.1, 0.3)\nFRAME park AT"
)
ZONE = "frame(attack_zone)"  # first condition of each attacking rule: false in others' runs


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = Server(
        tmp_path_factory.mktemp("costs"),
        env={
            "REPRISE_MAX_CONCURRENT_RUNS": "2",
            "REPRISE_MAX_PACED_SECONDS": "2",
            "REPRISE_MAX_RULE_BOOK_CLAUSES": "6000",
        },
    )
    s.start()
    yield s
    s.stop()


@pytest.fixture(scope="module")
def c(server: Server) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=120) as client:
        yield client


@pytest.fixture(scope="module")
def plain(c: httpx.Client) -> str:
    return str(
        c.post("/programs", json={"name": "plain", "source": EXAMPLE.read_text()}).json()["id"]
    )


@pytest.fixture(scope="module")
def attacker(c: httpx.Client) -> str:
    return str(c.post("/programs", json={"name": "attacker", "source": ATTACKER}).json()["id"])


class Added:
    def __init__(self, c: httpx.Client) -> None:
        self.c = c
        self.ids: list[str] = []

    def __call__(self, text: str) -> str:
        r = self.c.post("/rules", json={"text": text})
        assert r.status_code == 201, r.text
        self.ids.append(r.json()["id"])
        return str(r.json()["id"])


@pytest.fixture
def added(c: httpx.Client) -> Iterator[Added]:
    rules = Added(c)
    yield rules
    for rid in reversed(rules.ids):
        assert c.delete(f"/rules/{rid}").status_code == 204


def ran(c: httpx.Client, program_id: str, faults: list[str] | None = None) -> dict[str, Any]:
    r = c.post("/runs", json={"program_id": program_id, "faults": faults or []})
    assert r.status_code == 201, r.text
    follow(c, r.json()["id"])
    run: dict[str, Any] = c.get(f"/runs/{r.json()['id']}").json()
    return run


def with_bystander(c: httpx.Client, plain: str, attack: Callable[[], Any]) -> Any:
    """Carry out ``attack`` while someone else runs the plain program, and once more after:
    both of their runs complete, the part placed, within BYSTANDER_SECONDS each."""
    outcome: dict[str, Any] = {}

    def bystander() -> None:
        t0 = time.monotonic()
        outcome["run"] = ran(c, plain)
        outcome["took"] = time.monotonic() - t0

    meanwhile = threading.Thread(target=bystander)
    meanwhile.start()
    try:
        result = attack()
    finally:
        meanwhile.join(timeout=120)
    for run, took in ((outcome.get("run"), outcome.get("took")), (None, None)):
        if run is None:
            t0 = time.monotonic()
            run, took = ran(c, plain), None
            took = time.monotonic() - t0
        assert run["status"] == "completed", run.get("reason")
        assert run["final_world"]["on_fixture"] == ["cube1"]
        assert took is not None and took < BYSTANDER_SECONDS, took
    return result


def the_cut(c: httpx.Client, run: dict[str, Any]) -> dict[str, Any]:
    """The run's one rule_cut_off event."""
    events = c.get(f"/runs/{run['id']}/trace").json()["events"]
    (cut,) = [e for e in events if e["type"] == "rule_cut_off"]
    return cut


def cut_off(c: httpx.Client, run: dict[str, Any], rule: str, limit: str) -> dict[str, Any]:
    """The run ended failed, cut off in ``rule`` (its id) past ``limit``: its event."""
    assert run["status"] == "failed", run
    cut = the_cut(c, run)
    assert cut["id"] == rule and cut["limit"] == limit, cut
    assert f"rule {rule}" in run["reason"]
    return cut


# -- one costly look at every physics step --------------------------------------------------

COSTLY = (
    "sensor_rule(attack_costly, if [" + ZONE + ", gripper_width(W), attack_burn(W), W < 0]\n"
    "    then fingers_stalled).\n"
    "knowing_that(attack_burn(W)) :- atom_number(A, W), atom_length(A, _),\n"
    "    \\+ (between(1, {n}, _), fail)."
)


def test_a_look_that_costs_too_much_is_cut_off_at_once_naming_its_rule(
    c: httpx.Client, added: Added, plain: str, attacker: str
) -> None:
    # 4 M inferences a look: two runs were still in instruction 1 after 40 s, saying nothing
    rule = added(COSTLY.format(n=4_000_000))

    def attack() -> list[dict[str, Any]]:
        return [ran(c, attacker) for _ in range(2)]

    for run in with_bystander(c, plain, attack):
        cut = cut_off(c, run, rule, "look_inferences")
        assert cut["t"] < 1.5  # at the first look that ran it
        assert "monitoring too slow: one look at the sensors" in run["reason"]


def test_looks_that_cost_much_add_up_to_a_run_budget_naming_the_rules(
    c: httpx.Client, added: Added, plain: str, attacker: str
) -> None:
    # 300 k inferences a look, within a look's budget: a 1 s run took 29.5 s
    rule = added(COSTLY.format(n=300_000))
    run = with_bystander(c, plain, lambda: ran(c, attacker))
    cut = cut_off(c, run, rule, "run_inferences")
    assert cut["share"] > 0.9 and cut["rules"][0]["label"] == "knowing_that attack_burn/1"
    took = c.get(f"/runs/{run['id']}").json()
    assert took["finished"] - took["started"] < 10  # not minutes
    assert took["costs"]["rules"][0]["id"] == rule


def test_rules_cheap_alone_but_costly_together_are_cut_off_at_the_one_past_the_budget(
    c: httpx.Client, added: Added, plain: str, attacker: str
) -> None:
    # fifty rules of 15,000 inferences a look: each within a look's budget, not all of them
    rules = [
        added(
            f"sensor_rule(attack_many_{k}, if [{ZONE}, gripper_width(W), attack_few_{k}(W), W < 0]"
            f" then fingers_stalled).\n"
            f"knowing_that(attack_few_{k}(W)) :- atom_number(A, W), atom_length(A, _),"
            " \\+ (between(1, 15000, _), fail)."
        )
        for k in range(50)
    ]
    run = with_bystander(c, plain, lambda: ran(c, attacker))
    assert run["status"] == "failed"
    cut = the_cut(c, run)
    assert cut["id"] in rules and cut["limit"] in ("look_inferences", "run_inferences")


# -- models that grow, and what every run stores of them -------------------------------------

BIG_TEXT = "'" + "x" * 1400 + "'"


@pytest.mark.parametrize(
    ("what", "rules", "limit"),
    [
        (  # three rules of 500 facts of 1,400 characters: 120 MB stored by one run
            "many big facts",
            [
                f"sensor_rule(attack_big_{k}, if [{ZONE}, gripper_width(_), attack_n_{k}(N)]"
                f" then attack_fact_{k}(N, {BIG_TEXT})).\n"
                f"knowing_that(attack_n_{k}(N)) :- between(1, 499, N)."
                for k in range(3)
            ],
            "max_model_size",
        ),
        (
            "many small facts",
            [
                f"sensor_rule(attack_small_{k}, if [{ZONE}, gripper_width(_), attack_m_{k}(N)]"
                f" then attack_tiny_{k}(N)).\n"
                f"knowing_that(attack_m_{k}(N)) :- between(1, 499, N)."
                for k in range(5)
            ],
            "max_facts_per_model",
        ),
        (
            "deep but narrow",
            [
                f"sensor_rule(attack_deep, if [{ZONE}, gripper_width(_), attack_tower(100, T)]"
                " then attack_deep(T)).\n"
                "knowing_that(attack_tower(0, x)) :- !.\n"
                "knowing_that(attack_tower(N, f(T))) :- N > 0, M is N - 1,"
                " knowing_that(attack_tower(M, T))."
            ],
            "max_fact_depth",
        ),
        (
            "wide but shallow",
            [
                f"sensor_rule(attack_wide, if [{ZONE}, gripper_width(_), attack_row(T)]"
                " then attack_wide(T)).\n"
                "knowing_that(attack_row(T)) :- functor(T, row, 90000)."
            ],
            "max_model_size",
        ),
    ],
)
def test_a_model_past_its_bounds_is_cut_off_naming_the_rule_and_stores_little(
    server: Server,
    c: httpx.Client,
    added: Added,
    plain: str,
    attacker: str,
    what: str,
    rules: list[str],
    limit: str,
) -> None:
    ids = [added(text) for text in rules]
    data = server.data_dir / "reprise.sqlite3"
    before = data.stat().st_size
    run = with_bystander(c, plain, lambda: ran(c, attacker))
    assert run["status"] == "failed", (what, run["reason"])
    cut = the_cut(c, run)
    assert cut["id"] in ids and cut["limit"] == limit, (what, cut)
    moments = c.get(f"/runs/{run['id']}/moments")
    assert moments.status_code == 200 and len(moments.content) < 2_000_000
    assert data.stat().st_size - before < 20_000_000  # the attack run and two plain ones


# -- a campaign that would not end ------------------------------------------------------------


def test_a_campaign_of_fifteen_thousand_runs_is_cancelled_within_seconds(
    c: httpx.Client, plain: str
) -> None:
    cid = c.post(
        "/campaigns", json={"program_id": plain, "trials": 5000, "monitor": "all", "seed": 9}
    ).json()["id"]
    deadline = time.monotonic() + 120
    while c.get(f"/campaigns/{cid}").json()["progress"]["runs_done"] < 1:
        assert time.monotonic() < deadline
        time.sleep(0.2)  # polling a background campaign, bounded by the deadline
    asked = time.monotonic()
    assert c.post(f"/campaigns/{cid}/cancel").status_code == 200
    while (done := c.get(f"/campaigns/{cid}").json())["status"] == "running":
        assert time.monotonic() - asked < 15, "not cancelled within seconds"
        time.sleep(0.2)  # polling, bounded as above
    assert done["status"] == "cancelled" and done["report"]["runs"] >= 1
    with_bystander(c, plain, lambda: None)  # the run workers are free again


# -- text a reason cannot be written in -------------------------------------------------------


def test_a_stop_reason_that_cannot_be_written_is_refused_as_it_is_made_naming_the_rule(
    c: httpx.Client, added: Added, plain: str, attacker: str
) -> None:
    rule = added(
        "recovery_rule(attack_odd, to_obtain [object_held] when [" + ZONE + "]\n"
        "    do [compute(attack_odd(A)), stop(A)]).\n"
        "knowing_that(attack_odd(A)) :- atom_codes(A, [0'x, 0xD800, 0'y])."
    )
    run = with_bystander(c, plain, lambda: ran(c, attacker, ["slip@6"]))
    assert run["status"] == "failed" and "cannot be written as text" in run["reason"]
    assert f"rule {rule}" in run["reason"]


# -- a rule that stops every run that uses it, said so ---------------------------------------


def test_a_rule_runs_are_cut_off_in_again_and_again_is_called_suspect(
    c: httpx.Client, added: Added, plain: str, attacker: str
) -> None:
    rule = added(COSTLY.format(n=4_000_000))
    for _ in range(3):
        cut_off(c, ran(c, attacker), rule, "look_inferences")
    listed = next(r for r in c.get("/rules").json() if r["id"] == rule)
    assert listed["cut_offs"]["runs"] == 3 and listed["cut_offs"]["in_a_row"] == 3
    assert (
        listed["cut_offs"]["suspect"] and "monitoring too slow" in listed["cut_offs"]["last_reason"]
    )


# -- intake: knowledge one user adds breaks nobody's programs ------------------------------


@pytest.mark.parametrize(
    "text",
    [
        "instruction(h2e, syntax([])).",
        "instruction(h2s(F), syntax([frame(F)])).",
        "instruction(h2k, syntax(['FRAME', frame(F)])).",
    ],
)
def test_knowledge_that_would_break_program_intake_is_refused(
    c: httpx.Client, plain: str, text: str
) -> None:
    r = c.post("/rules", json={"text": text})
    assert r.status_code == 422, r.text
    for body in (
        {"name": "again", "source": EXAMPLE.read_text()},
        {"name": "odd", "source": EXAMPLE.read_text() + "\nFOO BAR\n"},
    ):
        posted = c.post("/programs", json=body)
        assert posted.status_code in (201, 422) and "internal" not in posted.text
    assert c.post("/programs", json={"name": "odd", "source": "FOO BAR\n"}).json()["problems"]
    with_bystander(c, plain, lambda: None)


def test_the_same_big_program_posted_again_and_again_is_stored_once(
    server: Server, c: httpx.Client
) -> None:
    source = EXAMPLE.read_text() + "#" + " comment" * 7000 + "\n"  # 56 KiB, mostly comments
    data = server.data_dir / "reprise.sqlite3"
    ids = {
        c.post("/programs", json={"name": "big", "source": source}).json()["id"] for _ in range(30)
    }
    before = data.stat().st_size
    for _ in range(30):
        c.post("/programs", json={"name": "big", "source": source})
    assert len(ids) == 1 and data.stat().st_size - before < 200_000


# -- many rules, each cheap and harmless alone --------------------------------------------


def cheap_rules(prefix: str, scope: str = "") -> str:
    """200 sensor rules that read the gripper's width at every look and never conclude."""
    return "\n".join(
        f"sensor_rule({prefix}_{k}, if [{scope}gripper_width(W), W > 1] then {prefix}_{k})."
        for k in range(200)
    )


def test_thousands_of_cheap_rules_that_read_every_reading_cost_what_they_cost_by_text(
    c: httpx.Client, added: Added, plain: str
) -> None:
    # 4,950 rules that never conclude anything, 250 a text: a look's budget (10 inferences a
    # clause) was past, and the blame fell on the text added last or a built-in rule; 12,100
    # (within the clauses' quota) cut off every run of everyone at its first look
    texts = [added(cheap_rules(f"n{t}")) for t in range(10)]  # 2,000: the quota
    refused = c.post("/rules", json={"text": cheap_rules("n_more")})
    assert refused.status_code == 507, refused.text
    assert "max_rule_book_sensor_rules (2,000)" in refused.json()["detail"]
    run = with_bystander(c, plain, lambda: ran(c, plain))  # within a look's budget, each
    costs = c.get(f"/runs/{run['id']}").json()["costs"]["rules"]
    assert {r["id"] for r in costs} == set(texts)  # counted by text, each its clauses
    assert all(len(r["clauses"]) == 5 and r["inferences"] > 0 for r in costs)  # the costliest


def test_rules_that_name_their_authors_frame_are_never_gone_through_in_others_runs(
    c: httpx.Client, added: Added, plain: str, attacker: str
) -> None:
    # 12,100 rules whose first condition failed in others' runs still cost each of those
    # runs ~15 us a rule at every full look: past 0.25 s a look at 10,000
    texts = [added(cheap_rules(f"z{t}", scope=ZONE + ", ")) for t in range(10)]
    run = with_bystander(c, plain, lambda: ran(c, attacker))
    assert run["status"] == "completed"
    assert {r["id"] for r in run["costs"]["rules"]} == set(texts)  # its author's run pays
    other = ran(c, plain)
    assert other["status"] == "completed" and other["costs"]["rules"] == []  # the rest nothing


def test_the_rules_in_force_have_a_quota_of_clauses(
    server: Server, c: httpx.Client, added: Added
) -> None:
    # (the corpus's server holds 6,000: REPRISE_MAX_RULE_BOOK_CLAUSES)
    for t in range(12):
        added("\n".join(f"knowing_that(q{t}_{k})." for k in range(500)))
    refused = c.post("/rules", json={"text": "knowing_that(q_more)."})
    assert refused.status_code == 507 and "max_rule_book_clauses" in refused.json()["detail"]
    assert all(
        r["origin"] == "builtin" or r["id"] in added.ids for r in c.get("/rules").json()
    )  # nothing of the refused text stays


def test_a_rule_added_and_removed_again_and_again_is_stored_once(
    server: Server, c: httpx.Client
) -> None:
    text = "% " + "x" * 16000 + "\nknowing_that(attack_churn(X)) :- X > 1."
    data = server.data_dir / "reprise.sqlite3"
    before = data.stat().st_size
    for _ in range(30):
        rid = c.post("/rules", json={"text": text}).json()["id"]
        assert c.delete(f"/rules/{rid}").status_code == 204
    assert data.stat().st_size - before < 200_000  # 480 kB of text, kept once


def test_a_paced_run_keeps_its_pace_only_so_long(c: httpx.Client, plain: str) -> None:
    # a run of 900 s of simulated time at pace 0.5 held a worker for half an hour
    r = c.post("/runs", json={"program_id": plain, "pace": 0.5}).json()
    t0 = time.monotonic()
    follow(c, r["id"])
    took = time.monotonic() - t0
    assert c.get(f"/runs/{r['id']}").json()["status"] == "completed"
    assert took < 10  # 2 s at its pace (REPRISE_MAX_PACED_SECONDS), then at full speed: not 14 s
