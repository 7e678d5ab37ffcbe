"""Rules at run time: POST /rules, GET /rules, DELETE /rules/{id}."""

from __future__ import annotations

from typing import Any

import anyio
from fastapi import APIRouter, Request, Response

from bridge.errors import RuleError
from server import schemas
from server.bodies import body_doc, json_or_text
from server.deps import Authorized, Config, Rules
from server.services import RuleBook
from server.settings import Settings

router = APIRouter(prefix="/rules", tags=["rules"])


@router.post(
    "",
    status_code=201,
    response_model=schemas.RuleOut,
    dependencies=[Authorized],
    responses={
        422: {
            "model": schemas.Error,
            "description": "Syntax error (line, column), unsafe goal, or not a rule",
        }
    },
    openapi_extra=body_doc(schemas.RuleIn, "text"),
)
async def post_rule(request: Request, rules: Rules, config: Config) -> dict[str, Any]:
    """Add sensor rules, recovery rules, background knowledge or instruction semantics.

    The text is read as Prolog terms with the knowledge base's operators;
    bodies must be safe (library(sandbox)); all clauses are added or none.
    Runs already going use it from their next monitoring decision. The body
    is JSON ``{text}``, or the rule text itself as ``text/plain``.
    """
    body = await json_or_text(request, schemas.RuleIn, "text")
    return await anyio.to_thread.run_sync(add_rule, body, rules, config)


def add_rule(body: schemas.RuleIn, rules: RuleBook, config: Settings) -> dict[str, Any]:
    if len(body.text) > config.max_rule_chars:
        raise RuleError(
            "invalid",
            f"the rule text is {len(body.text)} characters long; at most "
            f"{config.max_rule_chars} are accepted (max_rule_chars)",
        )
    return rules.add(body.text)


@router.get("", response_model=list[schemas.RuleOut])
def list_rules(rules: Rules) -> list[dict[str, Any]]:
    """Added rules (in the order recovery tries them, before the built-in ones), then built-in."""
    return rules.listing()


@router.delete(
    "/{rule_id}",
    status_code=204,
    dependencies=[Authorized],
    responses={404: {"model": schemas.Error}, 409: {"model": schemas.Error}},
)
def delete_rule(rule_id: str, rules: Rules) -> Response:
    rules.remove(rule_id)
    return Response(status_code=204)
