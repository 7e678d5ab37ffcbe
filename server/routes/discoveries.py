"""POST /discoveries, GET /discoveries, GET /discoveries/{id}, POST /discoveries/{id}/cancel,
POST /discoveries/{id}/accept, GET /discoveries/{id}/report.md,
GET /discoveries/{id}/placed_by_fault.png."""

from __future__ import annotations

from typing import Annotated, Any

import anyio
from fastapi import APIRouter, Depends, Request
from fastapi.responses import PlainTextResponse, Response

from reprise.server import schemas
from reprise.server.deps import Page
from reprise.server.discoveries import DiscoveryManager

router = APIRouter(prefix="/discoveries", tags=["discoveries"])
NOT_FOUND: dict[int | str, dict[str, Any]] = {
    404: {"model": schemas.Error, "description": "No such discovery"}
}
NO_REPORT: dict[int | str, dict[str, Any]] = {
    409: {"model": schemas.Error, "description": "It has no report (yet)"}
}


async def discoveries(request: Request) -> DiscoveryManager:
    m: DiscoveryManager = request.app.state.discoveries
    return m


Discoveries = Annotated[DiscoveryManager, Depends(discoveries)]


@router.post(
    "",
    status_code=201,
    response_model=schemas.DiscoveryOut,
    responses={
        404: {"model": schemas.Error, "description": "No such program or run"},
        422: {"model": schemas.Error},
        429: {"model": schemas.Error, "description": "A discovery is under way"},
    },
)
def post_discovery(body: schemas.DiscoveryIn, manager: Discoveries) -> dict[str, Any]:
    """Search for recovery rules that turn the trials a campaign of the program halts on
    into placed ones, each proven on trials it was not found on and on a regression
    campaign of every fault type (``reprise discover``); in the background, on worker
    processes of its own. With ``run_id``: "find a rule for this" halted run."""
    return manager.submit(body.model_dump())


@router.get("", response_model=list[schemas.DiscoveryOut])
def list_discoveries(manager: Discoveries, page: Page) -> list[dict[str, Any]]:
    """The discoveries, without progress or report, a page at a time."""
    return manager.listing(page.limit, page.after)


@router.get("/{discovery_id}", response_model=schemas.DiscoveryOut, responses=NOT_FOUND)
def get_discovery(discovery_id: str, manager: Discoveries) -> dict[str, Any]:
    """Progress while it runs; the report once it has ended."""
    return manager.get(discovery_id)


@router.post(
    "/{discovery_id}/cancel",
    response_model=schemas.DiscoveryOut,
    responses={**NOT_FOUND, 409: {"model": schemas.Error, "description": "It has ended"}},
)
def cancel_discovery(discovery_id: str, manager: Discoveries) -> dict[str, Any]:
    """Stop it between two runs; it ends ``cancelled`` with what it had found."""
    return manager.cancel(discovery_id)


@router.post(
    "/{discovery_id}/accept",
    status_code=201,
    response_model=schemas.RuleOut,
    responses={**NOT_FOUND, **NO_REPORT, 422: {"model": schemas.Error}},
)
async def accept_rule(
    discovery_id: str, body: schemas.AcceptIn, manager: Discoveries
) -> dict[str, Any]:
    """Add a rule the discovery proposed, by its name, as POST /rules adds a rule (every
    check; a new rule set version)."""
    return await anyio.to_thread.run_sync(manager.accept, discovery_id, body.rule)


@router.get(
    "/{discovery_id}/report.md",
    response_class=PlainTextResponse,
    responses={200: {"content": {"text/markdown": {}}}, **NOT_FOUND, **NO_REPORT},
)
def get_markdown(discovery_id: str, manager: Discoveries) -> PlainTextResponse:
    """The report in Markdown: each rule with its support, what was not recovered."""
    return PlainTextResponse(manager.markdown(discovery_id), media_type="text/markdown")


@router.get(
    "/{discovery_id}/placed_by_fault.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}, **NOT_FOUND, **NO_REPORT},
)
def get_plot(discovery_id: str, manager: Discoveries) -> Response:
    """Placed by fault type on the held-out trials, without and with the accepted rules."""
    return Response(manager.plot(discovery_id), media_type="image/png")
