"""Discovery: recovery rules found in simulation, proven on trials they were not found on.

A campaign of the program is run on the fault types asked for; the trials that halted or
failed are grouped by what the monitor could not obtain (the fault type and the goals of
the halt). For each group, the knowledge base proposes candidate rules, shortest first
(``candidates/5``, ``kb/discovery.pl``: regression through the postconditions, built-in
rules with the condition that did not hold replaced by what held instead, a stop). Each
candidate is then proven in physics, on the executor, with the rule in force as a rule a
user added:

1. **found**: replayed on the group's trials (the same seeds): a candidate that places
   none, or that makes one silent failure, is dropped; the one that places most (the
   shorter on a tie) is kept;
2. **held out**: trials drawn afresh (another seed; another cell with ``vary``) of the
   same fault type, run without and with the rule: the placed rate before and after,
   with a 95 % Wilson interval;
3. **regression**: a campaign over every other fault type, without and with the rule: a
   silent failure, or a fault type whose placed rate falls below the interval of its
   rate without the rule, rejects it, and the report says why.

Where no candidate places a trial within the budget, the group is reported as not
recoverable with what was tried, and its stop rule (the run ends at the first sign,
saying in words what held) is proposed, proven harmless the same way.

Every rule is written as the built-in ones are (``recovery_rule(Name, to_obtain .. when
.. do ..)``), and ``rules.pl`` of the accepted ones can be given to ``reprise campaign
--rules`` or posted to ``POST /rules``. The same seed gives the same rules, as long as the
budget does not cut the search short.
"""

from __future__ import annotations

import math
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from reprise.bridge.campaigns.draws import FaultChoice, Trial, plan
from reprise.bridge.campaigns.trials import reproduce_command, run_trials
from reprise.bridge.engines.executor import Executor
from reprise.bridge.engines.messages import RuleChange
from reprise.bridge.errors import RepriseError
from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import Program

FOUND_ON = 8  # a group's trials a candidate is replayed on
Z95 = 1.959964  # the normal quantile of a two-sided 95 % interval

Say = Callable[[str], None]


@dataclass
class Search:
    """What one discovery is asked to do."""

    program: Program
    program_path: str
    choices: list[FaultChoice]  # the fault types to find rules for
    every: list[FaultChoice]  # every fault type: a rule must not harm another
    trials: int
    seed: int
    vary: bool
    budget_seconds: float
    held_out: int  # fresh trials of a fault type, before and after
    regression: int  # trials of the other fault types, before and after
    rules: list[str] = field(default_factory=list)  # rule files in force (their paths)


def wilson(placed: int, of: int) -> tuple[float, float] | None:
    """The 95 % Wilson score interval of a placed rate (None for no trials)."""
    if of == 0:
        return None
    p = placed / of
    z2 = Z95 * Z95
    centre = (p + z2 / (2 * of)) / (1 + z2 / of)
    half = Z95 * math.sqrt(p * (1 - p) / of + z2 / (4 * of * of)) / (1 + z2 / of)
    return (round(max(0.0, centre - half), 4), round(min(1.0, centre + half), 4))


def goals_of(entry: dict[str, Any]) -> list[str]:
    """What the monitor could not obtain in a trial that halted: the goals of the halt,
    or (where recovery gave up) the facts the first discrepancy found missing."""
    return list(entry.get("halt_goals") or entry.get("lost") or [])


class _Pool:
    """The executor, with the rule under trial in force or not."""

    def __init__(self, pool: Executor, kb: KnowledgeBase, window: int) -> None:
        self.pool = pool
        self.kb = kb
        self.window = window
        self.version = 10_000  # above the rule files' versions: a change is always newer
        self.runs = 0
        self.kept: list[str] = []  # rules accepted: in force from then on

    def keep(self, text: str) -> None:
        self.kept.append(text)
        self._change(RuleChange("add", f"discovery:kept:{len(self.kept)}", self.version + 1, text))

    def run(self, trials: Sequence[Trial], rule: tuple[str, str] | None) -> list[dict[str, Any]]:
        if rule is not None:
            self._change(RuleChange("add", rule[0], self.version + 1, rule[1]))
        try:
            done = run_trials(trials, ["full"], self.pool, self.window, self.kb)
        finally:
            if rule is not None:
                self._change(RuleChange("remove", rule[0], self.version + 1))
        self.runs += len(done)
        return done

    def _change(self, change: RuleChange) -> None:
        self.version = change.version
        self.pool.rule_changed(change)


def _counts(entries: Sequence[dict[str, Any]]) -> dict[str, Any]:
    c = Counter(e["outcome"] for e in entries)
    n = len(entries)
    return {
        "trials": n,
        "placed": c["placed"],
        "halted": c["halted"],
        "failed": c["failed"],
        "silent": c["silent"],
        "rate": round(c["placed"] / n, 4) if n else None,
        "interval": wilson(c["placed"], n),
    }


def _by_type(entries: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for e in entries:
        groups[e["fault_type"]].append(e)
    return {t: _counts(es) for t, es in sorted(groups.items())}


def _harm(before: dict[str, dict[str, Any]], after: dict[str, dict[str, Any]]) -> list[str]:
    """Why a rule harms: a silent failure with it, or a fault type placed less often
    than the interval of its rate without it allows."""
    said = []
    for t, a in after.items():
        b = before.get(t)
        if a["silent"]:
            said.append(f"{t}: {a['silent']} silent failure(s) with the rule")
        if b and b["interval"] and a["rate"] is not None and a["rate"] < b["interval"][0]:
            said.append(
                f"{t}: placed {a['placed']} of {a['trials']} with the rule, below the 95 % "
                f"interval of {b['placed']} of {b['trials']} without it"
            )
    return said


def _named(text: str, name: str) -> str:
    return text.replace("recovery_rule(discovered,", f"recovery_rule({name},", 1)


def _group_key(entry: dict[str, Any]) -> tuple[str, tuple[str, ...]]:
    return entry["fault_type"], tuple(goals_of(entry))


def discover(
    search: Search,
    kb: KnowledgeBase,
    pool: Executor,
    window: int,
    say: Say = lambda text: None,
    stop: Callable[[], bool] = lambda: False,
) -> dict[str, Any]:
    """Run the discovery (see the module doc); the report: ``campaign`` (the trials it
    started from), ``proposals`` (rules proven or refused, with their support), ``unfixed``
    (what no candidate recovered, with what was tried and a stop rule), ``before`` and
    ``after`` (placed by fault type on held-out trials, without and with every accepted
    rule), ``runs`` and ``seconds``.

    Raises:
        CampaignError: as a campaign would (no fixture, a fault that cannot strike).
    """
    started = time.monotonic()
    deadline = started + search.budget_seconds
    runner = _Pool(pool, kb, window)
    program = search.program
    trials = plan(program, kb, search.trials, search.choices, search.seed, search.vary)
    say(f"campaign: {len(trials)} trials")
    entries = runner.run(trials, None)
    by_number = {t.number: t for t in trials}
    failing = [e for e in entries if e["outcome"] in ("halted", "failed")]
    groups: dict[tuple[str, tuple[str, ...]], list[dict[str, Any]]] = defaultdict(list)
    for e in failing:
        groups[_group_key(e)].append(e)
    say(f"{len(failing)} trials halted or failed, in {len(groups)} groups")
    # the held-out and regression trials, without any rule: drawn once, shared
    held: dict[str, list[Trial]] = {}
    held_before: dict[str, list[dict[str, Any]]] = {}
    for choice in search.choices:
        held[choice.type] = plan(
            program, kb, search.held_out, [choice], search.seed + 1, search.vary
        )
        held_before[choice.type] = runner.run(held[choice.type], None)
    others = plan(program, kb, search.regression, search.every, search.seed + 2, search.vary)
    others_before = runner.run(others, None)

    proposals: list[dict[str, Any]] = []
    unfixed: list[dict[str, Any]] = []
    ordered = sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0]))
    for number, ((fault_type, goals), members) in enumerate(ordered, 1):
        if stop() or time.monotonic() > deadline:
            unfixed.append(
                {
                    "fault_type": fault_type,
                    "goals": list(goals),
                    "trials": len(members),
                    "why": "the budget ran out before it was searched",
                    "tried": [],
                    "stop": None,
                    "example": None,
                    "reason": members[0]["reason"],
                }
            )
            continue
        cases = [by_number[e["trial"]] for e in members[:FOUND_ON]]
        model = members[0]["current_model"] or []
        found = kb.candidates(
            program.kb_declarations(), program.kb_instructions(), list(goals), model
        )
        name = f"discovered_{fault_type}_{number}"
        tried = []
        best: tuple[int, int, dict[str, Any], list[dict[str, Any]]] | None = None
        for c in found:
            if c["kind"] == "stop":
                continue
            if stop() or time.monotonic() > deadline:
                break
            text = _named(c["text"], name)
            why = _refused(kb, text)
            if why is not None:
                tried.append({"rule": text, "result": f"refused: {why}"})
                continue
            replay = runner.run(cases, (f"discovery:{name}", text))
            counts = _counts(replay)
            tried.append({"rule": text, "result": f"placed {counts['placed']} of {len(cases)}"})
            say(f"{fault_type} {list(goals)}: {text}: placed {counts['placed']} of {len(cases)}")
            if counts["silent"] or not counts["placed"]:
                continue
            if best is None or counts["placed"] > best[0]:
                best = (counts["placed"], len(cases), c | {"text": text}, replay)
            if counts["placed"] == len(cases):
                break
        example = reproduce_command(
            search.program_path, by_number[members[0]["trial"]], "full", search.rules
        )
        if best is None:
            stop_rule = next((c for c in found if c["kind"] == "stop"), None)
            unfixed.append(
                {
                    "fault_type": fault_type,
                    "goals": list(goals),
                    "trials": len(members),
                    "why": "no candidate placed a trial"
                    if time.monotonic() < deadline
                    else "the budget ran out",
                    "tried": tried,
                    "stop": None,
                    "example": example,
                    "reason": members[0]["reason"],
                    "_stop": stop_rule
                    and stop_rule | {"text": _named(stop_rule["text"], name + "_stop")},
                }
            )
            continue
        placed, of, chosen, _ = best
        proposal = _prove(
            runner,
            chosen,
            fault_type,
            goals,
            placed,
            of,
            example,
            search,
            held,
            held_before,
            others,
            others_before,
        )
        proposal["tried"] = tried
        proposals.append(proposal)
        if proposal["accepted"]:
            runner.keep(proposal["rule"])  # in force for the groups after it
        say(f"{name}: {'accepted' if proposal['accepted'] else 'refused'}")

    # The stop rules of what was not recovered, each proven with the recovery rules found
    # in force (it comes after them); none is kept in force: each is judged alone.
    for u in unfixed:
        chosen = u.pop("_stop", None)
        if chosen is None or stop() or time.monotonic() > deadline:
            continue
        u["stop"] = _prove(
            runner,
            chosen,
            u["fault_type"],
            tuple(u["goals"]),
            0,
            0,
            u["example"],
            search,
            held,
            held_before,
            others,
            others_before,
        )

    # every fault type's held-out trials with every accepted rule in force
    before = {t: _counts(es) for t, es in held_before.items()}
    after = {t: _counts(runner.run(held[t], None)) for t in held} if runner.kept else before
    return {
        "campaign": {
            "program": search.program_path,
            "faults": [c.text() for c in search.choices],
            "trials": len(entries),
            "seed": search.seed,
            "vary": search.vary,
            "outcomes": dict(Counter(e["outcome"] for e in entries)),
            "by_fault": _by_type(entries),
        },
        "proposals": proposals,
        "unfixed": unfixed,
        "before": before,
        "after": after,
        "accepted_rules": runner.kept,
        "runs": runner.runs,
        "seconds": round(time.monotonic() - started, 1),
    }


def _refused(kb: KnowledgeBase, text: str) -> str | None:
    """Why the rule text would not be taken by POST /rules (its checks, in this process's
    knowledge base, added and taken out again), or None."""
    origin = "discovery:check"
    version = kb.rule_set_version()
    try:
        kb.add_rules(text, origin, version + 1)
    except RepriseError as e:
        return str(e)
    kb.remove_rules(origin, version + 2)
    kb.set_rule_set_version(version)
    return None


def _prove(
    runner: _Pool,
    chosen: dict[str, Any],
    fault_type: str,
    goals: tuple[str, ...],
    placed: int,
    of: int,
    example: str,
    search: Search,
    held: dict[str, list[Trial]],
    held_before: dict[str, list[dict[str, Any]]],
    others: list[Trial],
    others_before: list[dict[str, Any]],
) -> dict[str, Any]:
    """The kept candidate on the held-out trials of its fault type and on the regression
    campaign of every other, each trial run again with the rule in force (the same
    seeds: where the rule does not fire, the trial is the same)."""
    text = chosen["text"]
    name = text.removeprefix("recovery_rule(").split(",", 1)[0]
    rule = ("discovery:proving", text)
    held_after = runner.run(held[fault_type], rule)
    before, after = _counts(held_before[fault_type]), _counts(held_after)
    harm = []
    if after["silent"]:
        harm.append(f"{fault_type}: {after['silent']} silent failure(s) on held-out trials")
    if before["interval"] and after["rate"] is not None and after["rate"] < before["interval"][0]:
        harm.append(f"{fault_type}: fewer held-out trials placed with the rule than without")
    others_after = runner.run(others, rule)
    mine = [e for e in others_after if e["fault_type"] == fault_type]
    theirs_before = [e for e in others_before if e["fault_type"] != fault_type]
    theirs_after = [e for e in others_after if e["fault_type"] != fault_type]
    harm += _harm(_by_type(theirs_before), _by_type(theirs_after))
    placed_before = {e["trial"] for e in theirs_before if e["outcome"] == "placed"}
    lost = [e for e in theirs_after if e["trial"] in placed_before and e["outcome"] != "placed"]
    fired = {
        "held_out": sum(name in e["rules"] for e in held_after + mine),
        "regression": sum(name in e["rules"] for e in theirs_after),
    }
    gained = (after["rate"] or 0) > (before["rate"] or 0)
    if chosen["kind"] == "stop":
        # a stop places nothing: it must fire where it was found, and cost nothing elsewhere
        if lost:
            harm.append(
                f"{len(lost)} trial(s) of other fault types placed without it halt with it "
                f"(one: {lost[0]['faults']}, seed {lost[0]['seed']})"
            )
        if not fired["held_out"]:
            harm.append(f"it never fired on the held-out trials of {fault_type}")
        accepted = not harm
    else:
        accepted = not harm and gained
        if not harm and not gained:
            harm.append(f"{fault_type}: no more held-out trials placed with the rule than without")
    return {
        "rule": text,
        "goal": chosen["goal"],
        "kind": chosen["kind"],
        "fault_type": fault_type,
        "goals": list(goals),
        "fixed": {"placed": placed, "of": of},
        "held_out": {"before": before, "after": after},
        "regression": {"before": _by_type(theirs_before), "after": _by_type(theirs_after)},
        "lost": len(lost),
        "fired": fired,
        "harm": harm,
        "accepted": accepted,
        "found_on": example,
    }


# -- the report's files ---------------------------------------------------


def rules_file(report: dict[str, Any]) -> str:
    """The accepted rules as a rule file (``--rules``, ``POST /rules``), each with its
    support as a comment."""
    lines = [f"% Recovery rules discovered by reprise discover on {report['campaign']['program']}"]
    for p in report["proposals"] + [u["stop"] for u in report["unfixed"] if u["stop"]]:
        if not p["accepted"]:
            continue
        h = p["held_out"]
        lines += [
            "",
            f"% {p['fault_type']}: to obtain that {p['goal']}; fixed {p['fixed']['placed']} of "
            f"{p['fixed']['of']} trials it was found on; held out: placed "
            f"{h['before']['placed']} of {h['before']['trials']} without, "
            f"{h['after']['placed']} of {h['after']['trials']} with it",
            f"% found on: {p['found_on']}",
            p["rule"],
        ]
    return "\n".join(lines) + "\n"


def markdown(report: dict[str, Any]) -> str:
    c = report["campaign"]
    out = [
        f"# Discovery on {c['program']}",
        "",
        f"Faults {', '.join(c['faults'])}; {c['trials']} trials (seed {c['seed']}): "
        + ", ".join(f"{n} {o}" for o, n in sorted(c["outcomes"].items()))
        + f". {report['runs']} runs in {report['seconds']} s.",
        "",
        "## Proposed rules",
        "",
    ]
    for p in report["proposals"]:
        h = p["held_out"]
        out += [
            f"### {'accepted' if p['accepted'] else 'refused'}: {p['fault_type']}, "
            f"to obtain that {p['goal']}",
            "",
            "```prolog",
            p["rule"],
            "```",
            "",
            f"- fixed {p['fixed']['placed']} of {p['fixed']['of']} trials it was found on "
            f"(`{p['found_on']}`)",
            f"- held out: {_rate_text(h['before'])} without, {_rate_text(h['after'])} with it",
            f"- harm: {'; '.join(p['harm']) or 'none found'}",
            "",
        ]
    out += ["## Not recovered", ""]
    for u in report["unfixed"]:
        out += [
            f"### {u['fault_type']}: {', '.join(u['goals']) or 'no goal'} ({u['trials']} trials)",
            "",
            f"{u['why']}; {len(u['tried'])} candidates tried. The halt said: {u['reason']}",
            "",
        ]
        if u["stop"]:
            s = u["stop"]
            out += [
                f"Stop rule ({'accepted' if s['accepted'] else 'refused'}: "
                f"{'; '.join(s['harm']) or 'no harm found'}):",
                "",
                "```prolog",
                s["rule"],
                "```",
                "",
            ]
    out += ["## Held-out trials, placed", "", "| fault | before | after |", "| --- | --- | --- |"]
    for t, b in report["before"].items():
        out.append(f"| {t} | {_rate_text(b)} | {_rate_text(report['after'][t])} |")
    return "\n".join(out) + "\n"


def _rate_text(c: dict[str, Any]) -> str:
    if not c["trials"]:
        return "-"
    lo, hi = c["interval"]
    return (
        f"{c['placed']}/{c['trials']} ({100 * c['rate']:.0f} %, 95 % {100 * lo:.0f}-{100 * hi:.0f})"
    )


def plot(report: dict[str, Any]) -> bytes:
    """Placed rate by fault type on the held-out trials, before and after, as PNG."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    types = list(report["before"])
    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    x = np.arange(len(types))
    for n, (name, table) in enumerate((("before", report["before"]), ("after", report["after"]))):
        ax.bar(x + 0.4 * n, [100 * (table[t]["rate"] or 0) for t in types], 0.4, label=name)
    ax.set_xticks(x + 0.2)
    ax.set_xticklabels(types, rotation=20, ha="right")
    ax.set_ylabel("held-out trials placed (%)")
    ax.set_ylim(0, 105)
    ax.legend()
    ax.set_title("Placed by fault type, without and with the discovered rules")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()


def write(report: dict[str, Any], out: Any) -> list[Any]:
    """``report.json``, ``report.md``, ``rules.pl`` and ``placed_by_fault.png`` into ``out``."""
    import json

    out.mkdir(parents=True, exist_ok=True)
    files = {
        "report.json": json.dumps(report, indent=2),
        "report.md": markdown(report),
        "rules.pl": rules_file(report),
    }
    written = []
    for name, text in files.items():
        (out / name).write_text(text, encoding="utf-8")
        written.append(out / name)
    (out / "placed_by_fault.png").write_bytes(plot(report))
    written.append(out / "placed_by_fault.png")
    return written
