"""The Reprise HTTP service: ``create_app()`` builds it, ``serve()`` runs it on uvicorn."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Awaitable, Callable, MutableMapping
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from bridge.errors import (
    BusyError,
    ConflictError,
    FaultSpecError,
    KnowledgeError,
    NotFoundError,
    ProgramError,
    RepriseError,
)
from bridge.kb import KnowledgeBase
from server import schemas
from server.routes import programs, rules, runs
from server.services import RuleBook, RunManager
from server.settings import Settings
from server.store import Store

log = logging.getLogger("reprise")

STATUS = {  # the one place bridge errors become HTTP codes
    ProgramError: 422,
    FaultSpecError: 422,
    KnowledgeError: 422,
    NotFoundError: 404,
    ConflictError: 409,
    BusyError: 429,
}


def create_app(settings: Settings | None = None) -> FastAPI:
    """The application; nothing is opened until it starts (lifespan)."""
    config = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        kb = KnowledgeBase()
        kb.setup()
        store = Store(config.data_dir)
        store.open()
        interrupted = store.interrupt_active_runs()
        book = RuleBook(kb, store)
        broken = book.restore()
        if interrupted:
            log.warning("runs cut off when the server last stopped: %s", ", ".join(interrupted))
        if broken:
            log.warning("stored rules that no longer load: %s", ", ".join(broken))
        app.state.settings = config
        app.state.rules = book
        app.state.runs = RunManager(kb, store, book, config)
        try:
            yield
        finally:
            app.state.runs.shutdown()
            book.unload()
            store.close()

    app = FastAPI(
        title="Reprise",
        version="0.1.0",
        description="Automatic error recovery for robot programs: post programs, run them on a "
        "simulated robot with faults, add rules while the service runs, read the world models "
        "and the inference traces.",
        lifespan=lifespan,
    )
    app.add_middleware(BodyLimit, limit=config.max_request_bytes)
    app.include_router(programs.router)
    app.include_router(runs.router)
    app.include_router(rules.router)

    @app.get("/health", response_model=schemas.HealthOut, tags=["health"])
    def health(request: Request) -> dict[str, Any]:
        manager: RunManager = request.app.state.runs
        return {
            "status": "ok",
            "active_runs": manager.active_count(),
            "rules_added": len(request.app.state.rules.in_force()),
        }

    @app.exception_handler(RepriseError)
    async def reprise_error(request: Request, exc: RepriseError) -> JSONResponse:
        status = next((code for cls, code in STATUS.items() if isinstance(exc, cls)), 400)
        body: dict[str, Any] = {"detail": str(exc)}
        if isinstance(exc, ProgramError):
            body["problems"] = [p.__dict__ for p in exc.problems]
        return JSONResponse(body, status_code=status)

    @app.exception_handler(RequestValidationError)
    async def bad_request(request: Request, exc: RequestValidationError) -> JSONResponse:
        parts = []
        for error in exc.errors():
            where = ".".join(str(p) for p in error.get("loc", ()) if p != "body") or "body"
            parts.append(f"{where}: {error.get('msg', 'invalid')}")
        return JSONResponse({"detail": "; ".join(parts)}, status_code=422)

    return app


Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]


class BodyLimit:
    """Refuse request bodies over ``limit`` bytes with 413, whatever Content-Length says."""

    def __init__(self, app: Callable[[Scope, Receive, Send], Awaitable[None]], limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers", [])).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await self._refuse(send)
            return
        seen = 0

        async def counting() -> Message:
            nonlocal seen
            message = await receive()
            seen += len(message.get("body", b""))
            if seen > self.limit:
                raise _TooLarge
            return message

        try:
            await self.app(scope, counting, send)
        except _TooLarge:
            await self._refuse(send)

    async def _refuse(self, send: Send) -> None:
        body = f'{{"detail": "request body over {self.limit} bytes (max_request_bytes)"}}'.encode()
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [(b"content-type", b"application/json")],
            }
        )
        await send({"type": "http.response.body", "body": body})


class _TooLarge(Exception):
    pass


def serve(settings: Settings) -> None:
    """Run the service on uvicorn; refuses an open interface without a token."""
    import uvicorn

    if settings.unauthenticated_on_open_interface():
        raise RepriseError(
            f"refusing to serve on {settings.host} without REPRISE_TOKEN: anyone could add rules. "
            "Set REPRISE_TOKEN, or serve on 127.0.0.1"
        )
    if settings.token is None:
        print(
            "reprise: no REPRISE_TOKEN set: serving on loopback only, requests are not "
            "authenticated",
            flush=True,
        )
    print(f"reprise: API docs at http://{settings.host}:{settings.port}/docs", flush=True)
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="info")
