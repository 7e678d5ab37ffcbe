"""Fixtures for the service: the real app in process, and a real uvicorn on 127.0.0.1."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from reprise.server.main import create_app
from reprise.server.settings import Settings
from tests.conftest import EXAMPLE, ROOT

TEST_HOST = "testserver"  # the Host header TestClient sends


def settings_for(data_dir: Path, **values: Any) -> Settings:
    """Settings of an app under TestClient (which names itself testserver)."""
    return Settings(data_dir=data_dir, allowed_hosts=[TEST_HOST], **values)


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    with TestClient(create_app(settings_for(tmp_path))) as c:
        yield c


@pytest.fixture
def program_id(client: TestClient) -> str:
    r = client.post("/programs", json={"name": "feeder", "source": EXAMPLE.read_text()})
    assert r.status_code == 201, r.text
    return str(r.json()["id"])


def follow(client: TestClient | httpx.Client, run_id: str) -> list[dict[str, Any]]:
    """Read the run's Server-Sent Events to the end of the stream (it ends with the run)."""
    events = []
    with client.stream("GET", f"/runs/{run_id}/events", timeout=120) as r:
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        for line in r.iter_lines():
            if line.startswith("data: "):
                events.append(json.loads(line[len("data: ") :]))
    return events


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    """``reprise serve`` in a subprocess on 127.0.0.1; stopped by the fixture."""

    def __init__(self, data_dir: Path, env: dict[str, str] | None = None) -> None:
        self.data_dir = data_dir
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = {**os.environ, "REPRISE_DATA_DIR": str(data_dir), **(env or {})}
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "reprise.cli", "serve", "--port", str(self.port)],
            cwd=ROOT,
            env=self.env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(
                    f"server exited: {self.proc.stderr.read().decode() if self.proc.stderr else ''}"
                )
            try:
                if httpx.get(f"{self.url}/health", timeout=1).status_code == 200:
                    return
            except httpx.TransportError:
                time.sleep(0.1)  # polling for the port to open, bounded by the deadline
        raise RuntimeError("server did not answer /health within 60 s")

    def kill(self) -> None:
        """kill -9: no shutdown of any kind."""
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def server(tmp_path: Path) -> Iterator[Server]:
    s = Server(tmp_path / "data")
    s.start()
    yield s
    s.stop()
