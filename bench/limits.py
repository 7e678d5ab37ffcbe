"""How long a goal that never ends takes to be cut off, against the limit it is cut off by.

Each goal is a query of a run's models, asked N times (default 5) in this
process; the script prints the median and the worst wall time of each,
what stopped it, and the worst time over max_seconds_per_call: the margin
the README states (0.5 s) must be above it. The baseline is a query that
answers at once.

    .venv/bin/python bench/limits.py [N]
"""

from __future__ import annotations

import platform
import statistics
import sys
import time

from bridge.errors import KnowledgeError
from bridge.kb import KnowledgeBase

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
    kb.end_run(run)
    print(f"worst time over the limit: {max(0.0, worst_over):.3f} s")


if __name__ == "__main__":
    main()
