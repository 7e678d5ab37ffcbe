"""The local engine: workers as processes of this machine (multiprocessing ``spawn``: each a
fresh interpreter with its own SWI-Prolog and PyBullet), each linked by a pipe."""

from __future__ import annotations

import contextlib
import multiprocessing
import queue
import signal
import threading
from typing import Any

from reprise.bridge.engines.messages import WorkerGone
from reprise.bridge.engines.worker import serve


def _exit_text(code: int | None) -> str:
    if code is None:
        return "it stopped answering"
    if code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
        return f"killed by signal {-code}"
    return f"it exited with status {code}"


class LocalWorker:
    """A worker process of this machine, linked by a pipe.

    What is sent goes through a queue and a thread of its own: a worker that
    does not read (stopped, or hung in C) never holds up the one who sends.
    """

    _context = multiprocessing.get_context("spawn")

    def __init__(self, kind: str, number: int) -> None:
        parent, child = self._context.Pipe(duplex=True)
        self._conn = parent
        self._proc = self._context.Process(
            target=serve, args=(child,), name=f"reprise-{kind}-{number}", daemon=True
        )
        self._proc.start()
        child.close()
        self.pid = self._proc.pid
        self.name = f"local {kind} worker {number} (pid {self.pid})"
        self._outbox: queue.SimpleQueue[Any] = queue.SimpleQueue()
        threading.Thread(
            target=self._send_all, name=f"reprise-send-{self.pid}", daemon=True
        ).start()

    def send(self, message: Any) -> None:
        self._outbox.put(message)

    def _send_all(self) -> None:
        while (message := self._outbox.get()) is not None:
            try:
                self._conn.send(message)
            except OSError:
                return  # the worker is gone: recv says how

    def recv(self, timeout: float) -> Any:
        try:
            if not self._conn.poll(timeout):
                return None
            return self._conn.recv()
        except (EOFError, OSError):
            raise WorkerGone(self._gone()) from None

    def alive(self) -> bool:
        return self._proc.is_alive()

    def _gone(self) -> str:
        self._proc.join(timeout=5)
        return _exit_text(self._proc.exitcode)

    def kill(self) -> None:
        with contextlib.suppress(OSError):
            self._proc.kill()
        self._proc.join(timeout=10)
        self._outbox.put(None)
        self._conn.close()
