"""Limits on connections and requests that hold for every route, below the routes.

- :class:`GuardedH11` is uvicorn's HTTP/1.1 protocol with a deadline on each
  request head: a connection that opens and sends nothing, or sends its
  head a byte at a time (slowloris), is closed after
  ``header_timeout_seconds``. (uvicorn's own keep-alive timer is cancelled
  by any byte, and there is none before the first request.)
- :class:`RequestGuard` (ASGI middleware) refuses, before any route runs:
  a Host header that does not name this service (421: a web page on a
  rebound DNS name cannot reach it); a write (POST, DELETE) that a browser
  sends from another site (403: its ``Origin`` is not this service, or its
  ``Sec-Fetch-Site`` says cross-site); a body over ``max_request_bytes``
  (413) or slower than ``body_timeout_seconds`` (408).

Every refusal is JSON ``{"detail": ...}`` like the API's other errors.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any
from urllib.parse import urlsplit

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

from server.settings import Settings

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

WRITES = ("POST", "PUT", "PATCH", "DELETE")


class GuardedH11(H11Protocol):
    """uvicorn's h11 protocol, with a deadline for every request head."""

    header_timeout: float = 10.0  # set by serve() from the settings

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._head_deadline: asyncio.TimerHandle | None = None
        self._arm()

    def data_received(self, data: bytes) -> None:
        super().data_received(data)
        if self.conn.their_state is not h11.IDLE:  # the head is in
            self._disarm()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing():
            self._arm()  # the next request's head has the same deadline

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        super().connection_lost(exc)

    def _arm(self) -> None:
        self._disarm()
        self._head_deadline = self.loop.call_later(self.header_timeout, self._too_slow)

    def _disarm(self) -> None:
        if getattr(self, "_head_deadline", None) is not None:
            assert self._head_deadline is not None
            self._head_deadline.cancel()
            self._head_deadline = None

    def _too_slow(self) -> None:
        if self.conn.their_state is h11.IDLE and not self.transport.is_closing():
            self.transport.close()


class RequestGuard:
    """Host, origin and body checks for every request (see the module doc)."""

    def __init__(self, app: ASGIApp, settings: Settings) -> None:
        self.app = app
        self.settings = settings
        self.hosts = {h.lower() for h in settings.host_names()}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "")
        if _host_name(host) not in self.hosts:
            await _refuse(
                send,
                421,
                f"this service does not answer to the host name {host!r} "
                "(REPRISE_ALLOWED_HOSTS names the others it may)",
            )
            return
        if scope["method"] in WRITES and (problem := _cross_site(headers, host)) is not None:
            await _refuse(send, 403, problem)
            return
        declared = headers.get("content-length")
        limit = self.settings.max_request_bytes
        if declared is not None and declared.isdigit() and int(declared) > limit:
            await _refuse(send, 413, f"request body over {limit} bytes (max_request_bytes)")
            return
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.settings.body_timeout_seconds
        seen = 0
        body_done = False

        async def guarded() -> Message:
            nonlocal seen, body_done
            if body_done:  # later calls wait for the disconnect: no deadline
                return await receive()
            try:
                message = await asyncio.wait_for(receive(), max(0.0, deadline - loop.time()))
            except TimeoutError:
                raise _TooSlow from None
            seen += len(message.get("body", b""))
            if seen > limit:
                raise _TooLarge
            if not message.get("more_body", False):
                body_done = True
            return message

        try:
            await self.app(scope, guarded, send)
        except _TooLarge:
            await _refuse(send, 413, f"request body over {limit} bytes (max_request_bytes)")
        except _TooSlow:
            await _refuse(
                send,
                408,
                f"the request body did not arrive within {self.settings.body_timeout_seconds} s "
                "(body_timeout_seconds)",
            )


def _host_name(host: str) -> str:
    """The name in a Host header, without its port (and brackets of an IPv6 address)."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[1:].split("]", 1)[0]
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def _cross_site(headers: dict[str, str], host: str) -> str | None:
    """Why a write looks like it comes from a page of another site, or None."""
    fetch_site = headers.get("sec-fetch-site")
    if fetch_site is not None and fetch_site not in ("same-origin", "none"):
        return f"cross-site write refused (Sec-Fetch-Site: {fetch_site})"
    origin = headers.get("origin")
    if origin is None:
        return None  # not a browser (curl, scripts), or a same-origin form of old
    parts = urlsplit(origin)
    if origin == "null" or parts.netloc.lower() != host.strip().lower():
        return f"cross-site write refused: Origin {origin} is not this service ({host})"
    return None


async def _refuse(send: Send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


class _TooLarge(Exception):
    pass


class _TooSlow(Exception):
    pass
