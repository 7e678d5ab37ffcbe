"""How long a goal that never ends takes to be cut off, against the limit it is cut off by;
and how far past its budget monitoring goes before a run is stopped.

Each goal is a query of a run's models, asked N times (default 5) in this
process; the script prints the median and the worst wall time of each,
what stopped it, and the worst time over max_seconds_per_call: the margin
the README states (0.5 s) must be above it. The baseline is a query that
answers at once.

Then the budgets of monitoring (kb/settings.pl), each gone past by a rule
on the example program's runs: a look's inferences and its time (the goals
above, under a look's budget: the worst time over max_seconds_per_look), a
run's inferences and its time in the knowledge base (a rule costly at every
look: how much the run had spent past its budget when it was stopped).

    .venv/bin/python bench/limits.py [N]
"""

from __future__ import annotations

import contextlib
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from reprise.bridge.errors import KnowledgeError  # noqa: E402
from reprise.bridge.knowledge.kb import KnowledgeBase  # noqa: E402

# goal, and what should stop it
GOALS = [
    ("holds(F)", "nothing: the baseline"),
    ("repeat, fail", "inferences"),
    ("numlist(1, 100000, L), between(1, inf, _), msort(L, _), fail", "inferences: a sort checks"),
    (
        "numlist(1, 1000, L), atomic_list_concat(L, A), atom_string(A, S), "
        'between(1, inf, _), sub_string(S, _, _, _, "999x"), fail',
        "searching long texts",
    ),
    ("numlist(1, 50000, L), between(1, inf, _), copy_term(L-L-L-L, _), fail", "time"),
    ("numlist(1, 100000, L), findall(L, between(1, inf, _), _)", "stacks"),
    ("between(1, inf, N), X is 2 ** 8000 * N, fail", "inferences, big integers"),
    ("X is 7 ** 100000", "integer size"),
    ("length(_, 1000000000)", "list length"),
]


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    kb = KnowledgeBase()
    kb.setup()
    limit = float(kb.setting("max_seconds_per_call"))
    run = "bench-limits"
    kb.load_models(
        run,
        [{"kind": "frame", "name": "park", "line": 1, "at": [0.3, 0.0, 0.4]}],
        {"initial": [], "expected": [], "current": ["arm = park", "clear_hand"]},
    )
    print(f"{platform.node()}, {platform.processor() or platform.machine()}; {n} runs each")
    print(f"max_seconds_per_call: {limit} s")
    worst_over = 0.0
    for goal, stopper in GOALS:
        times, said = [], "answered"
        for _ in range(n):
            start = time.perf_counter()
            try:
                kb.query(run, goal, 5)
            except KnowledgeError as e:
                said = str(e).split(":")[0][:48]
            times.append(time.perf_counter() - start)
        worst_over = max(worst_over, max(times) - limit)
        print(
            f"{statistics.median(times):7.3f} s median {max(times):7.3f} s worst  "
            f"{goal[:58]:58}  {stopper}: {said}"
        )
    print(f"worst time over the limit: {max(0.0, worst_over):.3f} s")
    rules = sum(len(stratum) for stratum in kb.sensor_strata())
    look = float(kb.setting("max_seconds_per_look")) + rules * float(
        kb.setting("max_seconds_per_look_rule")
    )
    worst_look = 0.0
    for goal, _ in GOALS[1:]:
        for _ in range(n):
            start = time.perf_counter()
            with contextlib.suppress(KnowledgeError):  # a look's budget cuts it off
                kb._call("query(Run, T, 5, R)", budget="look", Run=run, T=goal)
            worst_look = max(worst_look, time.perf_counter() - start - look)
    kb.end_run(run)
    print(
        f"the same goals as looks: worst time over max_seconds_per_look and "
        f"max_seconds_per_look_rule for {rules} sensor rules ({look:.4f} s): "
        f"{max(0.0, worst_look):.3f} s"
    )
    budgets(kb)


def budgets(kb: KnowledgeBase) -> None:
    """Runs of the example with a rule that costs much at every look: where each stops."""
    from reprise.bridge.knowledge.language import parse_program
    from reprise.bridge.runtime.monitor import Monitor

    program_text = (ROOT / "examples" / "feeder_pick_place.rp").read_text()
    costly = (
        "sensor_rule(bench_costly, if [gripper_width(W), bench_burn(W), W < 0]"
        " then fingers_stalled).\n"
        "knowing_that(bench_burn(W)) :- atom_number(A, W), atom_length(A, _), {burn}."
    )
    cases = [
        ("a look's inferences", "\\+ (between(1, 4000000, _), fail)"),
        ("a run's inferences", "\\+ (between(1, 300000, _), fail)"),
        # wall time with few inferences: copying a long list, in C
        ("a run's time", "length(L, 100000), copy_term([L, L, L, L, L, L, L, L], _)"),
    ]
    for what, burn in cases:
        kb.add_rules(costly.format(burn=burn), "bench-costly", kb.rule_set_version() + 1)
        try:
            program = parse_program(program_text, kb)
            start = time.perf_counter()
            r = Monitor(kb, program).run()
            took = time.perf_counter() - start
        finally:
            kb.remove_rules("bench-costly", kb.rule_set_version() + 1)
        cut = next((e for e in r.events if e["type"] == "rule_cut_off"), {})
        if "budget" not in cut:  # a look: cut off by the inference limit, where it is
            past = "at its limit, exactly (an inference limit)"
        elif isinstance(cut["budget"], float):
            past = f"{cut['spent'] - cut['budget']:.3f} s past its budget of {cut['budget']} s"
        else:
            over = cut["spent"] - cut["budget"]
            past = f"{over:,} inferences past its budget of {cut['budget']:,}"
        print(
            f"{what}: stopped after {took:.2f} s (simulated {cut.get('t', 0):.2f} s) by "
            f"{cut.get('limit', r.status)}: {past}"
        )


if __name__ == "__main__":
    main()
