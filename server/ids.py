"""The ids the service gives what it keeps: runs, programs, rules, campaigns, queries."""

from __future__ import annotations

import uuid


def new_id(prefix: str) -> str:
    return f"{prefix}-{uuid.uuid4().hex[:12]}"
