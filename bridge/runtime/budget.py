"""What a run may spend in the knowledge base (its budget), and the stop when it spends more."""

from __future__ import annotations

from dataclasses import dataclass

from reprise.bridge.knowledge.kb import KnowledgeBase, Meter


@dataclass(frozen=True)
class RunBudget:
    """What a run may spend in the knowledge base, for its simulated time: an allowance,
    so much more per simulated second, and a look's share for each sensor rule its full
    interpretations went through (many cheap rules make a run slower, never stop it; the
    per-step looks of a watch add nothing), in inferences (the same
    run again spends the same, but for a few in a fresh worker: it stops where it stopped,
    on any machine) and in wall seconds (the backstop: costs that are not inferences, or a
    machine too slow for the rules). Named in kb/settings.pl."""

    inference_allowance: int
    inferences_per_second: int
    inferences_per_rule: int
    seconds_allowance: float
    seconds_per_second: float
    seconds_per_rule: float

    @classmethod
    def of(cls, kb: KnowledgeBase) -> RunBudget:
        return cls(
            int(kb.setting("run_inference_allowance")),
            int(kb.setting("max_inferences_per_run_second")),
            int(kb.setting("max_inferences_per_look_rule")),
            float(kb.setting("run_seconds_allowance")),
            float(kb.setting("max_knowledge_seconds_per_run_second")),
            float(kb.setting("max_seconds_per_look_rule")),
        )

    def overrun(self, meter: Meter, simulated: float) -> OverBudget | None:
        """Why the run has spent more than it may after ``simulated`` seconds of simulated
        time, or None."""
        applied = meter.rules_applied
        inferences = (
            self.inference_allowance
            + self.inferences_per_second * simulated
            + self.inferences_per_rule * applied
        )
        if meter.inferences > inferences:
            return OverBudget(
                "run_inferences",
                f"monitoring too slow: the run spent {meter.inferences:,} inferences in the "
                f"knowledge base in {simulated:.1f} s of simulated time, past its budget of "
                f"{int(inferences):,} (run_inference_allowance, max_inferences_per_run_second; "
                f"max_inferences_per_look_rule for each of the {applied:,} sensor rules its full "
                "interpretations went through)",
                meter.inferences,
                int(inferences),
            )
        seconds = (
            self.seconds_allowance
            + self.seconds_per_second * simulated
            + self.seconds_per_rule * applied
        )
        if meter.seconds > seconds:
            return OverBudget(
                "run_time",
                f"monitoring too slow: the run spent {meter.seconds:.1f} s in the knowledge "
                f"base in {simulated:.1f} s of simulated time, past its budget of "
                f"{seconds:.1f} s (run_seconds_allowance, max_knowledge_seconds_per_run_second; "
                f"max_seconds_per_look_rule for each of the {applied:,} sensor rules its full "
                "interpretations went through)",
                round(meter.seconds, 3),
                round(seconds, 3),
            )
        return None


class OverBudget(Exception):
    """The run spent more in the knowledge base than its budget allows: ``spent`` against
    ``budget`` (inferences, or seconds) as it was found."""

    def __init__(self, limit: str, reason: str, spent: float, budget: float) -> None:
        super().__init__(reason)
        self.limit = limit
        self.spent = spent
        self.budget = budget
