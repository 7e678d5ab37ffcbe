"""Rules at run time: POST /rules, GET /rules, DELETE /rules/{id}."""

from __future__ import annotations

from typing import Any

import anyio
from fastapi import APIRouter, Request, Response

from reprise.bridge.errors import RuleError
from reprise.server import schemas
from reprise.server.bodies import body_doc, json_or_text
from reprise.server.deps import Config, Page, Rules
from reprise.server.rulebook import RuleBook
from reprise.server.settings import Settings

router = APIRouter(prefix="/rules", tags=["rules"])


@router.post(
    "",
    status_code=201,
    response_model=schemas.RuleOut,
    responses={
        422: {
            "model": schemas.Error,
            "description": "Syntax error (line, column), a goal outside the vocabulary, or a "
            "rule that would not keep its place",
        },
        409: {"model": schemas.Error, "description": "A clash with a rule already there"},
        429: {"model": schemas.Error, "description": "Another rule is being added"},
    },
    openapi_extra=body_doc(schemas.RuleIn, "text"),
)
async def post_rule(request: Request, rules: Rules, config: Config) -> dict[str, Any]:
    """Add sensor rules, recovery rules, background knowledge or instruction semantics.

    The text is read as Prolog terms with the knowledge base's operators;
    clause bodies may call only the rule vocabulary (``GET /rules/vocabulary``);
    all clauses are added or none, and the rule set gets a new ``version``.
    Runs already going use it from their next monitoring decision. The body
    is JSON ``{text}``, or the rule text itself as ``text/plain``. 409 when it
    clashes with a rule there (a name, an instruction's semantics).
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
def list_rules(rules: Rules, page: Page) -> list[dict[str, Any]]:
    """Added rules (in the order recovery tries them, before the built-in ones), then
    built-in, a page at a time: ``limit`` of them after the rule ``after``."""
    return rules.listing(page.limit, page.after)


@router.get("/vocabulary", response_model=list[schemas.WordOut])
def vocabulary(rules: Rules) -> list[dict[str, Any]]:
    """What clause bodies and queries may call, and nothing else (``kb/vocabulary.pl``)."""
    return rules.kb.vocabulary()


@router.get(
    "/versions/{version}",
    response_model=schemas.RuleSetOut,
    responses={404: {"model": schemas.Error}},
)
def rule_set(version: int, rules: Rules) -> dict[str, Any]:
    """The added rules in force in rule set ``version``: what a decision event's
    ``rules_in_force`` and a proof's ``rules_version`` refer to (the built-in
    rules are always in force)."""
    return rules.rule_set(version)


@router.delete(
    "/{rule_id}",
    status_code=204,
    responses={404: {"model": schemas.Error}, 409: {"model": schemas.Error}},
)
def delete_rule(rule_id: str, rules: Rules) -> Response:
    """Remove an added rule (409 for a built-in one, or one that rules that stay need)."""
    rules.remove(rule_id)
    return Response(status_code=204)
