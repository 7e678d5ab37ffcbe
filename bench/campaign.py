"""Campaign throughput: trials per minute on the local pool and on a local Ray, 1 and 2 workers.

The same trials (the example program, every fault type, seed 1) run on each
executor in turn, for several rounds; each round times the trials after a
warm-up run per worker (the workers are started and have loaded SWI-Prolog
and PyBullet). Prints, for each executor, the median trials per minute,
the ratio of two workers to one (the target on this 2-core machine:
1.8x), and whether every trial came out the same on each.

    .venv/bin/python bench/campaign.py [--trials N] [--rounds R] [--no-ray] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from reprise.bridge.campaigns import draws
from reprise.bridge.campaigns import trials as campaign
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import parse_program

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "feeder_pick_place.rp"


def once(
    engine: str, workers: int, trials: list[draws.Trial], kb: KnowledgeBase
) -> tuple[float, list[Any]]:
    """Seconds for the trials on a fresh executor (after a warm-up run per worker), and
    what each came to."""
    with campaign.executor(engine, workers, []) as pool:
        campaign.run_trials(trials[:workers], ["full"], pool, workers, kb)  # workers started
        start = time.perf_counter()
        entries = campaign.run_trials(trials, ["full"], pool, 2 * workers, kb)
        took = time.perf_counter() - start
    same = [(e["trial"], e["outcome"], e["reason"], e["detection"]) for e in entries]
    return took, same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--no-ray", action="store_true", help="the local pool only")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    kb = KnowledgeBase()
    kb.setup()
    program = parse_program(EXAMPLE.read_text(), kb)
    trials = draws.plan(program, kb, args.trials, draws.parse_fault_choices([]), 1, False)
    setups = [("local", 1), ("local", 2)] + ([] if args.no_ray else [("ray", 1), ("ray", 2)])
    seconds: dict[str, list[float]] = {f"{e}_{w}": [] for e, w in setups}
    outcomes: dict[str, list[Any]] = {}
    for _ in range(args.rounds):  # taking turns: the VM's speed drifts over minutes
        for engine, workers in setups:
            took, same = once(engine, workers, trials, kb)
            seconds[f"{engine}_{workers}"].append(took)
            outcomes.setdefault(f"{engine}_{workers}", same)
    per_minute = {k: round(60 * args.trials / statistics.median(v), 1) for k, v in seconds.items()}
    figures: dict[str, Any] = {
        "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores",
        "command": "bench/campaign.py " + " ".join(sys.argv[1:]),
        "trials": args.trials,
        "rounds": args.rounds,
        "trials_per_minute": per_minute,
        "two_vs_one_local": round(per_minute["local_2"] / per_minute["local_1"], 2),
        "same_outcomes_everywhere": all(o == outcomes["local_1"] for o in outcomes.values()),
    }
    if not args.no_ray:
        figures["two_vs_one_ray"] = round(per_minute["ray_2"] / per_minute["ray_1"], 2)
        figures["ray_vs_local_2"] = round(per_minute["ray_2"] / per_minute["local_2"], 2)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"{figures['machine']}: {args.trials} trials, {args.rounds} rounds (medians)")
    for key, rate in per_minute.items():
        print(f"{key:<8} {rate:8.1f} trials/min")
    print(f"two workers against one, local: {figures['two_vs_one_local']}x")
    if not args.no_ray:
        print(f"two workers against one, ray:   {figures['two_vs_one_ray']}x")
    print(f"the same outcome for every trial on each: {figures['same_outcomes_everywhere']}")


if __name__ == "__main__":
    main()
