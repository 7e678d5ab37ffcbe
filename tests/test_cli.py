"""The ``reprise`` command line, run as a user runs it (a real process)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.conftest import EXAMPLE, ROOT

REPRISE = [sys.executable, "-m", "bridge.cli"]


def reprise(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*REPRISE, *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=120
    )


def test_slip_json_names_the_rule_and_the_placed_part() -> None:
    p = reprise("run", EXAMPLE, "--fault", "slip@6", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)  # nothing but the JSON object on stdout
    assert out["status"] == "completed"
    assert "regrasp_next" in [e.get("rule") for e in out["events"]]
    assert out["final_world"]["on_fixture"] == ["cube2"]
    assert set(out["final_models"]) == {"initial", "expected", "current"}
    assert [e["seq"] for e in out["events"]] == list(range(1, len(out["events"]) + 1))


def test_slip_without_monitor_completes_but_places_nothing() -> None:
    p = reprise("run", EXAMPLE, "--fault", "slip@6", "--monitor", "none", "--json")
    assert p.returncode == 0
    out = json.loads(p.stdout)
    assert out["status"] == "completed"
    assert out["final_world"]["on_fixture"] == []


def test_halted_run_exits_3_with_the_reason() -> None:
    p = reprise("run", EXAMPLE, "--fault", "gripper_jam@8")
    assert p.returncode == 3
    assert "halted: instruction 8: no recovery rule applies" in p.stdout


def test_bad_fault_spec_exits_2() -> None:
    p = reprise("run", EXAMPLE, "--fault", "slip@4")
    assert p.returncode == 2
    assert "slip happens during a MOVE instruction; instruction 4 is not one" in p.stderr


def test_bad_program_exits_2_with_line_and_column(tmp_path: Path) -> None:
    bad = tmp_path / "bad.rp"
    bad.write_text("FRAME a AT (0, 0, 0.3)\nMOVE ARM TO b\n")
    p = reprise("run", bad)
    assert p.returncode == 2
    assert "line 2, column 13: frame b is not declared" in p.stderr
    assert reprise("check", tmp_path / "missing.rp").returncode == 2


def test_check_with_coverage_lists_the_knowledge_gaps() -> None:
    p = reprise("check", EXAMPLE, "--coverage")
    assert p.returncode == 0
    assert p.stdout.startswith("10 instructions, 7 declarations: ok")
    close = p.stdout.split("CLOSE HAND TO 0.05")[1].split("line ")[0]
    assert "needs: clear_hand" in close
    assert (
        "no recovery rule obtains: grasp_missed_at = _, object_picked_up_at = _, object_size = 0.05, clear_hand"
        in close
    )
