"""A gate: work a request must wait for (a program checked, a rule changed), a few at
a time, and a few more waiting; the rest refused at once (429)."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from reprise.bridge.errors import BusyError


class Gate:
    """At most ``at_once`` holders, and at most ``waiting`` more who wait, each at most
    ``seconds``: the rest are refused at once. Work a request must wait for (a program
    checked, a rule added) holds a thread while it waits; so do the waiters, and the
    thread pool is everyone's."""

    def __init__(self, at_once: int, waiting: int, seconds: float, what: str, limits: str) -> None:
        self._slots = threading.BoundedSemaphore(at_once)
        self._lock = threading.Lock()
        self._waiting = 0
        self.limit = waiting
        self.seconds = seconds
        self.what = what
        self.limits = limits  # the settings, named in a refusal

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Hold a place.

        Raises:
            BusyError: as many wait already, or none came free in time.
        """
        if not self._slots.acquire(blocking=False):
            with self._lock:
                if self._waiting >= self.limit:
                    raise BusyError(
                        f"{self.what}: the service is busy with {self.limit} more waiting "
                        f"({self.limits}), try again"
                    )
                self._waiting += 1
            try:
                came = self._slots.acquire(timeout=self.seconds)
            finally:
                with self._lock:
                    self._waiting -= 1
            if not came:
                raise BusyError(
                    f"{self.what}: waited {self.seconds:g} s for those under way ({self.limits}), "
                    "try again"
                )
        try:
            yield
        finally:
            self._slots.release()
