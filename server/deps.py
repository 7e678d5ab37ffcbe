"""The service's parts, as typed dependencies of the routes.

Each is ``async``: FastAPI runs a plain ``def`` dependency in its thread pool,
which costs more than the lookup itself. Access (the token) is checked
before any route, in ``server/guards.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Query, Request

from reprise.server.rulebook import RuleBook
from reprise.server.runs import RunManager
from reprise.server.settings import Settings


async def settings(request: Request) -> Settings:
    s: Settings = request.app.state.settings
    return s


async def runs(request: Request) -> RunManager:
    m: RunManager = request.app.state.runs
    return m


async def rules(request: Request) -> RuleBook:
    b: RuleBook = request.app.state.rules
    return b


MAX_PAGE = 1000  # items a listing gives at once: a listing is never built whole


@dataclass(frozen=True)
class PageOf:
    """A page of a listing: ``limit`` items after the item ``after`` (by id)."""

    limit: int
    after: str | None


async def page(
    limit: Annotated[
        int, Query(ge=1, le=MAX_PAGE, description="How many, at most (a page).")
    ] = MAX_PAGE,
    after: Annotated[
        str | None,
        Query(max_length=64, description="The id of the last of the page before."),
    ] = None,
) -> PageOf:
    return PageOf(limit, after)


Page = Annotated[PageOf, Depends(page)]
Runs = Annotated[RunManager, Depends(runs)]
Rules = Annotated[RuleBook, Depends(rules)]
Config = Annotated[Settings, Depends(settings)]
