"""The robots a cell can be given: each one's name, model, gripper, opening and reach."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from reprise.server import schemas
from reprise.sim.robot import DEFAULT_ROBOT, describe, robot_names

router = APIRouter(prefix="/robots", tags=["robots"])


@router.get("", response_model=list[schemas.RobotOut])
def robots() -> list[dict[str, Any]]:
    """Every robot there is a description of (sim/robots/), the default first: name one as
    ``robot`` in POST /runs, /campaigns or /discoveries; the program is the same."""
    return [describe(name).summary() | {"default": name == DEFAULT_ROBOT} for name in robot_names()]
