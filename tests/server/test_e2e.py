"""Against a real ``reprise serve`` (uvicorn) on 127.0.0.1: a user's session, a crash, many runs."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.conftest import EXAMPLE
from tests.server.conftest import Server, follow


def test_a_users_session(server: Server) -> None:
    with httpx.Client(base_url=server.url, timeout=30) as c:
        program = c.post("/programs", json={"name": "feeder", "source": EXAMPLE.read_text()})
        assert program.status_code == 201
        run = c.post(
            "/runs", json={"program_id": program.json()["id"], "faults": ["slip@6"]}
        ).json()
        events = follow(c, run["id"])
        assert events[-1]["type"] == "completed"
        kinds = [e["type"] for e in events]
        assert (
            kinds.index("error_detected") < kinds.index("recovery_planned") < kinds.index("resumed")
        )
        assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
        assert c.get(f"/runs/{run['id']}").json()["final_world"]["on_fixture"] == ["cube2"]
        models = c.get(f"/runs/{run['id']}/models").json()
        assert "clear_hand" in models["current"]
        assert c.get(f"/runs/{run['id']}/trace").json()["events"] == events


def test_kill_9_mid_run_loses_nothing_acknowledged(server: Server) -> None:
    long_program = EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 40
    with httpx.Client(base_url=server.url, timeout=30) as c:
        rule = c.post("/rules", json={"text": "knowing_that(durable(yes))."}).json()
        program = c.post("/programs", json={"name": "long", "source": long_program}).json()
        run = c.post("/runs", json={"program_id": program["id"]}).json()
        seen = 0
        with c.stream("GET", f"/runs/{run['id']}/events") as r:
            for line in r.iter_lines():
                if line.startswith("data: "):
                    seen += 1
                if seen == 12:  # well into the run
                    break
        assert c.get(f"/runs/{run['id']}").json()["status"] == "running"
    server.kill()
    server.start()
    with httpx.Client(base_url=server.url, timeout=30) as c:
        after = c.get(f"/runs/{run['id']}").json()
        assert after["status"] == "interrupted"
        assert after["reason"] == "the server stopped during the run"
        assert len(c.get(f"/runs/{run['id']}/trace").json()["events"]) >= 12
        assert c.get(f"/programs/{program['id']}").json()["name"] == "long"
        assert rule["id"] in [x["id"] for x in c.get("/rules").json()]
        finished = c.get(f"/runs/{run['id']}/models")
        assert finished.status_code == 409  # cut off: it ended without final models
        # the rule is back in the knowledge base, not only in the listing
        fresh = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()
        follow(c, fresh["id"])
        answer = c.post(f"/runs/{fresh['id']}/query", json={"goal": "knowing_that(durable(X))"})
        assert answer.json() == {"answers": [{"X": "yes"}], "truncated": False}


REOPEN = (
    "recovery_rule(reopen_user, to_obtain [hand_opening = W]\n"
    "    when [clear_hand, hand_opening = Now, Now < W] do [open_hand(W)])."
)


@pytest.fixture
def four_at_once(tmp_path: Path) -> Iterator[Server]:
    s = Server(tmp_path / "data", env={"REPRISE_MAX_CONCURRENT_RUNS": "4"})
    s.start()
    yield s
    s.stop()


def test_four_runs_at_once_and_a_rule_added_while_they_run(four_at_once: Server) -> None:
    # two short runs, and two long ones whose fault comes at their very last instruction
    long_source = EXAMPLE.read_text() + "MOVE ARM TO above_place\nMOVE ARM TO park\n" * 30
    long_source += "OPEN HAND TO 0.08\n"
    last = 10 + 60 + 1
    cases = {
        "slip@6": (EXAMPLE.read_text(), "cube2"),
        "arm_offset@3:dx=0.008": (EXAMPLE.read_text(), "cube1"),
        f"over_close@{last}": (long_source, "cube1"),
        f"over_close@{last}:dw=0.025": (long_source, "cube1"),
    }
    longs = [f for f in cases if f.startswith("over_close")]
    server = four_at_once
    with httpx.Client(base_url=server.url, timeout=60) as c:
        runs = {
            f: c.post("/runs", json={"source": src, "faults": [f]}).json()["id"]
            for f, (src, _) in cases.items()
        }
        streams: dict[str, list[dict[str, object]]] = {}

        def watch(fault: str) -> None:
            with httpx.Client(base_url=server.url, timeout=120) as own:
                streams[fault] = follow(own, runs[fault])

        watchers = [threading.Thread(target=watch, args=(f,)) for f in cases]
        for w in watchers:
            w.start()
        for long_run in longs:
            with c.stream("GET", f"/runs/{runs[long_run]}/events") as r:  # wait: it is going
                for line in r.iter_lines():
                    if line.startswith("event: instruction_started"):
                        break
        rule = c.post("/rules", json={"text": REOPEN})
        assert rule.status_code == 201
        for w in watchers:
            w.join(timeout=300)
        for fault, (_, part) in cases.items():
            run = c.get(f"/runs/{runs[fault]}").json()
            assert run["status"] == "completed", (fault, run["reason"])
            assert run["final_world"]["on_fixture"] == [part], fault
        # each long run (in a worker of its own) decided after the rule was added: it
        # used it, and says so
        version = rule.json()["version"]
        for long_run in longs:
            (planned,) = [e for e in streams[long_run] if e["type"] == "recovery_planned"]
            assert planned["rule"] == "reopen_user"
            assert planned["rules_in_force"] == version
        in_force = c.get(f"/rules/versions/{version}").json()["rules"]
        assert [x["id"] for x in in_force] == [rule.json()["id"]]
        # in every run, once a decision has the rule in force, every later one does
        for events in streams.values():
            marks = [e["rules_in_force"] for e in events if "rules_in_force" in e]
            assert marks == sorted(marks)
            assert set(marks) <= {0, version}
        assert c.get("/health").json()["active_runs"] == 0


def test_a_sensor_rule_posted_mid_run_is_watched_by_the_run_in_its_worker(
    server: Server,
) -> None:
    # a long run in a worker; a keep-out zone (y > 0.1, which the arm reaches over the
    # fixture) comes while it moves: a reading nothing watched, now part of the watch
    source = EXAMPLE.read_text() + "MOVE ARM TO above_place\nMOVE ARM TO park\n" * 30
    zone = (
        "sensor_rule(keep_out, if [arm_position(xyz(_, Y, _)), Y > 0.1] then part_misplaced(zone))."
    )
    with httpx.Client(base_url=server.url, timeout=60) as c:
        run_id = c.post("/runs", json={"source": source}).json()["id"]
        with c.stream("GET", f"/runs/{run_id}/events") as r:  # wait: it is going
            for line in r.iter_lines():
                if line.startswith("event: instruction_started"):
                    break
        rule = c.post("/rules", json={"text": zone})
        assert rule.status_code == 201
        try:
            events = follow(c, run_id)
            (seen, *_) = [e for e in events if e["type"] == "error_detected"]
            assert seen["phase"] == "during"  # while an instruction ran, not after it
            assert seen["unexpected"] == ["part_misplaced(zone)"]
            assert seen["rules_in_force"] == rule.json()["version"]
            assert c.get(f"/runs/{run_id}").json()["status"] == "halted"  # nothing recovers it
        finally:
            assert c.delete(f"/rules/{rule.json()['id']}").status_code == 204
