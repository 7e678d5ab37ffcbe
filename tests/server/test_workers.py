"""Runs and queries live in worker processes: whatever happens to a worker, the service goes on.

Against a real ``reprise serve`` on 127.0.0.1, with real worker processes
killed, stopped and crashed by signals, as a segfault, ``kill -9`` or the
out-of-memory killer would.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import pytest

from tests.conftest import EXAMPLE
from tests.server.conftest import Server, follow

pytestmark = pytest.mark.serial  # silences and grace periods in wall-clock seconds: alone

SILENCE = 4.0  # REPRISE_WORKER_SILENCE_SECONDS of the server below
LONG = EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 20


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = Server(
        tmp_path_factory.mktemp("workers") / "data",
        env={"REPRISE_WORKER_SILENCE_SECONDS": str(SILENCE), "REPRISE_MAX_CONCURRENT_RUNS": "2"},
    )
    s.start()
    yield s
    s.stop()


@pytest.fixture
def c(served: Server) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=served.url, timeout=60) as client:
        yield client


def a_worker(c: httpx.Client, which: Callable[[dict[str, Any]], bool]) -> dict[str, Any]:
    """The first worker in /health that ``which`` is true of, once there is one."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        for worker in c.get("/health").json()["workers"]:
            if which(worker):
                return dict(worker)
        time.sleep(0.01)  # polling /health, bounded by the deadline
    raise AssertionError("no such worker within 60 s")


def worker_of(c: httpx.Client, run_id: str) -> dict[str, Any]:
    return a_worker(c, lambda w: w["job"] == run_id)


def started(c: httpx.Client, run_id: str) -> None:
    """Wait until the run has started an instruction (it is moving the robot)."""
    with c.stream("GET", f"/runs/{run_id}/events") as r:
        for line in r.iter_lines():
            if line.startswith("event: instruction_started"):
                return
    raise AssertionError(f"run {run_id} ended before it started an instruction")


def a_run_completes(c: httpx.Client) -> str:
    """A fresh run of the example completes (on a worker of its own); its worker's name."""
    run_id = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
    name = worker_of(c, run_id)["name"]
    follow(c, run_id)
    assert c.get(f"/runs/{run_id}").json()["status"] == "completed"
    return str(name)


@pytest.mark.parametrize(
    ("sig", "says"),
    [
        (signal.SIGKILL, "died: killed by SIGKILL"),  # kill -9, the out-of-memory killer
        (signal.SIGSEGV, "died: killed by SIGSEGV"),  # a crash in C (janus, PyBullet)
        (signal.SIGSTOP, f"stopped answering for {SILENCE:g} s and was ended"),  # a hang
    ],
    ids=["kill", "segfault", "hang"],
)
def test_a_run_whose_worker_dies_or_hangs_fails_saying_so(
    c: httpx.Client, sig: signal.Signals, says: str
) -> None:
    run_id = c.post("/runs", json={"source": LONG}).json()["id"]
    worker = worker_of(c, run_id)
    started(c, run_id)
    before = len(c.get(f"/runs/{run_id}/trace").json()["events"])
    os.kill(worker["pid"], sig)
    health = c.get("/health")  # answered at once, whatever the worker does
    assert health.status_code == 200
    # the models and a query need nothing of the run's worker: the latest models it sent
    # (before its first event, instruction 1 started: the arm should go above_pickup)
    assert "arm = above_pickup" in c.get(f"/runs/{run_id}/models").json()["expected"]
    q = c.post(f"/runs/{run_id}/query", json={"goal": "in_model(expected, arm = A)"})
    assert q.status_code == 200 and q.json()["answers"] == [{"A": "above_pickup"}], q.text
    events = follow(c, run_id)  # the stream ends with the run
    run = c.get(f"/runs/{run_id}").json()
    assert run["status"] == "failed", run
    assert says in run["reason"] and worker["name"] in run["reason"], run["reason"]
    assert len(events) >= before > 0  # the events up to the end are kept
    assert events == c.get(f"/runs/{run_id}/trace").json()["events"]
    assert "current" in c.get(f"/runs/{run_id}/models").json()  # the last models it sent
    assert a_run_completes(c) != worker["name"]  # another worker took its place
    assert all(w["pid"] != worker["pid"] for w in c.get("/health").json()["workers"])


def test_a_query_whose_worker_dies_is_422_and_the_next_is_answered(c: httpx.Client) -> None:
    run_id = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
    follow(c, run_id)
    slow = (  # searches long texts until it is cut off, about 2 s
        "numlist(1, 1000, L), atomic_list_concat(L, A), atom_string(A, S), "
        'between(1, inf, _), sub_string(S, _, _, _, "999x"), fail'
    )
    answer: dict[str, httpx.Response] = {}
    asking = threading.Thread(
        target=lambda: answer.update(r=c.post(f"/runs/{run_id}/query", json={"goal": slow}))
    )
    asking.start()
    worker = a_worker(c, lambda w: w["kind"] == "query" and w["job"] is not None)
    os.kill(worker["pid"], signal.SIGSEGV)
    asking.join(timeout=60)
    r = answer["r"]
    assert r.status_code == 422, r.text
    assert r.json()["detail"] == "the query's worker died: killed by SIGSEGV"
    again = c.post(f"/runs/{run_id}/query", json={"goal": "holds(arm = A)"})
    assert again.json() == {"answers": [{"A": "park"}], "truncated": False}


BUSY = (  # a sensor rule whose knowledge takes some hundredths of a second at every look
    "sensor_rule(attack_busy, if [knowing_that(attack_busy_now)] then attack_busy_seen).\n"
    "knowing_that(attack_busy_now) :- numlist(1, 50000, L),\n"
    "    forall(between(1, 40, _), copy_term(L-L-L-L, _)), fail."
)


def test_cancel_stops_a_run_while_a_rule_computes(c: httpx.Client) -> None:
    rule = c.post("/rules", json={"text": BUSY}).json()
    try:
        long = EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 20
        run_id = c.post("/runs", json={"source": long}).json()["id"]
        started(c, run_id)
        assert c.post(f"/runs/{run_id}/cancel").status_code == 200
        events = follow(c, run_id)
        run = c.get(f"/runs/{run_id}").json()
        assert run["status"] == "halted"
        assert run["reason"].startswith("cancelled by the user"), run["reason"]
        # it stopped in the instruction under way (or, on a loaded machine, the next),
        # not after the program's 50
        begun = [e["instruction"] for e in events if e["type"] == "instruction_started"]
        assert begun in ([1], [1, 2]), begun
    finally:
        assert c.delete(f"/rules/{rule['id']}").status_code == 204
    a_run_completes(c)


def no_workers(c: httpx.Client) -> set[int]:
    """End every worker (the next job starts a fresh one); their pids."""
    pids = {w["pid"] for w in c.get("/health").json()["workers"]}
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):  # one may be gone already
            os.kill(pid, signal.SIGKILL)
    return pids


def test_a_run_whose_worker_hangs_before_it_begins_goes_to_another(c: httpx.Client) -> None:
    gone = no_workers(c)
    run_id = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
    # a fresh worker for it, listed as soon as it is started, before it is ready
    first = a_worker(c, lambda w: w["job"] == run_id and w["pid"] not in gone)
    os.kill(first["pid"], signal.SIGSTOP)
    events = follow(c, run_id)
    run = c.get(f"/runs/{run_id}").json()
    assert run["status"] == "completed", run["reason"]
    assert events[-1]["type"] == "completed"
    assert first["pid"] not in [w["pid"] for w in c.get("/health").json()["workers"]]


def test_a_run_cancelled_while_its_worker_starts_does_not_run(c: httpx.Client) -> None:
    endless = EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 400
    cancelled = []
    for _ in range(5):  # each time the cancel comes as the fresh worker starts
        no_workers(c)
        run_id = c.post("/runs", json={"source": endless}).json()["id"]
        assert c.post(f"/runs/{run_id}/cancel").json()["status"] == "halted"
        assert follow(c, run_id) == []  # it never began
        reason = c.get(f"/runs/{run_id}").json()["reason"]
        assert reason == "cancelled by the user before it started"
        cancelled.append(run_id)
    deadline = time.monotonic() + 10  # the program would keep a worker busy for minutes
    while any(w["job"] in cancelled for w in c.get("/health").json()["workers"]):
        assert time.monotonic() < deadline, "a worker still carries out a cancelled run"
        time.sleep(0.05)  # polling /health, bounded by the deadline
    a_run_completes(c)


def test_a_worker_that_dies_while_its_run_is_cancelled_halts_the_run(c: httpx.Client) -> None:
    run_id = c.post("/runs", json={"source": LONG}).json()["id"]
    worker = worker_of(c, run_id)
    started(c, run_id)
    os.kill(worker["pid"], signal.SIGSTOP)  # it cannot stop by itself
    assert c.post(f"/runs/{run_id}/cancel").status_code == 200
    os.kill(worker["pid"], signal.SIGKILL)  # within the grace
    follow(c, run_id)
    run = c.get(f"/runs/{run_id}").json()
    assert run["status"] == "halted"
    assert run["reason"] == "cancelled by the user (its worker died meanwhile: killed by SIGKILL)"


def test_cancel_ends_a_worker_that_does_not_stop(c: httpx.Client) -> None:
    run_id = c.post("/runs", json={"source": LONG}).json()["id"]
    worker = worker_of(c, run_id)
    started(c, run_id)
    os.kill(worker["pid"], signal.SIGSTOP)  # it cannot hear the cancel
    assert c.post(f"/runs/{run_id}/cancel").status_code == 200
    follow(c, run_id)
    run = c.get(f"/runs/{run_id}").json()
    assert run["status"] == "halted"
    assert run["reason"] == (
        "cancelled by the user (its worker was ended: it did not stop within 0.5 s)"
    )
    a_run_completes(c)


def test_a_stopped_worker_holds_up_no_rule_change(c: httpx.Client) -> None:
    run_id = c.post("/runs", json={"source": LONG}).json()["id"]
    worker = worker_of(c, run_id)
    started(c, run_id)
    os.kill(worker["pid"], signal.SIGSTOP)  # it reads nothing more: its pipe fills up
    ids = []
    try:
        for k in range(24):  # about 350 KB to a worker that does not read
            text = "".join(
                f"knowing_that(attack_pad_{k}({j}, '{'a' * 1000}')).\n" for j in range(14)
            )
            r = c.post("/rules", json={"text": text}, timeout=10)
            assert r.status_code == 201, r.text
            ids.append(r.json()["id"])
        follow(c, run_id)  # it ends when the worker has been silent too long
        assert "stopped answering" in c.get(f"/runs/{run_id}").json()["reason"]
    finally:
        for rule_id in ids:
            assert c.delete(f"/rules/{rule_id}").status_code == 204
    a_run_completes(c)


DEEP = [  # what crashed the service when runs and queries lived in its process
    "format(atom(A), '~*c~*c', [20000, 0'[, 20000, 0']]), term_to_atom(_, A)",
    "numlist(1, 100000, L), foldl([_, A, f(A)]>>true, L, x, T)",
]


def test_deep_terms_leave_the_service_answering(c: httpx.Client, served: Server) -> None:
    run_id = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
    follow(c, run_id)
    for goal in DEEP:
        r = c.post(f"/runs/{run_id}/query", json={"goal": goal})
        assert r.status_code == 422 and "not in the rule vocabulary" in r.json()["detail"]
    # a term 60,000 deep, built by rules within the vocabulary, sorted, compared, answered
    deep = (
        "knowing_that(attack_deep(0, x)).\n"
        "knowing_that(attack_deep(N, f(T))) :- N > 0, M is N - 1, knowing_that(attack_deep(M, T))."
    )
    rule = c.post("/rules", json={"text": deep}).json()
    try:
        goal = "knowing_that(attack_deep(60000, T)), msort([T, T], [S, S]), S == T"
        q = c.post(f"/runs/{run_id}/query", json={"goal": goal})
        assert q.status_code == 200, q.text
        assert q.json()["answers"][0]["T"].endswith("f(...)" + ")" * 31)  # printed small
    finally:
        assert c.delete(f"/rules/{rule['id']}").status_code == 204
    assert served.proc is not None and served.proc.poll() is None
    assert c.get("/health").status_code == 200


def test_a_rule_reaches_workers_that_start_later(c: httpx.Client, served: Server) -> None:
    rule = c.post("/rules", json={"text": "knowing_that(attack_later(yes))."}).json()
    try:
        no_workers(c)
        run_id = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
        follow(c, run_id)
        q = c.post(f"/runs/{run_id}/query", json={"goal": "knowing_that(attack_later(X))"})
        assert q.json() == {"answers": [{"X": "yes"}], "truncated": False}
    finally:
        assert c.delete(f"/rules/{rule['id']}").status_code == 204
    q = c.post(f"/runs/{run_id}/query", json={"goal": "knowing_that(attack_later(X))"})
    assert q.json() == {"answers": [], "truncated": False}
