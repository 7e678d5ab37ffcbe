"""The README's campaigns on every robot, side by side: the same program, faults and seeds,
only the cell's robot differs. Prints, per campaign, each robot's outcomes and each fault
type's placed rate, with the difference from the default robot's (target: within 5 points)
and the silent failures (target: 0).

    .venv/bin/python bench/robots.py [TRIALS] [--json]

Each campaign is ``reprise campaign`` as a user runs it (two local workers), its report
written under ``bench/out/robots/``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from reprise.sim.robot import DEFAULT_ROBOT, robot_names

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "feeder_pick_place.rp"
COVERED = (
    "slip,missing_part,displaced_part,touch_sensor_stuck,size_variation:ds=-0.012..0.012,"
    "arm_offset:dx=-0.05..0.05;dy=-0.05..0.05;dz=-0.05..0.05"
)
CAMPAIGNS = {  # as the README's Results table runs them: (its folder, its arguments)
    "covered faults (seed 1)": ("covered", ["--seed", "1", "--faults", COVERED]),
    "every fault type, --vary cell (seed 2)": ("vary_cell", ["--seed", "2", "--vary", "cell"]),
    "every fault type, whole ranges (seed 1)": ("whole_ranges", ["--seed", "1"]),
}
TARGET_POINTS = 5.0


def campaign(robot: str, folder: str, args: list[str], trials: int) -> dict[str, Any]:
    out = ROOT / "bench" / "out" / "robots" / robot / folder
    command = [
        str(ROOT / ".venv" / "bin" / "reprise"),
        "campaign",
        str(EXAMPLE),
        "--trials",
        str(trials),
        "--robot",
        robot,
        "--out",
        str(out),
        "--json",
        *args,
    ]
    started = time.perf_counter()
    # exit 3 or 4: trials halted, or a silent failure: the report says which
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    if done.returncode not in (0, 3, 4):
        raise SystemExit(f"{' '.join(command)}: exit {done.returncode}: {done.stderr}")
    report: dict[str, Any] = json.loads(done.stdout)
    report["wall_seconds"] = round(time.perf_counter() - started, 1)
    return report


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    trials = int(args[0]) if args else 1000
    robots = robot_names()
    results = {
        name: {robot: campaign(robot, folder, extra, trials) for robot in robots}
        for name, (folder, extra) in CAMPAIGNS.items()
    }
    rows = []
    for name, by_robot in results.items():
        base = {f["fault_type"]: f for f in by_robot[DEFAULT_ROBOT]["by_fault"]}
        for robot, report in by_robot.items():
            faults = {f["fault_type"]: f for f in report["by_fault"]}
            rows.append(
                {
                    "campaign": name,
                    "robot": robot,
                    "outcomes": report["outcomes"],
                    "seconds": report["campaign"]["seconds"],
                    "placed_by_fault": {
                        t: [f["placed"], f["trials"]] for t, f in sorted(faults.items())
                    },
                    "points_from_default": {
                        t: round(100 * (f["success_rate"] - base[t]["success_rate"]), 1)
                        for t, f in sorted(faults.items())
                        if t in base
                    },
                }
            )
    if "--json" in sys.argv:
        print(json.dumps(rows, indent=2))
        return
    for row in rows:
        o = row["outcomes"]
        print(
            f"{row['campaign']:<42} {row['robot']:<7} placed {o['placed']:>4}  halted "
            f"{o['halted']:>4}  failed {o['failed']:>3}  silent {o['silent']:>2}  "
            f"{row['seconds']:>6.0f} s"
        )
        if row["robot"] != DEFAULT_ROBOT:
            worst = {t: d for t, d in row["points_from_default"].items() if abs(d) > TARGET_POINTS}
            print(
                "    placed rate by fault type, points from the default robot's: "
                + ", ".join(f"{t} {d:+g}" for t, d in row["points_from_default"].items())
                + (f"  (more than {TARGET_POINTS:g}: {', '.join(worst)})" if worst else "")
            )


if __name__ == "__main__":
    main()
