"""The service's settings, from the environment (``REPRISE_*``) or ``reprise serve`` options."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

LOOPBACK = ("127.0.0.1", "localhost", "::1")


class Settings(BaseSettings):
    """Every limit of the service, named once, with why."""

    model_config = SettingsConfigDict(env_prefix="REPRISE_")

    token: str | None = Field(
        default=None, description="Bearer token that mutating requests must carry; unset: none."
    )
    data_dir: Path = Field(
        default=Path("data"),
        description="Where the SQLite database of programs, runs and rules lives.",
    )
    host: str = "127.0.0.1"
    port: int = 8000
    max_concurrent_runs: int = Field(
        default=4, description="Runs simulated at once: each takes a physics client and a thread."
    )
    max_pending_runs: int = Field(
        default=32, description="Runs waiting for a free slot; more are refused (429)."
    )
    max_request_bytes: int = Field(
        default=256 * 1024, description="Largest request body; programs and rules are small."
    )
    max_program_chars: int = Field(default=64 * 1024, description="Longest program text.")
    max_rule_chars: int = Field(default=16 * 1024, description="Longest rule text in one POST.")
    max_faults: int = Field(default=16, description="Faults one run may inject.")

    def unauthenticated_on_open_interface(self) -> bool:
        """True when the service would accept unauthenticated writes from other machines."""
        return self.token is None and self.host not in LOOPBACK
