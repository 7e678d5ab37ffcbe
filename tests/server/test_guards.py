"""Unit tests of the connection guard, with a transport double (the behaviour it needs
from a real socket, a full send buffer, is out of reach of a test on loopback, where
the kernel takes megabytes)."""

from __future__ import annotations

import asyncio

import uvicorn
from fastapi import FastAPI

from reprise.server.guards import GuardedH11


class Transport(asyncio.Transport):
    """What the protocol writes, and whether it closed or aborted the connection."""

    def __init__(self) -> None:
        super().__init__()
        self.written = b""
        self.closing = False
        self.aborted = False

    def write(self, data: bytes | bytearray | memoryview) -> None:
        self.written += bytes(data)

    def close(self) -> None:
        self.closing = True

    def abort(self) -> None:
        self.aborted = self.closing = True

    def is_closing(self) -> bool:
        return self.closing

    def get_extra_info(self, name: str, default: object = None) -> object:
        return {"sockname": ("127.0.0.1", 8000), "peername": ("127.0.0.1", 40000)}.get(
            name, default
        )

    def pause_reading(self) -> None:
        pass

    def resume_reading(self) -> None:
        pass


def protocol(loop: asyncio.AbstractEventLoop) -> GuardedH11:
    config = uvicorn.Config(FastAPI(), http=GuardedH11)
    config.load()
    return GuardedH11(
        config=config, server_state=uvicorn.server.ServerState(), app_state={}, _loop=loop
    )


def test_a_client_that_takes_in_nothing_is_let_go() -> None:
    async def scenario() -> Transport:
        GuardedH11.body_timeout = 0.05
        p = protocol(asyncio.get_running_loop())
        t = Transport()
        p.connection_made(t)
        p.pause_writing()  # the answer waits in the buffer: the client reads nothing
        await asyncio.sleep(0.2)  # past the deadline the protocol armed
        return t

    try:
        t = asyncio.run(scenario())
    finally:
        GuardedH11.body_timeout = 30.0
    assert t.aborted


def test_a_client_that_takes_its_answer_in_stays() -> None:
    async def scenario() -> Transport:
        GuardedH11.body_timeout = 0.05
        p = protocol(asyncio.get_running_loop())
        t = Transport()
        p.connection_made(t)
        p.pause_writing()
        p.resume_writing()  # it reads in time
        await asyncio.sleep(0.2)
        p.connection_lost(None)
        return t

    try:
        t = asyncio.run(scenario())
    finally:
        GuardedH11.body_timeout = 30.0
    assert not t.aborted
