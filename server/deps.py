"""Shared checks of the routes, as typed dependencies."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Request

from server.services import RuleBook, RunManager
from server.settings import Settings


def settings(request: Request) -> Settings:
    s: Settings = request.app.state.settings
    return s


def runs(request: Request) -> RunManager:
    m: RunManager = request.app.state.runs
    return m


def rules(request: Request) -> RuleBook:
    b: RuleBook = request.app.state.rules
    return b


def _check_token(config: Settings, authorization: str | None) -> None:
    assert config.token is not None
    expected = f"Bearer {config.token}"
    if authorization is None or not hmac.compare_digest(authorization.encode(), expected.encode()):
        raise HTTPException(
            status_code=401,
            detail="missing or wrong token: send the header Authorization: Bearer $REPRISE_TOKEN",
            headers={"WWW-Authenticate": "Bearer"},
        )


def authorized(
    config: Annotated[Settings, Depends(settings)],
    authorization: Annotated[str | None, Header()] = None,
) -> None:
    """Mutating requests carry ``Authorization: Bearer $REPRISE_TOKEN`` when a token is set."""
    if config.token is not None:
        _check_token(config, authorization)


def read_access(
    request: Request,
    config: Annotated[Settings, Depends(settings)],
    authorization: Annotated[str | None, Header(include_in_schema=False)] = None,
) -> None:
    """With ``REPRISE_TOKEN_FOR_READS``, reading needs the token too."""
    if config.token is not None and config.token_for_reads and request.method in ("GET", "HEAD"):
        _check_token(config, authorization)


Runs = Annotated[RunManager, Depends(runs)]
Rules = Annotated[RuleBook, Depends(rules)]
Config = Annotated[Settings, Depends(settings)]
Authorized = Depends(authorized)
ReadAccess = Depends(read_access)
