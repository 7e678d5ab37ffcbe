"""Live followers of a run: its events as they happen (``GET /runs/{id}/events``, SSE).

:class:`Followers` is the part of :class:`~reprise.server.runs.RunManager`
that request handlers follow a run live with: a follower waits on the
event loop (no thread), is woken when an event of its run is stored, and
is sent the events after the last it had; an ended run's events are read
from the store a page at a time. Live followers and streams of ended runs
are bounded (``max_subscribers_per_run``, ``max_subscribers``,
``max_replays``).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncGenerator
from typing import TYPE_CHECKING, Any

from reprise.bridge.errors import BusyError
from reprise.server.settings import Settings
from reprise.server.store import Store

if TYPE_CHECKING:
    from reprise.server.runs import _Active

SentEvent = tuple[int, str, str]  # an event as a follower is sent it: seq, type, JSON
FOLLOW_PAGE = 16  # events of an ended run read from the store at once (64 KiB each at most)


class Followers:
    """The live followers of runs: a part of :class:`~reprise.server.runs.RunManager`,
    which sets what is declared here in its ``__init__`` and keeps ``_active``."""

    settings: Settings
    store: Store
    _active: dict[str, _Active]
    _subscribers: int
    _replays: int  # streams of ended runs (touched only on the event loop)
    _loop: asyncio.AbstractEventLoop | None

    if TYPE_CHECKING:

        def run(self, rid: str) -> dict[str, Any]: ...  # RunManager's

    def attach(self, loop: asyncio.AbstractEventLoop) -> None:
        """The event loop live followers wait on (set when the app starts)."""
        self._loop = loop

    def _wake(self, active: _Active) -> None:
        """Tell the followers of a run, on the event loop, that something happened."""
        loop = self._loop
        if loop is None:
            return

        def resolve() -> None:
            for waiter in list(active.waiters):
                if not waiter.done():
                    waiter.set_result(None)

        with contextlib.suppress(RuntimeError):  # the loop has closed: nobody follows
            loop.call_soon_threadsafe(resolve)

    async def follow(self, rid: str, after: int) -> AsyncGenerator[list[SentEvent], None]:
        """The run's events after seq ``after``, as they happen: each item a batch of
        events (seq, type, JSON), or an empty batch when nothing happened for
        ``keepalive_seconds``. An ended run's, a page at a time from the store.

        Costs no thread while it waits. Raises BusyError when the run, or the
        service, has as many followers as it takes.
        """
        self.run(rid)  # 404 before anything else
        active = self._active.get(rid)
        if active is None:
            async for page in self._replay(rid, after):
                yield page
            return
        if active.subscribers >= self.settings.max_subscribers_per_run:
            raise BusyError(
                f"run {rid} already has {active.subscribers} live followers "
                "(max_subscribers_per_run)"
            )
        if self._subscribers >= self.settings.max_subscribers:
            raise BusyError(
                f"{self._subscribers} live followers already (max_subscribers): try again later"
            )
        loop = asyncio.get_running_loop()
        active.subscribers += 1
        self._subscribers += 1
        try:
            seq = after
            while True:
                batch, done = self._since(active, seq)
                if batch:
                    seq = batch[-1][0]
                    yield batch
                    continue
                if done:
                    return
                waiter: asyncio.Future[None] = loop.create_future()
                active.waiters.add(waiter)
                try:
                    if not self._pending(active, seq):  # nothing slipped in meanwhile
                        try:
                            await asyncio.wait_for(waiter, self.settings.keepalive_seconds)
                        except TimeoutError:
                            yield []
                finally:
                    active.waiters.discard(waiter)
        finally:
            active.subscribers -= 1
            self._subscribers -= 1

    async def _replay(self, rid: str, after: int) -> AsyncGenerator[list[SentEvent], None]:
        """An ended run's events, a page at a time from the store (read in a thread): at
        most max_replays at once, each holding one page (a reader that does not read holds
        up its own stream only)."""
        if self._replays >= self.settings.max_replays:
            raise BusyError(
                f"{self._replays} streams of ended runs already (max_replays): read "
                "GET /runs/{id}/trace, or try again later"
            )
        self._replays += 1
        try:
            while True:
                page = await asyncio.to_thread(self.store.event_rows, rid, after, FOLLOW_PAGE)
                if page:
                    yield page
                if len(page) < FOLLOW_PAGE:
                    return
                after = page[-1][0]
        finally:
            self._replays -= 1

    @staticmethod
    def _since(active: _Active, seq: int) -> tuple[list[SentEvent], bool]:
        with active.lock:
            return active.texts[seq:], active.recorded

    @staticmethod
    def _pending(active: _Active, seq: int) -> bool:
        with active.lock:
            return len(active.events) > seq or active.recorded
