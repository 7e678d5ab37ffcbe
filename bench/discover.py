"""Discovery's worth, measured: rules learnt on the example program alone, then judged on
fresh-seed campaigns of every fault type on the example and on every program of
``examples/layouts/`` (which the search never saw), without and with the rules.

Prints, per program and fault type, placed before and after (of the same trials: the
same seeds, the rules in force or not), silent failures, and the discovery's wall time;
then the totals. The rules found are printed too, and written to ``--out`` (rules.pl,
report.json of the discovery).

    .venv/bin/python bench/discover.py [--trials N] [--per-type N] [--seed S]
        [--workers W] [--out DIR] [--json]

``--trials``: the discovery's campaign on the example (default 150); ``--per-type``: the
fresh trials of each fault type on each program, before and after (default 20).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

from reprise.bridge.campaigns import discover as discovery
from reprise.bridge.campaigns import draws
from reprise.bridge.campaigns import trials as campaign
from reprise.bridge.engines.messages import RuleChange
from reprise.bridge.knowledge.cell_check import load_program
from reprise.bridge.knowledge.kb import KnowledgeBase

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "feeder_pick_place.rp"
PROGRAMS = [EXAMPLE, *sorted((ROOT / "examples" / "layouts").glob("*.rp"))]
KEYS = ("trials", "before", "after", "silent_before", "silent_after", "stopped")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=150)
    parser.add_argument("--per-type", type=int, default=20)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--budget", type=float, default=20.0, help="minutes (default 20)")
    parser.add_argument("--out", type=Path, default=Path("/tmp/reprise-bench-discover"))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    kb = KnowledgeBase()
    kb.setup()
    every = draws.parse_fault_choices([])
    example = load_program(EXAMPLE.read_text(), kb)
    search = discovery.Search(
        program=example,
        program_path=str(EXAMPLE.relative_to(ROOT)),
        choices=every,
        every=every,
        trials=args.trials,
        seed=args.seed,
        vary=False,
        budget_seconds=args.budget * 60,
        held_out=args.per_type,
        regression=20 * len(every),
    )
    with campaign.executor("local", args.workers, [], None) as pool:
        started = time.monotonic()
        found = discovery.discover(search, kb, pool, 2 * args.workers)
        learnt = time.monotonic() - started
        discovery.write(found, args.out)
        rules = found["accepted_rules"]
        # fresh trials of every fault type on every program, the same before and after
        rows: list[dict[str, Any]] = []
        version = pool.rules_version
        for path in PROGRAMS:
            program = load_program(path.read_text(), kb)
            trials = draws.plan(
                program, kb, args.per_type * len(every), every, args.seed + 1000, False
            )
            before = campaign.run_trials(trials, ["full"], pool, 2 * args.workers, kb)
            for n, text in enumerate(rules):
                version += 1
                pool.rule_changed(RuleChange("add", f"bench:{n}", version, text))
            after = campaign.run_trials(trials, ["full"], pool, 2 * args.workers, kb)
            for n in range(len(rules)):
                version += 1
                pool.rule_changed(RuleChange("remove", f"bench:{n}", version))
            rows += _rows(path.stem, before, after)
    totals = _totals(rows)
    result = {
        "machine": f"{platform.node()} {platform.machine()}, {args.workers} workers",
        "discovery_seconds": round(learnt, 1),
        "discovery_runs": found["runs"],
        "rules": rules,
        "unfixed": [
            {"fault_type": u["fault_type"], "goals": u["goals"], "trials": u["trials"]}
            for u in found["unfixed"]
        ],
        "rows": rows,
        "totals": totals,
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{result['machine']}; discovery on {EXAMPLE.name}: {learnt:.0f} s, {found['runs']} runs")
    print(f"rules accepted ({len(rules)}):")
    for text in rules:
        print(f"    {text}")
    print()
    print(f"{'program':<20}{'fault':<20}{'before':>10}{'after':>10}{'silent':>8}{'stopped':>9}")
    for r in rows:
        print(
            f"{r['program']:<20}{r['fault_type']:<20}{r['before']:>4}/{r['trials']:<5}"
            f"{r['after']:>4}/{r['trials']:<5}{r['silent_after']:>8}{r['stopped']:>9}"
        )
    print()
    for t, r in totals.items():
        print(
            f"{t:<20} placed {r['before']}/{r['trials']} -> {r['after']}/{r['trials']}, "
            f"silent {r['silent_after']}, stopped at the first sign {r['stopped']}"
        )


def _rows(name: str, before: list[dict[str, Any]], after: list[dict[str, Any]]) -> list[Any]:
    counts: dict[str, Counter[str]] = defaultdict(Counter)
    for e in before:
        counts[e["fault_type"]]["trials"] += 1
        counts[e["fault_type"]]["before"] += e["outcome"] == "placed"
        counts[e["fault_type"]]["silent_before"] += e["outcome"] == "silent"
    for e in after:
        counts[e["fault_type"]]["after"] += e["outcome"] == "placed"
        counts[e["fault_type"]]["silent_after"] += e["outcome"] == "silent"
        # halted by a stop rule found: at the first sign, saying what held
        counts[e["fault_type"]]["stopped"] += any(r.endswith("_stop") for r in e["rules"])
    return [
        {
            "program": name,
            "fault_type": t,
            **{k: c[k] for k in KEYS},
        }
        for t, c in sorted(counts.items())
    ]


def _totals(rows: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    totals: dict[str, Counter[str]] = defaultdict(Counter)
    for r in rows:
        for key in KEYS:
            totals[r["fault_type"]][key] += r[key]
            totals["all"][key] += r[key]
    return {t: dict(c) for t, c in totals.items()}


if __name__ == "__main__":
    main()
