"""The errors Reprise raises, one small hierarchy (mapped to HTTP codes in ``server/``).

A leaf: it imports nothing of ours, and every layer raises its errors (``sim/`` too)."""

from __future__ import annotations

from dataclasses import dataclass


class RepriseError(Exception):
    """Anything Reprise refuses or cannot do; the message says what and where."""


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a program, at a place in its text."""

    line: int
    column: int
    message: str

    def __str__(self) -> str:
        return f"line {self.line}, column {self.column}: {self.message}"


class ProgramError(RepriseError):
    """A program that does not parse, or whose instructions the knowledge base cannot run."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        super().__init__("; ".join(str(p) for p in problems))


class FaultSpecError(RepriseError):
    """A fault spec that cannot be understood."""


class KnowledgeError(RepriseError):
    """The knowledge base raised an error or could not answer.

    ``rule`` names the rule a limit cut off while it ran (``id``, ``kind``,
    ``name``, ``limit``), when one did.
    """

    def __init__(self, message: str, rule: dict[str, str] | None = None) -> None:
        self.rule = rule
        super().__init__(message)


class RuleError(KnowledgeError):
    """Rule text refused: ``kind`` is ``syntax``, ``unsafe`` or ``invalid``."""

    def __init__(self, kind: str, message: str) -> None:
        self.kind = kind
        super().__init__(message)


class NotFoundError(RepriseError):
    """No program, run or rule with that id."""


class ConflictError(RepriseError):
    """The request does not fit the state of what it names (a run not started yet, ...)."""


class BusyError(RepriseError):
    """A limit on work at once was reached; try again later."""


class StorageError(RepriseError):
    """The store cannot be written (disk full, database file gone, read-only data dir)."""


class QuotaError(StorageError):
    """Writing this would take the store past its quota; nothing stored is touched."""


class CampaignError(RepriseError):
    """A campaign that cannot be run as asked (too many trials, no fault that can strike)."""
