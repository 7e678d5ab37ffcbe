"""Discoveries over HTTP: started from a halted run, followed to a report, a proposed rule
accepted through every check of POST /rules, and the next campaign shows the gain."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fastapi.testclient import TestClient

from tests.server.conftest import follow
from tests.server.test_campaigns import ended, until

# The hand is to open over the fixture and closes 3.5 cm further instead: it still holds
# the part, and no built-in rule applies (hand_too_closed needs an empty hand).
OVER_CLOSE = "over_close@8:dw=0.035"
SMALL = {"trials": 20, "held_out": 20, "regression": 9, "budget_minutes": 5, "seed": 11}


def done(client: TestClient, did: str) -> Callable[[], dict[str, Any] | None]:
    def check() -> dict[str, Any] | None:
        d: dict[str, Any] = client.get(f"/discoveries/{did}").json()
        return d if d["status"] != "running" else None

    return check


def test_a_rule_found_for_a_halted_run_is_accepted_and_the_next_campaign_shows_it(
    client: TestClient, program_id: str
) -> None:
    before = campaign(client, program_id)
    run = client.post("/runs", json={"program_id": program_id, "faults": [OVER_CLOSE]}).json()
    follow(client, run["id"])
    assert client.get(f"/runs/{run['id']}").json()["status"] == "halted"
    # "find a rule for this": the run's program and fault type
    r = client.post("/discoveries", json={"run_id": run["id"], **SMALL})
    assert r.status_code == 201, r.text
    started = r.json()
    assert started["request"]["faults"] == ["over_close"]
    assert started["request"]["program_id"] == program_id
    assert client.post("/discoveries", json={"run_id": run["id"]}).status_code == 429
    finished = until(done(client, started["id"]), seconds=600)
    assert finished["status"] == "done", finished["reason"]
    report = finished["report"]
    (accepted, *_) = [p for p in report["proposals"] if p["accepted"]]
    assert accepted["fault_type"] == "over_close" and accepted["harm"] == []
    assert accepted["held_out"]["after"]["placed"] > accepted["held_out"]["before"]["placed"]
    assert accepted["found_on"].startswith("reprise run program.rp --fault over_close@")
    name = accepted["name"]
    assert accepted["rule"].startswith(f"recovery_rule({name}, to_obtain ")
    assert name.startswith("discovered_" + started["id"][-6:])
    md = client.get(f"/discoveries/{started['id']}/report.md")
    assert md.status_code == 200 and accepted["rule"] in md.text
    png = client.get(f"/discoveries/{started['id']}/placed_by_fault.png")
    assert png.content.startswith(b"\x89PNG\r\n\x1a\n")
    # accepted by its name: a new version of the rule set, as POST /rules would make it
    wrong = client.post(f"/discoveries/{started['id']}/accept", json={"rule": "no_such"})
    assert wrong.status_code == 404 and name in wrong.json()["detail"]
    added = client.post(f"/discoveries/{started['id']}/accept", json={"rule": name})
    assert added.status_code == 201, added.text
    assert added.json()["name"] == name and added.json()["version"] >= 1
    again = client.post(f"/discoveries/{started['id']}/accept", json={"rule": name})
    assert again.status_code == 409  # the same name twice: as POST /rules says
    # the run it was found on, run again with the rule in force, places its part
    rerun = client.post("/runs", json={"program_id": program_id, "faults": [OVER_CLOSE]}).json()
    follow(client, rerun["id"])
    after = client.get(f"/runs/{rerun['id']}").json()
    assert after["status"] == "completed" and after["final_world"]["on_fixture"] == ["cube1"]
    # and the same campaign of trials it was not found on shows the gain
    after_rule = campaign(client, program_id)
    assert after_rule["silent"] == 0
    assert after_rule["placed"] > before["placed"], (before, after_rule)


def campaign(client: TestClient, program_id: str) -> dict[str, int]:
    """The outcomes of 12 trials of over_close (seed 99: not those the rule is found on)."""
    body = {"program_id": program_id, "trials": 12, "faults": ["over_close"], "seed": 99}
    cid = client.post("/campaigns", json=body).json()["id"]
    outcomes: dict[str, int] = until(ended(client, cid))["report"]["outcomes"]
    return outcomes


def test_a_discovery_says_what_is_wrong_with_its_request(
    client: TestClient, program_id: str
) -> None:
    for body, code, said in [
        ({"program_id": program_id}, 422, "faults"),
        ({"faults": ["slip"]}, 422, "program_id"),
        ({"program_id": "prog-none", "faults": ["slip"]}, 404, "prog-none"),
        ({"program_id": program_id, "faults": ["slipp"]}, 422, "unknown fault type"),
        ({"run_id": "run-none"}, 404, "run-none"),
        ({"program_id": program_id, "faults": ["slip"], "budget_minutes": 0}, 422, ""),
    ]:
        r = client.post("/discoveries", json=body)
        assert r.status_code == code, (body, r.text)
        assert said in r.text
    assert client.get("/discoveries/disc-none").status_code == 404
    assert client.post("/discoveries/disc-none/accept", json={"rule": "x"}).status_code == 404
    assert client.get("/discoveries").json() == []
