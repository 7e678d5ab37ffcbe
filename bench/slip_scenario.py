"""How long the slip scenario takes, against the same program with no fault.

Runs each in this process N times (default 5) after one warm-up run and
prints the median wall times and their ratio: what monitoring and
recovery cost over a plain run.

    .venv/bin/python bench/slip_scenario.py [N]
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import parse_program
from reprise.bridge.runtime.monitor import Monitor

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "feeder_pick_place.rp"


def median_seconds(kb: KnowledgeBase, faults: list[str], mode: str, n: int) -> float:
    program = parse_program(EXAMPLE.read_text(), kb)
    times = []
    for _ in range(n):
        start = time.perf_counter()
        result = Monitor(kb, program, faults=faults, mode=mode).run()
        times.append(time.perf_counter() - start)
        assert result.status == "completed", result.reason
    return statistics.median(times)


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    kb = KnowledgeBase()
    kb.setup()
    median_seconds(kb, [], "full", 1)  # warm-up: Prolog and PyBullet loaded
    baseline = median_seconds(kb, [], "none", n)
    plain = median_seconds(kb, [], "full", n)
    slip = median_seconds(kb, ["slip@6"], "full", n)
    print(f"runs per case: {n} (medians)")
    print(f"no fault, monitor none : {baseline:.3f} s")
    print(f"no fault, monitor full : {plain:.3f} s  ({plain / baseline:.2f}x none)")
    print(f"slip@6,   monitor full : {slip:.3f} s  ({slip / baseline:.2f}x none)")


if __name__ == "__main__":
    main()
