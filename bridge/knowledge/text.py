"""Text that can be written everywhere: what every text a user sends must be.

A JSON string may carry a lone half of a UTF-16 pair (``"\\ud800"``) or NUL
(``"\\u0000"``); neither can be written as UTF-8, into SWI-Prolog's text
(janus refuses it, leaving the engine in a bad state), or shown. Such text
is refused where it comes in, saying where it is.
"""

from __future__ import annotations

import json
import re
from typing import Any

_NOT_TEXT = re.compile("[\x00\ud800-\udfff]")


def unrepresentable(text: str) -> tuple[int, int, str] | None:
    """The first character of ``text`` that cannot be written, as (line, column, what),
    or None when there is none."""
    found = _NOT_TEXT.search(text)
    if found is None:
        return None
    at = found.start()
    line = text.count("\n", 0, at) + 1
    column = at - (text.rfind("\n", 0, at) + 1) + 1
    code = ord(found.group())
    said = (
        "character U+0000 (NUL) is not text"
        if code == 0
        else f"character U+{code:04X} is not text (a lone surrogate)"
    )
    return line, column, said


def representable(text: str, what: str) -> str:
    """``text``, when every character of it can be written.

    Raises:
        ValueError: naming ``what``, the line and column, and the character.
    """
    found = unrepresentable(text)
    if found is not None:
        line, column, said = found
        raise ValueError(f"{what}: line {line}, column {column}: {said}")
    return text


def shrunk(value: Any, chars: int) -> Any:
    """``value`` (JSON data) cut down to about ``chars`` characters of JSON: texts cut
    short with an ellipsis, lists cut with a last item saying how many more there were,
    a dict's room shared among its keys. What is small is left as it is."""
    if isinstance(value, str):
        return value if len(value) <= chars else value[: max(0, chars - 1)] + "…"
    if isinstance(value, list):
        kept: list[Any] = []
        used = 2
        for n, item in enumerate(value):
            left = chars - used
            if left < 24:
                kept.append(f"... {len(value) - n} more")
                break
            small = shrunk(item, left)
            used += len(json.dumps(small)) + 2
            kept.append(small)
        return kept
    if isinstance(value, dict):
        share = max(24, chars // max(1, len(value)))
        return {k: shrunk(v, share) for k, v in value.items()}
    return value
