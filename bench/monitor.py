"""What monitoring costs, per look and per run, and how it scales with rules (issue 9).

In this process, over the example program (medians over runs that take
turns):

- ``ratio_full_vs_none``: wall time of a run with monitor ``full`` against
  the same run with ``none``;
- ``checks_per_sim_second``: looks at the sensors per simulated second of
  motion;
- ``check_p50_us`` and ``interpret_p50_us``: one look (``observe``: read the
  sensors into CurrentModel through the sensor rules, compare); today every
  look is a full interpretation, so both are the same figure;
- ``slip_detection_latency_s``: simulated time from the slip to
  ``error_detected``;
- ``plan_p50_ms``: one recovery plan (the slip's);
- ``scale``: the look and the plan with 10,000 (and, with ``--big``,
  100,000) extra sensor rules and as many extra recovery rules, none of
  which ever applies (or how the run ended, when a look is cut off).

    .venv/bin/python bench/monitor.py [--runs N] [--big] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bridge.errors import KnowledgeError
from bridge.kb import KnowledgeBase
from bridge.language import Program, parse_program
from bridge.monitor import Monitor, RunResult

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "feeder_pick_place.rp"
CHUNK = 10_000  # rules added in one text (a text is checked within one call's limits)


class Timed:
    """Wraps one method of the knowledge base, keeping how long each call took."""

    def __init__(self, kb: KnowledgeBase, name: str) -> None:
        self.kb, self.name = kb, name
        self.original: Callable[..., Any] = getattr(kb, name)
        self.seconds: list[float] = []
        self.phases: list[str] = []

    def __enter__(self) -> Timed:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            answer = self.original(*args, **kwargs)
            self.seconds.append(time.perf_counter() - start)
            self.phases.append(str(args[3]) if len(args) > 3 else "")
            return answer

        setattr(self.kb, self.name, timed)
        return self

    def __exit__(self, *exc: object) -> None:
        delattr(self.kb, self.name)  # the class's own method again


def run(kb: KnowledgeBase, program: Program, faults: list[str], mode: str) -> RunResult:
    result = Monitor(kb, program, faults=faults, mode=mode).run()
    assert result.status == "completed", result.reason
    return result


def looks(kb: KnowledgeBase, program: Program, runs: int) -> tuple[list[float], list[str]]:
    with Timed(kb, "observe") as observe:
        for _ in range(runs):
            run(kb, program, [], "full")
    return observe.seconds, observe.phases


def plans(kb: KnowledgeBase, program: Program, runs: int) -> list[float]:
    with Timed(kb, "plan") as plan:
        for _ in range(runs):
            run(kb, program, ["slip@6"], "full")
    return plan.seconds


def add_inert_rules(kb: KnowledgeBase, n: int, start: int) -> None:
    """n sensor rules and n recovery rules that never apply, as rule texts of CHUNK."""
    version = kb.rule_set_version()
    for first in range(start, start + n, CHUNK):
        ks = range(first, min(first + CHUNK, start + n))
        sensor = "".join(
            f"sensor_rule(inert_{k}, if [finger_touch(inert_{k})] then inert_seen_{k}).\n"
            for k in ks
        )
        recovery = "".join(
            f"recovery_rule(inert_r_{k}, to_obtain [inert_goal_{k}] when [clear_hand] "
            "do [open_hand(0.08)]).\n"
            for k in ks
        )
        try:
            version += 1
            kb.add_rules(sensor, f"bench-sensor-{first}", version)
            version += 1
            kb.add_rules(recovery, f"bench-recovery-{first}", version)
        except KnowledgeError as e:
            raise KnowledgeError(f"with {first:,} of each in: {e}") from None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--big", action="store_true", help="also 100,000 extra rules of each")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    kb = KnowledgeBase()
    kb.setup()
    program = parse_program(EXAMPLE.read_text(), kb)
    run(kb, program, [], "full")  # warm-up: Prolog and PyBullet loaded
    full, none = [], []
    for _ in range(args.runs):  # taking turns
        for mode, times in (("full", full), ("none", none)):
            start = time.perf_counter()
            run(kb, program, [], mode)
            times.append(time.perf_counter() - start)
    seconds, phases = looks(kb, program, 1)
    motion = [s for s, p in zip(seconds, phases, strict=True) if p == "during"]
    sim_seconds = run(kb, program, [], "full").events[-1]["t"]  # all of it is motion
    slip = run(kb, program, ["slip@6"], "full")
    (injected,) = [e for e in slip.events if e["type"] == "fault_injected"]
    detected = next(e for e in slip.events if e["type"] == "error_detected")
    figures: dict[str, Any] = {
        "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores",
        "runs": args.runs,
        "ratio_full_vs_none": round(statistics.median(full) / statistics.median(none), 3),
        "checks_per_sim_second": round(len(motion) / sim_seconds, 1),
        "check_p50_us": round(statistics.median(motion) * 1e6, 1),
        "interpret_p50_us": round(statistics.median(motion) * 1e6, 1),
        "slip_detection_latency_s": round(detected["t"] - injected["t"], 4),
        "plan_p50_ms": round(statistics.median(plans(kb, program, args.runs)) * 1e3, 3),
        "scale": {},
    }
    added = 0
    for n in (10_000, 100_000) if args.big else (10_000,):
        try:
            add_inert_rules(kb, n - added, added)
        except KnowledgeError as e:  # adding rules is itself cut off past some number
            figures["scale"][str(n)] = {"run": f"adding the rules was cut off: {e}"}
            break
        added = n
        try:
            seconds, phases = looks(kb, program, 1)
        except AssertionError as e:  # the run did not complete: a look was cut off
            figures["scale"][str(n)] = {"run": str(e)}
            continue
        during = [s for s, p in zip(seconds, phases, strict=True) if p == "during"]
        figures["scale"][str(n)] = {
            "check_p50_us": round(statistics.median(during) * 1e6, 1),
            "plan_p50_ms": round(statistics.median(plans(kb, program, 3)) * 1e3, 3),
        }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"{figures['machine']}; medians over {args.runs} runs taking turns")
    for key in (
        "ratio_full_vs_none",
        "checks_per_sim_second",
        "check_p50_us",
        "interpret_p50_us",
        "slip_detection_latency_s",
        "plan_p50_ms",
    ):
        print(f"{key:26} {figures[key]}")
    for n, f in figures["scale"].items():
        if "run" in f:
            print(f"with {int(n):,} extra sensor and recovery rules: {f['run']}")
            continue
        print(
            f"with {int(n):,} extra sensor and recovery rules: look p50 {f['check_p50_us']} us, "
            f"plan p50 {f['plan_p50_ms']} ms"
        )


if __name__ == "__main__":
    main()
