"""HTTP figures: how fast the service answers, idle and while robots run, against a bare app.

Starts, on free ports of 127.0.0.1, a bare FastAPI app (one ``async def``
route returning a constant, on plain uvicorn) and ``reprise serve`` with a
fresh data directory, and loads each from a second process: CLIENTS
keep-alive connections sending GET requests back to back for SECONDS.
The bare app and Reprise take turns, ROUNDS times; prints the medians of
requests per second and of latency percentiles, with the bare app as the
baseline, then:

- ``/health`` while two runs execute (the issue's 8 clients);
- one run alone (a program of 50 instructions with a slip to recover
  from), POST to its end, against the same run by a Monitor in this
  process (what a run cost before worker processes);
- two such runs at once, against one alone (below 2x: they spread over
  cores). The three take turns, REPEATS times; medians.

Stops both servers.

    .venv/bin/python bench/api.py [--seconds S] [--rounds R] [--clients N] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import parse_program
from reprise.bridge.runtime.monitor import Monitor
from tests.server.conftest import Server, follow, free_port

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "feeder_pick_place.rp"
LONG = EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 40
TIMED = EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 20
TIMED_FAULTS = ["slip@6"]
BARE = (
    "from fastapi import FastAPI\n"
    "app = FastAPI()\n"
    "@app.get('/health')\n"
    "async def health():\n"
    "    return {'status': 'ok'}\n"
)


# -- the load: raw HTTP/1.1 over keep-alive sockets, in a process of its own -------


async def _client(port: int, path: str, until: float, latencies: list[float]) -> None:
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    request = f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode()
    try:
        while time.perf_counter() < until:
            start = time.perf_counter()
            writer.write(request)
            head = await reader.readuntil(b"\r\n\r\n")
            length = next(
                int(line.split(b":", 1)[1])
                for line in head.split(b"\r\n")
                if line.lower().startswith(b"content-length:")
            )
            await reader.readexactly(length)
            if not head.startswith(b"HTTP/1.1 200"):
                raise RuntimeError(f"{path}: {head.splitlines()[0]!r}")
            latencies.append(time.perf_counter() - start)
    finally:
        writer.close()


def _load(port: int, path: str, clients: int, seconds: float, out: Any) -> None:
    latencies: list[float] = []
    until = time.perf_counter() + seconds

    async def main() -> None:
        await asyncio.gather(*(_client(port, path, until, latencies) for _ in range(clients)))

    asyncio.run(main())
    out.send(latencies)


def load(port: int, path: str, clients: int, seconds: float) -> dict[str, float]:
    """Requests per second and latency percentiles (ms) of GET ``path``."""
    here, there = multiprocessing.Pipe()
    loader = multiprocessing.Process(target=_load, args=(port, path, clients, seconds, there))
    loader.start()
    latencies = sorted(here.recv())
    loader.join()

    def pct(p: float) -> float:
        return round(latencies[min(len(latencies) - 1, int(p * len(latencies)))] * 1000, 2)

    return {"rps": round(len(latencies) / seconds), "p50_ms": pct(0.5), "p99_ms": pct(0.99)}


# -- the servers ----------------------------------------------------------------


class BareApp:
    def __init__(self, directory: Path) -> None:
        (directory / "bare_app.py").write_text(BARE)
        self.port = free_port()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "bare_app:app", "--port", str(self.port)],
            cwd=directory,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                httpx.get(f"http://127.0.0.1:{self.port}/health", timeout=1)
                return
            except httpx.TransportError:
                time.sleep(0.05)  # waiting for the port, bounded by the deadline
        raise RuntimeError("the bare app did not start")

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=30)


def run_to_end(c: httpx.Client, source: str, faults: list[str] | None = None) -> str:
    run_id = str(c.post("/runs", json={"source": source, "faults": faults or []}).json()["id"])
    follow(c, run_id)
    return run_id


def timed(action: Any) -> float:
    start = time.perf_counter()
    action()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    figures: dict[str, Any] = {
        "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores",
        "clients": args.clients,
        "seconds": args.seconds,
        "rounds": args.rounds,
    }
    with tempfile.TemporaryDirectory() as scratch:
        bare = BareApp(Path(scratch))
        server = Server(Path(scratch) / "data")
        server.start()
        try:
            with httpx.Client(base_url=server.url, timeout=120) as c:
                done = run_to_end(c, EXAMPLE.read_text())  # also starts a worker
                rounds: dict[str, list[dict[str, float]]] = {
                    "bare_health": [],
                    "health_idle": [],
                    "models_idle": [],
                }
                for _ in range(args.rounds):
                    for name, port, path in (
                        ("bare_health", bare.port, "/health"),
                        ("health_idle", server.port, "/health"),
                        ("models_idle", server.port, f"/runs/{done}/models"),
                    ):
                        rounds[name].append(load(port, path, args.clients, args.seconds))
                for name, taken in rounds.items():
                    figures[name] = {k: statistics.median(t[k] for t in taken) for k in taken[0]}
                # two long runs going: /health with 8 clients, as the issue measured it
                going = [c.post("/runs", json={"source": LONG}).json()["id"] for _ in range(2)]
                figures["health_two_runs"] = load(server.port, "/health", 8, args.seconds)
                statuses = [c.get(f"/runs/{r}").json()["status"] for r in going]
                figures["two_runs_were_running"] = statuses
                for r in going:
                    c.post(f"/runs/{r}/cancel")
                    follow(c, r)
                kb = KnowledgeBase()
                kb.setup()
                program = parse_program(TIMED, kb)
                body = {"source": TIMED, "faults": TIMED_FAULTS}

                def two() -> None:
                    ids = [c.post("/runs", json=body).json()["id"] for _ in range(2)]
                    for r in ids:
                        follow(c, r)

                ones, in_processes, boths = [], [], []
                for _ in range(args.repeats):
                    ones.append(timed(lambda: run_to_end(c, TIMED, TIMED_FAULTS)))
                    in_processes.append(
                        timed(lambda: Monitor(kb, program, faults=TIMED_FAULTS).run())
                    )
                    boths.append(timed(two))
                one, in_process, both = map(statistics.median, (ones, in_processes, boths))
        finally:
            server.stop()
            bare.stop()
    figures["one_run_s"] = round(one, 3)
    figures["one_run_in_process_s"] = round(in_process, 3)
    figures["two_runs_at_once_s"] = round(both, 3)
    bare_rps = figures["bare_health"]["rps"]
    figures["ratios"] = {
        "health_idle_vs_bare": round(figures["health_idle"]["rps"] / bare_rps, 2),
        "models_idle_vs_bare": round(figures["models_idle"]["rps"] / bare_rps, 2),
        "one_run_vs_in_process": round(one / in_process, 2),
        "two_runs_vs_one": round(both / one, 2),
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(
        f"{figures['machine']}; {args.clients} keep-alive clients, {args.seconds:g} s each, "
        f"medians of {args.rounds} rounds"
    )
    for name in ("bare_health", "health_idle", "models_idle", "health_two_runs"):
        f = figures[name]
        print(
            f"{name:18} {f['rps']:7,.0f} req/s  p50 {f['p50_ms']:6.2f} ms  "
            f"p99 {f['p99_ms']:6.2f} ms"
        )
    r = figures["ratios"]
    print(f"GET /health idle          : {r['health_idle_vs_bare']:.2f}x the bare app's req/s")
    print(f"GET /runs/{{id}}/models idle: {r['models_idle_vs_bare']:.2f}x the bare app's req/s")
    print(f"(the two runs were {', '.join(figures['two_runs_were_running'])} while measured)")
    print(
        f"one run, POST to end       : {one:.2f} s; in this process by a Monitor: "
        f"{in_process:.2f} s ({r['one_run_vs_in_process']:.2f}x)"
    )
    print(f"two runs at once           : {both:.2f} s ({r['two_runs_vs_one']:.2f}x one run)")


if __name__ == "__main__":
    main()
