"""The service's parts, as typed dependencies of the routes.

Each is ``async``: FastAPI runs a plain ``def`` dependency in its thread pool,
which costs more than the lookup itself. Access (the token) is checked
before any route, in ``server/guards.py``.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from server.services import RuleBook, RunManager
from server.settings import Settings


async def settings(request: Request) -> Settings:
    s: Settings = request.app.state.settings
    return s


async def runs(request: Request) -> RunManager:
    m: RunManager = request.app.state.runs
    return m


async def rules(request: Request) -> RuleBook:
    b: RuleBook = request.app.state.rules
    return b


Runs = Annotated[RunManager, Depends(runs)]
Rules = Annotated[RuleBook, Depends(rules)]
Config = Annotated[Settings, Depends(settings)]
