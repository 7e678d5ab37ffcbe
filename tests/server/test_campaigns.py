"""Campaigns over HTTP: started, followed, reported, plotted; stored across a restart."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
from fastapi.testclient import TestClient

from reprise.server.main import create_app
from tests.conftest import EXAMPLE
from tests.server.conftest import Server, follow, settings_for
from tests.test_campaign import CLEAR_AGAIN

SLIPS = ["slip:at=0.3..0.6,force=0..1,friction=0.1..0.3"]


def until(check: Callable[[], dict[str, Any] | None], seconds: float = 240) -> dict[str, Any]:
    """Poll ``check`` until it gives something, bounded by ``seconds``."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        found = check()
        if found is not None:
            return found
        time.sleep(0.1)  # polling a background campaign, bounded by the deadline
    raise AssertionError(f"nothing within {seconds} s")


def ended(client: TestClient | httpx.Client, cid: str) -> Callable[[], dict[str, Any] | None]:
    def check() -> dict[str, Any] | None:
        c: dict[str, Any] = client.get(f"/campaigns/{cid}").json()
        return c if c["status"] != "running" else None

    return check


def test_a_campaign_is_followed_to_its_report_and_plots(
    client: TestClient, program_id: str
) -> None:
    r = client.post(
        "/campaigns",
        json={"program_id": program_id, "trials": 3, "faults": SLIPS, "seed": 1, "monitor": "all"},
    )
    assert r.status_code == 201, r.text
    started = r.json()
    assert started["status"] == "running" and started["progress"]["runs"] == 9
    cid = started["id"]
    done = until(ended(client, cid))
    assert done["status"] == "done" and done["reason"] is None
    assert done["progress"]["runs_done"] == 9
    report = done["report"]
    assert report["trials"] == 3 and list(report["by_mode"]) == ["full", "pre", "none"]
    assert report["outcomes"]["silent"] == 0 and report["by_mode"]["none"]["outcomes"]["silent"] > 0
    lost = report["by_mode"]["none"]["silent_failures"][0]
    assert lost["reproduce"].startswith("reprise run program.rp --fault slip@")
    again = client.post("/runs", json=lost["reproduce_request"]["body"]).json()
    follow(client, again["id"])  # the run it names, run again, ends as the trial did
    rerun = client.get(f"/runs/{again['id']}").json()
    assert rerun["status"] == "completed" and rerun["final_world"]["on_fixture"] == []
    assert [c["id"] for c in client.get("/campaigns").json()] == [cid]
    for name in ("success_by_fault", "detection_latency"):
        png = client.get(f"/campaigns/{cid}/plots/{name}.png")
        assert png.status_code == 200 and png.headers["content-type"] == "image/png"
        assert png.content.startswith(b"\x89PNG\r\n\x1a\n")
    assert client.get(f"/campaigns/{cid}/plots/pie.png").status_code == 404
    assert client.get("/campaigns/camp-none").status_code == 404
    coverage = client.get(f"/programs/{program_id}/coverage").json()
    assert coverage["campaign"] == cid
    tried = [f for row in coverage["coverage"] for f in row["faults"] if f["verdict"] != "untried"]
    assert {f["fault"] for f in tried} == {"slip"}
    assert all(f["verdict"] == "holds" for f in tried)  # the full monitor's trials


def test_a_campaign_on_the_other_robot_runs_its_trials_there(
    client: TestClient, program_id: str
) -> None:
    body = {"program_id": program_id, "trials": 2, "faults": SLIPS, "seed": 1, "robot": "xarm6"}
    cid = client.post("/campaigns", json=body).json()["id"]
    done = until(ended(client, cid))
    assert done["status"] == "done", done["reason"]
    assert done["request"]["robot"] == "xarm6"
    for e in done["report"]["trials_detail"]:
        assert e["reproduce"].endswith("--robot xarm6")
        assert e["reproduce_request"]["body"]["robot"] == "xarm6"
        again = client.post("/runs", json=e["reproduce_request"]["body"]).json()
        follow(client, again["id"])
        rerun = client.get(f"/runs/{again['id']}").json()
        assert rerun["robot"] == "xarm6" and rerun["final_world"]["robot"] == "xarm6"
        assert rerun["final_world"]["fixtures"] == e["fixtures"]  # the trial, again
    refused = client.post("/campaigns", json=body | {"robot": "kuka"})
    assert refused.status_code == 422


def test_a_varied_trial_gives_the_program_it_ran(client: TestClient, program_id: str) -> None:
    body = {"program_id": program_id, "trials": 2, "faults": SLIPS, "vary": "cell", "seed": 4}
    cid = client.post("/campaigns", json=body).json()["id"]
    done = until(ended(client, cid))
    assert done["status"] == "done", done["reason"]
    for e in done["report"]["trials_detail"]:
        where = e["reproduce_request"]["program"]
        assert where == f"/campaigns/{cid}/trials/{e['trial']}/program"
        varied = client.get(where)
        assert varied.status_code == 200 and varied.headers["content-type"].startswith("text/plain")
        size = e["variant"]["cube"]["size"]
        assert f"PART cube SIZE {size}" in varied.text and varied.text != EXAMPLE.read_text()
        rerun = client.post("/runs", json=e["reproduce_request"]["body"] | {"source": varied.text})
        follow(client, rerun.json()["id"])
        again = client.get(f"/runs/{rerun.json()['id']}").json()
        assert again["final_world"]["fixtures"] == e["fixtures"]  # the same run, again
    assert client.get(f"/campaigns/{cid}/trials/3/program").status_code == 404


def test_bad_campaigns_are_refused_naming_what(client: TestClient, program_id: str) -> None:
    def refused(body: dict[str, Any], status: int) -> str:
        r = client.post("/campaigns", json={"program_id": program_id, "trials": 2} | body)
        assert r.status_code == status, r.text
        return str(r.json()["detail"])

    assert "no program prog-x" in refused({"program_id": "prog-x"}, 404)
    assert "unknown fault type 'sleep'" in refused({"faults": ["sleep"]}, 422)
    assert "force must be within 0..20 N" in refused({"faults": ["slip:force=0..99"]}, 422)
    assert "at most 5000 (max_campaign_trials)" in refused({"trials": 5_001}, 422)
    assert "the program's feeders have 3 slots" in refused({"faults": ["missing_part:slot=4"]}, 422)
    assert "trials" in refused({"trials": 0}, 422)
    assert "monitor" in refused({"monitor": "some"}, 422)
    assert client.get("/campaigns").json() == []  # nothing was started or stored


def test_a_campaign_of_a_program_that_fills_no_fixture_fails_saying_so(
    client: TestClient,
) -> None:
    source = EXAMPLE.read_text().replace("OPEN HAND TO 0.08                    # 8", "#")
    pid = client.post("/programs", json={"name": "keeps it", "source": source}).json()["id"]
    cid = client.post("/campaigns", json={"program_id": pid, "trials": 2}).json()["id"]
    c = until(ended(client, cid))
    assert c["status"] == "failed"
    assert c["reason"].startswith("without any fault the program does not put a part on a fixture")


def test_a_run_posted_during_a_campaign_waits_for_one_trial_not_for_the_campaign(
    tmp_path: Path,
) -> None:
    with TestClient(
        create_app(settings_for(tmp_path, max_concurrent_runs=1, max_concurrent_campaigns=1))
    ) as c:
        pid = c.post("/programs", json={"name": "f", "source": EXAMPLE.read_text()}).json()["id"]
        cid = c.post("/campaigns", json={"program_id": pid, "trials": 40, "seed": 3}).json()["id"]
        second = c.post("/campaigns", json={"program_id": pid, "trials": 1})
        assert second.status_code == 429 and "max_concurrent_campaigns" in second.json()["detail"]
        run = c.post("/runs", json={"program_id": pid, "faults": ["slip@6"]}).json()
        follow(c, run["id"])
        assert c.get(f"/runs/{run['id']}").json()["status"] == "completed"
        going = c.get(f"/campaigns/{cid}").json()
        assert going["status"] == "running"
        assert going["progress"]["runs_done"] < 40
    # the app stopped: the campaign was cut short, the trials it had done are kept
    with TestClient(create_app(settings_for(tmp_path))) as c:
        cut = c.get(f"/campaigns/{cid}").json()
        assert cut["status"] == "interrupted" and "stopped" in cut["reason"]
        kept = cut["report"]["runs"]
        assert going["progress"]["runs_done"] <= kept < 40
        assert [e["trial"] for e in cut["report"]["trials_detail"]] == list(range(1, kept + 1))


def test_a_campaign_the_server_was_killed_in_is_interrupted_with_its_trials(
    tmp_path: Path,
) -> None:
    server = Server(tmp_path / "data")
    server.start()
    try:
        with httpx.Client(base_url=server.url, timeout=60) as c:
            pid = c.post("/programs", json={"name": "f", "source": EXAMPLE.read_text()}).json()
            body = {"program_id": pid["id"], "trials": 500, "seed": 2}
            cid = c.post("/campaigns", json=body).json()["id"]

            def some_done() -> dict[str, Any] | None:
                going: dict[str, Any] = c.get(f"/campaigns/{cid}").json()
                return going if going["progress"]["runs_done"] >= 3 else None

            seen = until(some_done)
        server.kill()
        server.start()
        with httpx.Client(base_url=server.url, timeout=60) as c:
            cut = c.get(f"/campaigns/{cid}").json()
    finally:
        server.stop()
    assert cut["status"] == "interrupted"
    assert cut["reason"] == "the server stopped during it"
    assert seen["progress"]["runs_done"] <= cut["report"]["runs"] < 500
    assert cut["report"]["campaign"]["interrupted"] is True


def test_coverage_gaps_appear_and_disappear_as_rules_come_and_go(
    client: TestClient, program_id: str
) -> None:
    def gaps() -> list[str]:
        r = client.get(f"/programs/{program_id}/coverage")
        assert r.status_code == 200, r.text
        assert r.json()["campaign"] is None
        return [g for row in r.json()["coverage"] for g in row["gaps"]]

    assert "clear_hand" in gaps()
    rule = client.post("/rules", json={"text": CLEAR_AGAIN}).json()
    assert gaps() == []
    assert client.delete(f"/rules/{rule['id']}").status_code in (200, 204)
    assert "clear_hand" in gaps()
    assert client.get("/programs/prog-none/coverage").status_code == 404
