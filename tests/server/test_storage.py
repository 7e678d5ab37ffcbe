"""When the store fails (disk full, database file gone, data dir unusable), the service says
so with 503 ``{"detail"}``, leaves nothing half-done behind, and keeps answering."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from reprise.server.main import create_app
from reprise.server.store import Store
from tests.conftest import EXAMPLE, ROOT
from tests.server.conftest import Server, follow, free_port, settings_for


@pytest.fixture
def app_client(tmp_path: Path) -> Iterator[TestClient]:
    with TestClient(create_app(settings_for(tmp_path, max_pending_runs=2))) as c:
        yield c


def refuse_writes(store: Store, refuse: bool = True) -> None:
    """Make every write of the database fail, as a full disk or a read-only mount does."""
    db = store._db
    assert db is not None
    with store._lock:
        db.execute(f"PRAGMA query_only = {'ON' if refuse else 'OFF'}")


def json_error(r: httpx.Response, status: int) -> str:
    assert r.status_code == status, r.text
    assert r.headers["content-type"] == "application/json"
    return str(r.json()["detail"])


def test_refused_writes_are_503_and_leave_no_ghost(app_client: TestClient) -> None:
    store: Store = app_client.app.state.store  # type: ignore[attr-defined]
    refuse_writes(store)
    detail = json_error(
        app_client.post("/programs", json={"name": "x", "source": EXAMPLE.read_text()}), 503
    )
    assert "database" in detail
    for _ in range(4):  # more than max_pending_runs: a ghost would make these 429
        json_error(app_client.post("/runs", json={"source": EXAMPLE.read_text()}), 503)
    json_error(app_client.post("/rules", json={"text": "knowing_that(stored(no))."}), 503)
    assert app_client.get("/health").json()["active_runs"] == 0
    assert app_client.get("/runs").json() == []
    assert all(r["origin"] == "builtin" for r in app_client.get("/rules").json())
    assert app_client.get("/health").json()["rules_version"] == 0  # the rule left nothing
    refuse_writes(store, False)
    runs = [app_client.post("/runs", json={"source": EXAMPLE.read_text()}) for _ in range(2)]
    assert [r.status_code for r in runs] == [201, 201]
    for r in runs:
        follow(app_client, r.json()["id"])


def test_a_run_whose_writes_fail_ends_failed_not_running(app_client: TestClient) -> None:
    store: Store = app_client.app.state.store  # type: ignore[attr-defined]
    long_program = EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 20
    run_id = app_client.post("/runs", json={"source": long_program}).json()["id"]
    with app_client.stream("GET", f"/runs/{run_id}/events") as r:
        for line in r.iter_lines():
            if line.startswith("event: instruction_started"):
                break
    refuse_writes(store)
    try:
        deadline = time.monotonic() + 60
        while app_client.get("/health").json()["active_runs"] and time.monotonic() < deadline:
            time.sleep(0.05)  # polling for the run to end, bounded by the deadline
        run = app_client.get(f"/runs/{run_id}").json()
        assert run["status"] == "failed"
        assert "database" in run["reason"]
        assert [x["status"] for x in app_client.get("/runs").json()] == ["failed"]
    finally:
        refuse_writes(store, False)


def test_a_deleted_database_is_noticed(app_client: TestClient) -> None:
    store: Store = app_client.app.state.store  # type: ignore[attr-defined]
    os.remove(store.path)
    detail = json_error(
        app_client.post("/programs", json={"name": "x", "source": EXAMPLE.read_text()}), 503
    )
    assert "was removed or replaced" in detail
    health = app_client.get("/health")
    assert health.status_code == 503
    assert health.json()["status"] == "degraded"
    assert "removed or replaced" in health.json()["storage"]
    json_error(app_client.post("/runs", json={"source": EXAMPLE.read_text()}), 503)
    assert app_client.get("/health").json()["active_runs"] == 0


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("knowing_that(nap) :- sleep(3600).", "sleep/1 is not in the rule vocabulary"),
        # accepted once, it broke every program's intake, and came back at every start
        ("instruction(h2e, syntax([])).", "instruction h2e: its syntax has no words"),
    ],
)
def test_a_stored_rule_that_no_longer_loads_is_taken_out_saying_why(
    tmp_path: Path, text: str, why: str
) -> None:
    store = Store(tmp_path)
    store.open()
    store.add_rule(
        {
            "id": "rule-napping",
            "text": text,
            "kind": "knowing_that",
            "name": "knowing_that nap/0",
            "clauses": [],
            "created": time.time(),
        },
        1,
    )
    store.close()
    with TestClient(create_app(settings_for(tmp_path))) as c:
        assert all(r["origin"] == "builtin" for r in c.get("/rules").json())
        assert c.get("/health").json()["rules_version"] == 2
        assert c.get("/rules/versions/1").json()["rules"][0]["id"] == "rule-napping"
        assert c.get("/rules/versions/2").json()["rules"] == []
        posted = c.post("/programs", json={"name": "feeder", "source": EXAMPLE.read_text()})
        assert posted.status_code == 201, posted.text
    with sqlite3.connect(tmp_path / "reprise.sqlite3") as db:
        op, reason = db.execute("SELECT op, reason FROM rule_versions WHERE version = 2").fetchone()
    assert op == "unload" and why in reason


@pytest.mark.parametrize("where", ["file", "under a file"])
def test_an_unusable_data_dir_is_said_before_serving(tmp_path: Path, where: str) -> None:
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("")
    data_dir = blocker if where == "file" else blocker / "data"
    done = subprocess.run(
        [sys.executable, "-m", "reprise.cli", "serve", "--port", "1"],
        cwd=ROOT,
        env={**os.environ, "REPRISE_DATA_DIR": str(data_dir)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert f"cannot create the data dir {data_dir}" in done.stderr
    assert "Traceback" not in done.stderr


def test_reads_can_need_the_token(tmp_path: Path) -> None:
    with TestClient(create_app(settings_for(tmp_path, token="s3cret", token_for_reads=True))) as c:
        for path in ("/runs", "/programs", "/rules", "/rules/vocabulary"):
            assert c.get(path).status_code == 401, path
            assert c.get(path, headers={"Authorization": "Bearer s3cret"}).status_code == 200
        assert c.get("/health").status_code == 200  # for monitoring, says nothing private
        assert json.loads(c.get("/health").text)["status"] == "ok"


def test_a_data_dir_takes_one_server(tmp_path: Path) -> None:
    server = Server(tmp_path / "data")
    server.start()
    try:
        with httpx.Client(base_url=server.url, timeout=60) as c:
            source = EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 20
            run_id = c.post("/runs", json={"source": source}).json()["id"]
            second = subprocess.run(
                [sys.executable, "-m", "reprise.cli", "serve", "--port", str(free_port())],
                cwd=ROOT,
                env={**os.environ, "REPRISE_DATA_DIR": str(tmp_path / "data")},
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert second.returncode == 2
            assert server.proc is not None
            assert f"in use by another Reprise server (pid {server.proc.pid})" in second.stderr
            follow(c, run_id)  # the first server's run is its own to the end
            assert c.get(f"/runs/{run_id}").json()["status"] == "completed"
    finally:
        server.stop()
    alone = Store(tmp_path / "data")  # free again once the server is gone
    alone.open()
    alone.close()


def test_runs_a_stopped_server_left_are_interrupted_saying_how_far_they_got(
    tmp_path: Path,
) -> None:
    store = Store(tmp_path)
    store.open()
    for rid in ("run-waiting", "run-going"):
        run = {"id": rid, "program_id": None, "source": "", "faults": [], "seed": 0}
        store.add_run(run | {"monitor": "full", "robot": "panda"})
    store.set_status("run-going", "running")
    assert sorted(store.interrupt_active_runs()) == ["run-going", "run-waiting"]
    reasons = {rid: store.run(rid)["reason"] for rid in ("run-waiting", "run-going")}
    store.close()
    assert reasons == {
        "run-waiting": "the server stopped before it started",
        "run-going": "the server stopped during the run",
    }


def test_a_database_from_before_the_silent_failure_column_opens_with_its_runs(
    tmp_path: Path,
) -> None:
    db = sqlite3.connect(tmp_path / "reprise.sqlite3")
    db.execute(
        "CREATE TABLE runs (id TEXT PRIMARY KEY, program_id TEXT, source TEXT NOT NULL,"
        " faults TEXT NOT NULL, seed INTEGER NOT NULL, monitor TEXT NOT NULL,"
        " status TEXT NOT NULL, reason TEXT, created REAL NOT NULL, started REAL,"
        " finished REAL, final_models TEXT, final_world TEXT)"
    )
    db.execute(
        "INSERT INTO runs VALUES ('run-old', NULL, 'MOVE ARM TO park', '[]', 0, 'full',"
        " 'completed', NULL, 1.0, 1.0, 2.0, 'null', 'null')"
    )
    db.commit()
    db.close()
    store = Store(tmp_path)
    store.open()
    try:
        old = store.run("run-old")
        assert old is not None and old["status"] == "completed"
        assert old["silent_failure"] is None  # never judged: not called one
        assert old["robot"] == "panda"  # run before there were two: on the default robot
        store.add_run(
            {
                "id": "run-new",
                "program_id": None,
                "source": "X",
                "faults": [],
                "seed": 0,
                "monitor": "none",
                "robot": "panda",
            }
        )
        store.finish_run("run-new", "completed", None, None, None, "every fixture is empty")
        assert [r["silent_failure"] for r in store.runs(10)] == [None, "every fixture is empty"]
        assert old["source"] == "MOVE ARM TO park"  # its own, from before texts were kept once
        new = store.run("run-new")
        assert new is not None and new["source"] == "X"
    finally:
        store.close()


def test_a_program_posted_again_is_stored_once(tmp_path: Path) -> None:
    # 119 programs of 64 KiB in 5 s, mostly comments: the same text is kept once
    source = EXAMPLE.read_text() + "# " + "x" * 60_000 + "\n"
    with TestClient(create_app(settings_for(tmp_path))) as c:
        first = c.post("/programs", json={"name": "feeder", "source": source}).json()
        again = c.post("/programs", json={"name": "feeder", "source": source}).json()
        other = c.post("/programs", json={"name": "other", "source": source}).json()
        assert again["id"] == first["id"] and other["id"] != first["id"]
        for _ in range(3):
            c.post("/runs", json={"program_id": other["id"], "monitor": "none", "seed": 0})
        assert c.get(f"/programs/{other['id']}").json()["id"] == other["id"]
    with sqlite3.connect(tmp_path / "reprise.sqlite3") as db:
        (texts,) = db.execute("SELECT COUNT(*) FROM sources").fetchone()
        (stored,) = db.execute("SELECT SUM(LENGTH(source)) FROM programs").fetchone()
    assert texts == 1 and stored == 0  # one text, for two programs and three runs


def test_past_its_quota_the_store_refuses_writes_in_words_and_keeps_what_it_has(
    tmp_path: Path,
) -> None:
    with TestClient(create_app(settings_for(tmp_path))) as c:
        kept = c.post("/programs", json={"name": "kept", "source": EXAMPLE.read_text()}).json()
        for k in range(20):  # 1.2 MB of programs, each text its own
            filler = EXAMPLE.read_text() + f"# {k} " + "x" * 60_000 + "\n"
            assert c.post("/programs", json={"name": f"f{k}", "source": filler}).status_code == 201
    used = Store(tmp_path).size()
    assert used > 2**20
    with TestClient(create_app(settings_for(tmp_path, max_data_bytes=2**20))) as c:
        r = c.post("/programs", json={"name": "more", "source": EXAMPLE.read_text() + "\n"})
        assert r.status_code == 507, r.text
        assert "the store is full" in r.json()["detail"]
        assert "REPRISE_MAX_DATA_BYTES" in r.json()["detail"]
        assert c.post("/rules", json={"text": "knowing_that(test_more)."}).status_code == 507
        assert c.get(f"/programs/{kept['id']}").json()["name"] == "kept"  # reads go on
        assert c.get("/health").status_code == 200


def test_the_rules_in_force_have_a_quota_of_text(tmp_path: Path) -> None:
    text = "knowing_that(test_filler('" + "x" * 3000 + "')).\n"
    with TestClient(create_app(settings_for(tmp_path, max_rule_book_chars=8000))) as c:
        assert c.post("/rules", json={"text": text}).status_code == 201
        assert c.post("/rules", json={"text": text.replace("filler", "filler2")}).status_code == 201
        full = c.post("/rules", json={"text": text.replace("filler", "filler3")})
        assert full.status_code == 507 and "max_rule_book_chars" in full.json()["detail"]
        assert len([r for r in c.get("/rules").json() if r["origin"] == "user"]) == 2


def test_listings_come_a_page_at_a_time(tmp_path: Path) -> None:
    with TestClient(create_app(settings_for(tmp_path))) as c:
        ids = [
            c.post("/programs", json={"name": f"p{k}", "source": EXAMPLE.read_text()}).json()["id"]
            for k in range(3)
        ]
        first = c.get("/programs?limit=2").json()
        rest = c.get(f"/programs?limit=2&after={first[-1]['id']}").json()
        assert [p["id"] for p in first + rest] == ids
        runs = [
            c.post("/runs", json={"program_id": ids[0], "monitor": "none"}).json()["id"]
            for _ in range(3)
        ]
        latest = c.get("/runs?limit=2").json()
        earlier = c.get(f"/runs?limit=2&before={latest[0]['id']}").json()
        assert [r["id"] for r in earlier + latest] == runs
        c.post("/rules", json={"text": "knowing_that(test_page_a)."})
        c.post("/rules", json={"text": "knowing_that(test_page_b)."})
        rules = c.get("/rules?limit=1").json()
        assert rules[0]["origin"] == "user"
        following = c.get(f"/rules?limit=3&after={rules[0]['id']}").json()
        assert following[0]["origin"] == "user" and following[1]["origin"] == "builtin"
        beyond = c.get(f"/rules?limit=1000&after={following[1]['id']}").json()
        assert beyond[0]["origin"] == "builtin" and beyond[0]["id"] != following[1]["id"]
        assert c.get("/rules?limit=1001").status_code == 422
        for rid in runs:
            follow(c, rid)
        trace = c.get(f"/runs/{runs[0]}/trace").json()["events"]
        page = c.get(f"/runs/{runs[0]}/trace?after=2&limit=3").json()["events"]
        assert page == trace[2:5]


def test_a_program_stored_before_its_lines_were_kept_is_described_from_its_text(
    tmp_path: Path,
) -> None:
    """A database from before programs kept their kinds, lines and slots: its programs
    are listed and shown with lines and slots the parser reads from their text (the same
    as a program posted now has)."""
    db = sqlite3.connect(tmp_path / "reprise.sqlite3")
    db.execute(
        "CREATE TABLE programs (id TEXT PRIMARY KEY, name TEXT NOT NULL, source TEXT NOT NULL,"
        " instructions TEXT NOT NULL, created REAL NOT NULL)"
    )
    db.execute(
        "INSERT INTO programs VALUES ('prog-old', 'old', ?, '[]', 1.0)", (EXAMPLE.read_text(),)
    )
    db.commit()
    db.close()
    with TestClient(create_app(settings_for(tmp_path))) as c:
        new = c.post("/programs", json={"name": "new", "source": EXAMPLE.read_text()}).json()
        listed = {p["id"]: p for p in c.get("/programs").json()}
        old = c.get("/programs/prog-old").json()
    assert old["kinds"] is None  # not kept then: the page offers every instruction
    for said in (old, listed["prog-old"]):
        assert (
            (said["lines"], said["slots"])
            == (new["lines"], new["slots"])
            == (
                listed[new["id"]]["lines"],
                3,
            )
        )
        assert said["fault_ranges"]["missing_part"]["slot"] == [1, 3]
