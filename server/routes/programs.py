"""POST /programs, GET /programs, GET /programs/{id}."""

from __future__ import annotations

from fastapi import APIRouter

from bridge.errors import NotFoundError, Problem, ProgramError
from bridge.language import parse_program
from server import schemas
from server.deps import Authorized, Config, Runs
from server.services import new_id

router = APIRouter(prefix="/programs", tags=["programs"])


@router.post(
    "",
    status_code=201,
    response_model=schemas.ProgramOut,
    dependencies=[Authorized],
    responses={422: {"model": schemas.ProgramError, "description": "Parse or semantics error"}},
)
def post_program(body: schemas.ProgramIn, runs: Runs, config: Config) -> dict[str, object]:
    """Check a program (parse, and meaning in the knowledge base) and keep it."""
    check_length(body.source, config.max_program_chars)
    program = parse_program(body.source, runs.kb)
    pid = new_id("prog")
    runs.store.add_program(pid, body.name, body.source, list(program.texts))
    stored = runs.store.program(pid)
    assert stored is not None
    return stored


@router.get("", response_model=list[schemas.ProgramOut])
def list_programs(runs: Runs) -> list[dict[str, object]]:
    return runs.store.programs()


@router.get(
    "/{program_id}", response_model=schemas.ProgramOut, responses={404: {"model": schemas.Error}}
)
def get_program(program_id: str, runs: Runs) -> dict[str, object]:
    program = runs.store.program(program_id)
    if program is None:
        raise NotFoundError(f"no program {program_id}")
    return program


def check_length(source: str, limit: int) -> None:
    if len(source) > limit:
        raise ProgramError(
            [
                Problem(
                    1,
                    1,
                    f"the program is {len(source)} characters long; "
                    f"at most {limit} are accepted (max_program_chars)",
                )
            ]
        )
