"""HTTP figures: time to answer GET /runs/{id}/models, and to add (and remove) a rule.

Starts ``reprise serve`` on a free port of 127.0.0.1 with a fresh data
directory, makes N requests of each kind (default 200) and prints medians,
with GET /health in the same server as the baseline. Stops the server.

    .venv/bin/python bench/api.py [N]
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from tests.server.conftest import Server

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "feeder_pick_place.rp"
RULE = "knowing_that(bench_fact(X)) :- holds(arm = X)."


def median_ms(n: int, request: Callable[[], httpx.Response], expect: int) -> float:
    times = []
    for _ in range(n):
        start = time.perf_counter()
        r = request()
        times.append(time.perf_counter() - start)
        assert r.status_code == expect, r.text
    return statistics.median(times) * 1000


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    with tempfile.TemporaryDirectory() as data:
        server = Server(Path(data))
        server.start()
        try:
            with httpx.Client(base_url=server.url, timeout=30) as c:
                health = median_ms(n, lambda: c.get("/health"), 200)
                long_run = (
                    EXAMPLE.read_text() + "MOVE ARM TO above_pickup\nMOVE ARM TO park\n" * 200
                )
                live = c.post("/runs", json={"source": long_run}).json()["id"]
                while c.get(f"/runs/{live}").json()["status"] == "pending":
                    time.sleep(0.01)  # bounded by the run starting (a worker is free)
                during = median_ms(n, lambda: c.get(f"/runs/{live}/models"), 200)
                c.post(f"/runs/{live}/cancel")
                done = c.post("/runs", json={"source": EXAMPLE.read_text()}).json()["id"]
                with c.stream("GET", f"/runs/{done}/events") as r:
                    for _ in r.iter_lines():
                        pass
                after = median_ms(n, lambda: c.get(f"/runs/{done}/models"), 200)
                ids: list[str] = []

                def add() -> httpx.Response:
                    r = c.post("/rules", json={"text": RULE})
                    ids.append(r.json()["id"])
                    return r

                adding = median_ms(n, add, 201)
                removing = median_ms(n, lambda: c.delete(f"/rules/{ids.pop()}"), 204)
        finally:
            server.stop()
    print(f"requests per case: {n} (medians, real uvicorn on 127.0.0.1)")
    print(f"GET /health                    : {health:6.2f} ms (baseline)")
    print(f"GET /runs/{{id}}/models, live    : {during:6.2f} ms ({during / health:.1f}x health)")
    print(f"GET /runs/{{id}}/models, finished: {after:6.2f} ms ({after / health:.1f}x health)")
    print(f"POST /rules                    : {adding:6.2f} ms ({adding / health:.1f}x health)")
    print(
        f"DELETE /rules/{{id}}             : {removing:6.2f} ms ({removing / health:.1f}x health)"
    )


if __name__ == "__main__":
    main()
