"""The faults a run can be given: each type, the instructions it happens during, its keys."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from reprise.server import schemas
from reprise.sim.faults import FAULT_TYPES

router = APIRouter(prefix="/faults", tags=["faults"])


@router.get("", response_model=list[schemas.FaultTypeOut])
def fault_types() -> list[dict[str, Any]]:
    """Every fault type, as a spec ``TYPE[@INDEX][:key=value,...]`` takes it: the kind of
    instruction INDEX must name (``needs``), the INDEX it takes when left out, and each
    key's default and range (``slot``'s high end is the program's number of slots)."""
    return [
        {
            "type": t.name,
            "needs": t.needs,
            "default_index": t.default_index,
            "keys": {
                name: {
                    "default": k.default,
                    "low": k.low,
                    "high": k.high,
                    "unit": k.unit,
                    "whole": k.whole,
                }
                for name, k in t.keys.items()
            },
        }
        for t in FAULT_TYPES.values()
    ]
