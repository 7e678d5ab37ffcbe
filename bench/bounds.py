"""Memory and answers under readers of the largest run the limits allow.

Starts ``reprise serve`` on a free port of 127.0.0.1 with a fresh data
directory, and makes the largest run it can (within every limit): a sensor
rule concluding, at every reading, as much text as the rules users added
may (``max_model_size``, 64 Ki characters), so that each of the run's key
moments stores three models of that size; and faults at every move, so that
it has as many key moments as a run gets. Then READERS threads read its
moments, trace, live-event stream and models, each request after the last,
for SECONDS, while another client asks ``/health`` every 20 ms. Prints the
server's resident memory (sampled every 0.1 s: before the readers, the most
while they read, and after), ``/health`` latency percentiles, and how many
reads each kind of request made and how large its answer was.

Stops the server.

    .venv/bin/python bench/bounds.py [--readers N] [--seconds S] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from tests.server.conftest import Server, follow

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "feeder_pick_place.rp"
# 40 facts of 1,500 characters at every reading: 60,000 of the 65,536 a reading may add
BIG = (
    "sensor_rule(bench_big, if [gripper_width(_), knowing_that(bench_text(K, T))]\n"
    "    then bench_note(K, T)).\n"
    f"knowing_that(bench_text(K, T)) :- between(1, 40, K), atom_concat(K, '{'x' * 1500}', T).\n"
)
# 16 faults (max_faults), each one recovered from: a key moment at each fault, each error
# and each recovery
FAULTS = [
    "arm_offset@1:dx=0.01",
    "over_close@2",
    "arm_offset@3:dy=0.006",
    "displaced_part@3:slot=2,dx=0.02",
    "arm_offset@5:dx=0.008",
    "slip@6",
    "arm_offset@7:dx=0.006",
    "arm_offset@6:dy=0.006",
    "arm_offset@9:dy=0.006",
    "arm_offset@10:dx=0.01",
    "arm_offset@1:dz=0.01",
    "arm_offset@3:dx=-0.006",
    "arm_offset@5:dy=-0.008",
    "arm_offset@7:dz=0.006",
    "arm_offset@9:dx=-0.006",
    "arm_offset@10:dy=-0.01",
]


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def largest_run(c: httpx.Client) -> str:
    r = c.post("/rules", json={"text": BIG})
    r.raise_for_status()
    program = c.post("/programs", json={"name": "bench", "source": EXAMPLE.read_text()})
    program.raise_for_status()
    run = c.post(
        "/runs", json={"program_id": program.json()["id"], "faults": FAULTS, "seed": 1}
    ).json()
    follow(c, run["id"])
    return str(run["id"])


def read_all(url: str, rid: str, kind: str, stop: threading.Event, seen: dict[str, Any]) -> None:
    paths = {
        "moments": f"/runs/{rid}/moments",
        "trace": f"/runs/{rid}/trace",
        "models": f"/runs/{rid}/models",
        "events": f"/runs/{rid}/events",
    }
    with httpx.Client(base_url=url, timeout=120) as c:
        while not stop.is_set():
            if kind == "events":
                with c.stream("GET", paths[kind]) as r:
                    size = sum(len(chunk) for chunk in r.iter_bytes())
            else:
                r = c.get(paths[kind])
                size = len(r.content)
            with threading.Lock():
                seen[kind]["reads"] += 1
                seen[kind]["bytes"] = size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--readers", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        server = Server(Path(tmp) / "data")
        server.start()
        try:
            assert server.proc is not None
            pid = server.proc.pid
            with httpx.Client(base_url=server.url, timeout=120) as c:
                rid = largest_run(c)
                run = c.get(f"/runs/{rid}").json()
                moments = len(c.get(f"/runs/{rid}/moments").json()["moments"])
            before = rss_kb(pid)
            stop = threading.Event()
            kinds = ["moments", "trace", "events", "models"]
            seen: dict[str, Any] = {k: {"reads": 0, "bytes": 0} for k in kinds}
            readers = [
                threading.Thread(target=read_all, args=(server.url, rid, kinds[n % 4], stop, seen))
                for n in range(args.readers)
            ]
            peak = before
            health: list[float] = []
            for t in readers:
                t.start()
            ends = time.monotonic() + args.seconds
            with httpx.Client(base_url=server.url, timeout=10) as h:
                next_sample = 0.0
                while time.monotonic() < ends:
                    t0 = time.perf_counter()
                    h.get("/health").raise_for_status()
                    health.append((time.perf_counter() - t0) * 1000)
                    if time.monotonic() >= next_sample:
                        peak = max(peak, rss_kb(pid))
                        next_sample = time.monotonic() + 0.1
                    time.sleep(0.02)  # /health every 20 ms, as a dashboard's poll would not
            stop.set()
            for t in readers:
                t.join()
            after = rss_kb(pid)
        finally:
            server.stop()
    health.sort()
    figures = {
        "run": {"status": run["status"], "key_moments": moments},
        "readers": args.readers,
        "seconds": args.seconds,
        "server_rss_mb": {
            "before": round(before / 1024, 1),
            "peak": round(peak / 1024, 1),
            "after": round(after / 1024, 1),
        },
        "health_ms": {
            "p50": round(statistics.median(health), 2),
            "p99": round(health[int(0.99 * (len(health) - 1))], 2),
            "max": round(health[-1], 2),
            "samples": len(health),
        },
        "reads": seen,
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    rss = figures["server_rss_mb"]
    print(f"the run: {run['status']}, {moments} key moments")
    print(
        f"server memory: {rss['before']} MB before, {rss['peak']} MB at most while "
        f"{args.readers} readers read for {args.seconds:g} s, {rss['after']} MB after"
    )
    hm = figures["health_ms"]
    print(f"/health: p50 {hm['p50']} ms, p99 {hm['p99']} ms, max {hm['max']} ms")
    for kind, s in seen.items():
        print(f"  {kind}: {s['reads']} reads of {s['bytes']:,} bytes")


if __name__ == "__main__":
    main()
