"""Discovery: candidates from the knowledge, the statistics a rule is judged by, and the
command end to end (a rule found, proven, written, and taken by the next campaign)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from reprise.bridge.campaigns.discover import _harm, wilson
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import Program
from tests.conftest import EXAMPLE
from tests.test_cli import reprise

# CurrentModel where over_close@8 halted: the hand was to open over the fixture and
# closed further; it still holds the part.
HALTED_HOLDING = [
    "part_placed(cube1, place)",
    "arm = place",
    "hand_opening = 0.0509",
    "fingers_stalled",
    "touch_sensor_triggered",
    "object_held",
]
GOALS = ["clear_hand", "hand_opening = 0.08", "not object_held"]


def test_the_knowledge_proposes_the_rule_that_did_not_apply_under_what_held_instead(
    kb: KnowledgeBase, program: Program
) -> None:
    found = kb.candidates(
        program.kb_declarations(), program.kb_instructions(), GOALS, HALTED_HOLDING
    )
    texts = [c["text"] for c in found]
    assert texts, "no candidate"
    # regression: OPEN HAND makes clear_hand, to the largest opening (its setting)
    assert any(
        "to_obtain [clear_hand]" in t and "A is max_hand_opening] do [open_hand(A)]" in t
        for t in texts
    ), texts
    # hand_too_closed needs an empty hand: the hand holds the part instead
    assert any("when [object_held, hand_opening=B, B<A] do [open_hand(A)]" in t for t in texts)
    kinds = [c["kind"] for c in found]
    assert kinds.index("stop") > 0  # shortest first; a stop is never all there is
    assert all("cube1" not in t and "0.08" not in t for t in texts)  # general, no constants
    for c in found:
        assert c["goal"] and "_" not in c["goal"]  # in words
    # each is a rule text POST /rules takes
    for n, text in enumerate(texts):
        named = text.replace("recovery_rule(discovered,", f"recovery_rule(t_candidate_{n},")
        version = kb.rule_set_version()
        kb.add_rules(named, f"t-candidate-{n}", version + 1)
        kb.remove_rules(f"t-candidate-{n}", version + 2)


def test_nothing_is_proposed_for_a_fact_nothing_obtains(
    kb: KnowledgeBase, program: Program
) -> None:
    found = kb.candidates(program.kb_declarations(), program.kb_instructions(), ["lamp_on"], [])
    assert found == []


def test_the_wilson_interval() -> None:
    assert wilson(0, 0) is None
    assert wilson(15, 20) == pytest.approx((0.5313, 0.8881), abs=1e-4)
    low, high = wilson(20, 20) or (0, 0)
    assert high == 1.0 and low == pytest.approx(0.8389, abs=1e-4)
    assert wilson(0, 10) == (0.0, pytest.approx(0.2775, abs=1e-4))


def test_harm_is_a_silent_failure_or_a_rate_below_the_interval() -> None:
    def counts(placed: int, of: int, silent: int = 0) -> dict[str, object]:
        return {
            "trials": of,
            "placed": placed,
            "silent": silent,
            "rate": placed / of,
            "interval": wilson(placed, of),
        }

    assert _harm({"slip": counts(18, 20)}, {"slip": counts(17, 20)}) == []
    (said,) = _harm({"slip": counts(18, 20)}, {"slip": counts(10, 20)})
    assert said.startswith("slip: placed 10 of 20 with the rule, below the 95 % interval")
    (said,) = _harm({"slip": counts(18, 20)}, {"slip": counts(18, 20, silent=1)})
    assert "silent" in said


# A small discovery of over_close on the example (its held-out trials show the gain).
SMALL_OVER_CLOSE = (
    "discover", EXAMPLE, "--faults", "over_close", "--trials", "16", "--held-out", "10",
    "--regression", "9", "--seed", "11",
)  # fmt: skip


@pytest.mark.slow
def test_discover_finds_proves_and_writes_a_rule_the_next_campaign_takes(tmp_path: Path) -> None:
    out = tmp_path / "found"
    p = reprise(*SMALL_OVER_CLOSE, "--out", out, "--json")
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    accepted = [x for x in report["proposals"] if x["accepted"]]
    assert accepted, report["proposals"]
    assert report["accepted_rules"] == [x["rule"] for x in accepted]
    assert all(x["rule"].startswith(f"recovery_rule({x['name']}, to_obtain ") for x in accepted)
    assert all(x["harm"] == [] and x["found_on"].startswith("reprise run ") for x in accepted)
    assert sorted(f.name for f in out.iterdir()) == [
        "placed_by_fault.png",
        "report.json",
        "report.md",
        "rules.pl",
    ]
    rules = (out / "rules.pl").read_text()
    assert accepted[0]["rule"] in rules and "% found on: reprise run" in rules
    # the same seed, the same rules
    again = reprise(*SMALL_OVER_CLOSE, "--out", tmp_path / "again", "--json")
    assert json.loads(again.stdout)["accepted_rules"] == report["accepted_rules"]
    # the next campaign, on trials the rule was not found on, with the rules file
    runs = {}
    for name, extra in (("without", []), ("with", ["--rules", out / "rules.pl"])):
        c = reprise(
            "campaign",
            EXAMPLE,
            "--trials",
            "12",
            "--faults",
            "over_close",
            "--seed",
            "99",
            "--out",
            tmp_path / name,
            "--json",
            *extra,
        )
        assert c.returncode == 0, c.stderr
        runs[name] = json.loads(c.stdout)["outcomes"]
    assert runs["with"]["silent"] == 0
    assert runs["with"]["placed"] > runs["without"]["placed"], runs


def test_discover_refuses_what_it_cannot_do(tmp_path: Path) -> None:
    for args, said in [
        (["--faults", "slipp"], "unknown fault type"),
        (["--faults", "slip", "--budget", "0"], "--budget"),
        (["--faults", "slip", "--budget", "nan"], "--budget"),
    ]:
        p = reprise("discover", EXAMPLE, *args, "--out", tmp_path / "x")
        assert p.returncode == 2 and said in p.stderr, (args, p.stderr)
