"""Shared fixtures: the real knowledge base (SWI-Prolog) and the example program; and the
tiers: tests that start servers, campaigns or many runs are ``slow`` (``make check`` leaves
them out); tests whose budgets are wall-clock are ``serial`` (``make test`` runs them alone,
after the rest, which run on every core)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from reprise.bridge.knowledge.kb import KnowledgeBase
from reprise.bridge.knowledge.language import Program, parse_program
from reprise.bridge.runtime.monitor import Monitor, RunResult

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "feeder_pick_place.rp"
TWO_FIXTURES = ROOT / "examples" / "layouts" / "two_fixtures.rp"


@pytest.fixture(scope="session")
def kb() -> KnowledgeBase:
    base = KnowledgeBase()
    base.setup()
    return base


@pytest.fixture(scope="session")
def program(kb: KnowledgeBase) -> Program:
    return parse_program(EXAMPLE.read_text(), kb)


# Whole modules of the slow tier (every module under tests/server/ is too).
SLOW_MODULES = {
    "test_campaign",
    "test_cli",
    "test_executor",
    "test_knowledge_properties",
    "test_layouts",
}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        path = Path(str(item.fspath))
        if path.parent.name == "server" or path.stem in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
        if item.get_closest_marker("serial") is not None:
            item.add_marker(pytest.mark.slow)


RunFn = Callable[..., RunResult]


def cached_runs(kb: KnowledgeBase, program: Program) -> RunFn:
    """Run ``program`` with faults and a monitor mode; results are cached per arguments."""
    cache: dict[tuple[tuple[str, ...], str], RunResult] = {}

    def go(*faults: str, mode: str = "full") -> RunResult:
        key = (faults, mode)
        if key not in cache:
            cache[key] = Monitor(kb, program, faults=list(faults), mode=mode).run()
        return cache[key]

    return go


@pytest.fixture(scope="session")
def run(kb: KnowledgeBase, program: Program) -> RunFn:
    """Run the example program (cached_runs)."""
    return cached_runs(kb, program)


def of_type(result: RunResult, kind: str) -> list[dict[str, object]]:
    return [e for e in result.events if e["type"] == kind]
