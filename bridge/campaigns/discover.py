"""Discovery: recovery rules found in simulation, proven on trials they were not found on.

A campaign of the program is run on the fault types asked for; the trials that halted or
failed are grouped by what the monitor could not obtain (the fault type and the goals of
the halt). For each group, the knowledge base proposes candidate rules, shortest first
(``candidates/5``, ``kb/discovery.pl``: regression through the postconditions, built-in
rules with the condition that did not hold replaced by what held instead, a stop). Each
candidate is then proven in physics, on the executor, with the rule in force as a rule a
user added:

1. **found**: replayed on the group's trials (the same seeds): a candidate that places
   none, or that makes one silent failure, is dropped;
2. **held out**: trials drawn afresh (another seed; another cell with ``vary``) of the
   same fault type, run without and with the rule: the placed rate before and after,
   with a 95 % Wilson interval;
3. **regression**: a campaign over every fault type, without and with the rule.

The candidates that placed most are proven so, best first (at most ``MAX_PROOFS``), until
one is accepted: it places more held-out trials than without it, and harms nothing (no
silent failure; no fault type that, on the same trials, loses more than it gains; no other
type placed less often than the 95 % interval of its rate without it). An accepted rule
stays in force for the groups after it, and the held-out and regression trials are run
again with it. Where none is accepted within the budget, the group is reported as not
recovered, with what was tried, and its stop rule (the run ends at the first sign, saying
in words what held) is proposed, proven harmless the same way, last.

Every rule is written as the built-in ones are (``recovery_rule(Name, to_obtain .. when
.. do ..)``), and ``rules.pl`` of the accepted ones can be given to ``reprise campaign
--rules`` or posted to ``POST /rules``. The same seed gives the same rules, as long as the
budget does not cut the search short.
"""

from __future__ import annotations

import math
import threading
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
MAX_PROOFS = 3  # a group's candidates proven (held out, regression), best first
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
    prefix: str = "discovered"  # the rules' names begin so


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

    def __init__(
        self, pool: Executor, kb: KnowledgeBase, window: int, stop: threading.Event
    ) -> None:
        self.pool = pool
        self.stop = stop
        self.kb = kb
        self.window = window
        self.version = pool.rules_version  # each change a version newer
        self.runs = 0
        self.kept: list[str] = []  # rules accepted: in force from then on

    def keep(self, text: str) -> None:
        self.kept.append(text)
        self._change(RuleChange("add", f"discovery:kept:{len(self.kept)}", self.version + 1, text))

    def forget(self) -> None:
        """Take the rules kept out of force again."""
        for n in range(1, len(self.kept) + 1):
            self._change(RuleChange("remove", f"discovery:kept:{n}", self.version + 1))

    def run(self, trials: Sequence[Trial], rule: tuple[str, str] | None) -> list[dict[str, Any]]:
        if rule is not None:
            self._change(RuleChange("add", rule[0], self.version + 1, rule[1]))
        try:
            done = run_trials(trials, ["full"], self.pool, self.window, self.kb, stop=self.stop)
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


def _baseline(
    runner: _Pool, held: dict[str, list[Trial]], others: list[Trial]
) -> tuple[dict[str, list[dict[str, Any]]], list[dict[str, Any]]]:
    """The held-out and regression trials, run with the rules in force now."""
    return {t: runner.run(ts, None) for t, ts in held.items()}, runner.run(others, None)


def _paired(before: Sequence[dict[str, Any]], after: Sequence[dict[str, Any]]) -> list[str]:
    """The fault types whose trials, run again with the rule in force, lost more than they
    gained: on the same trials (seeds), a trial the rule does not fire in is the same, so
    every difference is the rule's."""
    was = {e["trial"]: e["outcome"] == "placed" for e in before}
    net: Counter[str] = Counter()
    for e in after:
        now = e["outcome"] == "placed"
        if e["trial"] in was and now != was[e["trial"]]:
            net[e["fault_type"]] += 1 if now else -1
    return [
        f"{t}: {-n} more trial(s) not placed with the rule than without (the same trials)"
        for t, n in sorted(net.items())
        if n < 0
    ]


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


def proposed(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Every rule a report proposes, proven or refused: recovery rules, then stop rules."""
    return list(report["proposals"]) + [u["stop"] for u in report["unfixed"] if u["stop"]]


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
    stop: threading.Event | None = None,
    refused: Callable[[str], str | None] | None = None,
) -> dict[str, Any]:
    """Run the discovery (see the module doc); the report: ``campaign`` (the trials it
    started from), ``proposals`` (rules proven or refused, with their support), ``unfixed``
    (what no candidate recovered, with what was tried and a stop rule), ``before`` and
    ``after`` (placed by fault type on held-out trials, without and with every accepted
    rule), ``runs`` and ``seconds``. ``say`` is told what it does as it goes; ``stop`` set
    ends it early (the runs under way are stopped; what was found is kept); ``refused`` says why
    POST /rules would refuse a rule text (default: this process's knowledge base, which
    must then be used by nothing else meanwhile).

    Raises:
        CampaignError: as a campaign would (no fixture, a fault that cannot strike).
    """
    started = time.monotonic()
    deadline = started + search.budget_seconds
    check = refused or (lambda text: _refused(kb, text))
    stop = stop or threading.Event()
    runner = _Pool(pool, kb, window, stop)
    try:
        return _search(search, kb, runner, say, stop.is_set, check, started, deadline)
    finally:
        runner.forget()  # the executor as it was given


def _search(
    search: Search,
    kb: KnowledgeBase,
    runner: _Pool,
    say: Say,
    stop: Callable[[], bool],
    check: Callable[[str], str | None],
    started: float,
    deadline: float,
) -> dict[str, Any]:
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
    # the held-out and regression trials: drawn once; run without any rule found, and
    # again each time one is kept (a candidate is held against the rules in force then)
    held = {
        c.type: plan(program, kb, search.held_out, [c], search.seed + 1, search.vary)
        for c in search.choices
    }
    others = plan(program, kb, search.regression, search.every, search.seed + 2, search.vary)
    held_before, others_before = _baseline(runner, held, others)
    first = {t: _counts(es) for t, es in held_before.items()}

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
        name = f"{search.prefix}_{fault_type}_{number}"
        tried = []
        viable: list[tuple[int, int, dict[str, Any]]] = []  # placed, order, candidate
        for order, c in enumerate(found):
            if c["kind"] == "stop":
                continue
            if stop() or time.monotonic() > deadline:
                break
            text = _named(c["text"], name)
            why = check(text)
            if why is not None:
                tried.append({"rule": text, "result": f"refused: {why}"})
                continue
            counts = _counts(runner.run(cases, (f"discovery:{name}", text)))
            tried.append({"rule": text, "result": f"placed {counts['placed']} of {len(cases)}"})
            say(f"{fault_type} {list(goals)}: {text}: placed {counts['placed']} of {len(cases)}")
            if counts["placed"] and not counts["silent"]:
                viable.append((counts["placed"], order, c | {"text": text, "name": name}))
            if counts["placed"] == len(cases):
                break  # none after it can do better, and it is the shortest that does this
        example = reproduce_command(
            search.program_path, by_number[members[0]["trial"]], "full", search.rules
        )
        kept = False
        for placed, _, chosen in sorted(viable, key=lambda v: (-v[0], v[1]))[:MAX_PROOFS]:
            if stop() or time.monotonic() > deadline:
                break
            proposal = _prove(
                runner,
                chosen,
                fault_type,
                goals,
                placed,
                len(cases),
                example,
                search,
                held,
                held_before,
                others,
                others_before,
            )
            proposal["tried"] = tried
            proposals.append(proposal)
            say(f"{name}: {'accepted' if proposal['accepted'] else 'refused'}")
            if proposal["accepted"]:
                runner.keep(proposal["rule"])  # in force for the groups after it
                held_before, others_before = _baseline(runner, held, others)
                kept = True
                break
        if kept:
            continue
        # a stop at the first sign: what was missing then, and what held then in every
        # trial of the group (so that it fires in the trials like them)
        signs = [m["first_sign"] for m in members[:FOUND_ON] if m["first_sign"]]
        sign = signs[0] if signs else {"goals": list(goals), "current": model}
        common = [f for f in sign["current"] if all(f in s["current"] for s in signs)]
        firsts = kb.candidates(
            program.kb_declarations(),
            program.kb_instructions(),
            sign["goals"] or list(goals),
            common,
        )
        stop_rule = next((c for c in firsts if c["kind"] == "stop"), None)
        unfixed.append(
            {
                "fault_type": fault_type,
                "goals": list(goals),
                "trials": len(members),
                "why": "no rule tried placed a trial and harmed nothing"
                if time.monotonic() < deadline
                else "the budget ran out",
                "tried": tried,
                "stop": None,
                "example": example,
                "reason": members[0]["reason"],
                "_stop": stop_rule
                and stop_rule
                | {"text": _named(stop_rule["text"], name + "_stop"), "name": name + "_stop"},
            }
        )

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

    # every fault type's held-out trials without and with every accepted rule in force
    before, after = first, {t: _counts(es) for t, es in held_before.items()}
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
        # the rule file's: the recovery rules kept, then the stops (which come after them)
        "accepted_rules": runner.kept
        + [u["stop"]["rule"] for u in unfixed if u["stop"] and u["stop"]["accepted"]],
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
    text, name = chosen["text"], chosen["name"]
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
    harm += _paired(theirs_before, theirs_after) if chosen["kind"] != "stop" else []
    placed_before = {e["trial"] for e in theirs_before if e["outcome"] == "placed"}
    lost = [e for e in theirs_after if e["trial"] in placed_before and e["outcome"] != "placed"]
    fired = {
        "held_out": sum(name in e["rules"] for e in held_after + mine),
        "regression": sum(name in e["rules"] for e in theirs_after),
    }
    gained = (after["rate"] or 0) > (before["rate"] or 0)
    harm += _paired(held_before[fault_type], held_after)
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
        "name": name,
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
    for p in proposed(report):
        if not p["accepted"]:
            continue
        h = p["held_out"]
        lines += [
            "",
            f"% {p['fault_type']}: to obtain that {p['goal']}; {_support(p)}; held out: placed "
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
            f"- {_support(p)} (`{p['found_on']}`)",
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


def _support(p: dict[str, Any]) -> str:
    if p["kind"] == "stop":
        return f"a stop at the first sign: it fired in {p['fired']['held_out']} held-out trials"
    return f"fixed {p['fixed']['placed']} of {p['fixed']['of']} trials it was found on"


def _rate_text(c: dict[str, Any]) -> str:
    if not c["trials"]:
        return "-"
    lo, hi = c["interval"]
    return (
        f"{c['placed']}/{c['trials']} ({100 * c['rate']:.0f} %, 95 % {100 * lo:.0f}-{100 * hi:.0f})"
    )


def plot(report: dict[str, Any]) -> bytes:
    """Placed rate by fault type on the held-out trials, before and after, as PNG."""
    import numpy as np

    from reprise.bridge.campaigns.report import figure

    types = list(report["before"])
    x = np.arange(len(types))
    with figure(7, 4) as (ax, drawn):
        for n, name in enumerate(("before", "after")):
            rates = [100 * (report[name][t]["rate"] or 0) for t in types]
            ax.bar(x + 0.4 * n, rates, 0.4, label=name)
        ax.set_xticks(x + 0.2)
        ax.set_xticklabels(types, rotation=20, ha="right")
        ax.set_ylabel("held-out trials placed (%)")
        ax.set_ylim(0, 105)
        ax.legend()
        ax.set_title("Placed by fault type, without and with the discovered rules")
    return drawn[0]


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
