"""The service's settings, from the environment (``REPRISE_*``) or ``reprise serve`` options."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationError
from pydantic_settings import BaseSettings, SettingsConfigDict

from reprise.bridge.errors import RepriseError

LOOPBACK = ("127.0.0.1", "localhost", "::1")


class Settings(BaseSettings):
    """Every limit of the service, named once, with why."""

    model_config = SettingsConfigDict(env_prefix="REPRISE_", allow_inf_nan=False)

    @classmethod
    def load(cls, **overrides: Any) -> Settings:
        """The settings from the environment and ``overrides``.

        Raises:
            RepriseError: naming each setting (as its variable) that is wrong, and why.
        """
        try:
            return cls(**overrides)
        except ValidationError as e:
            wrong = "; ".join(
                f"REPRISE_{'_'.join(str(p) for p in err['loc']).upper()}: {err['msg']}"
                for err in e.errors()
            )
            raise RepriseError(f"bad setting: {wrong}") from None

    token: str | None = Field(
        default=None, description="Bearer token that mutating requests must carry; unset: none."
    )
    token_for_reads: bool = Field(
        default=False,
        description="With a token set, GET requests need it too (runs, models and traces "
        "are then private to who holds it).",
    )
    data_dir: Path = Field(
        default=Path("data"),
        description="Where the SQLite database of programs, runs and rules lives.",
    )
    host: str = "127.0.0.1"
    port: int = 8000
    allowed_hosts: list[str] = Field(
        default_factory=list,
        description="Host names (the Host header) the service answers to besides loopback and "
        "--host: a browser page on any other name (DNS rebinding) is refused.",
    )
    executor: Literal["local", "ray"] = Field(
        default="local",
        description="Where runs are carried out: worker processes of this machine (local), or "
        "Ray actors (ray: a local Ray, or the cluster at ray_address).",
    )
    ray_address: str | None = Field(
        default=None,
        description="With executor ray: the address of a running Ray cluster to join "
        "(ray://host:10001, or host:6379); unset starts a Ray of this machine on loopback.",
    )
    max_concurrent_runs: int = Field(
        default_factory=lambda: len(os.sched_getaffinity(0)),  # the cores this process may use
        ge=1,
        le=256,
        description="Runs carried out at once, each by a worker process of its own (its own "
        "SWI-Prolog and PyBullet); more wait. Default: the machine's cores.",
    )
    worker_silence_seconds: float = Field(
        default=10.0,
        gt=0,
        description="A run's worker that sends nothing for this long (a busy one says it is "
        "alive every second) is ended, and its run fails saying so.",
    )
    cancel_grace_seconds: float = Field(
        default=0.5,
        gt=0,
        description="A cancelled run stops at its next physics step; if its worker is still "
        "busy after this (a rule computing), the worker is ended.",
    )
    query_worker_seconds: float = Field(
        default=10.0,
        gt=0,
        description="A query's worker must answer within this (its goal is cut off at "
        "max_seconds_per_call); past it the worker is ended and the query refused (422).",
    )
    rule_suspect_runs: int = Field(
        default=3,
        ge=1,
        description="An added rule cut off in this many runs in a row (of the runs it ran in) "
        "is said to be suspect on GET /rules: it stops every run that uses it.",
    )
    max_paced_seconds: float = Field(
        default=120.0,
        gt=0,
        description="A run given a pace (to be watched) keeps it this long at most, then goes "
        "on as fast as the machine computes (the outcome is the same): a run worker is "
        "everyone's, and 900 s of simulated time at pace 0.5 would hold one for half an hour.",
    )
    max_pending_runs: int = Field(
        default=32, description="Runs waiting for a free slot; more are refused (429)."
    )
    max_concurrent_queries: int = Field(
        default=2,
        ge=1,
        le=64,
        description="Queries evaluated at once, each in a query worker process (each may take "
        "up to the knowledge base's max_seconds_per_call of one core); more are refused (429).",
    )
    max_waiting_rule_changes: int = Field(
        default=4,
        ge=0,
        description="Rule changes that wait for the one being made (each holds a thread of "
        "the pool everyone's requests share); more are refused at once (429).",
    )
    max_concurrent_checks: int = Field(
        default=2,
        ge=1,
        description="Programs checked at once (parsed, their meaning and the cell: POST "
        "/programs, a run of a text, a campaign, coverage), one a core; a few more wait "
        "(max_waiting_checks), the rest are refused at once (429).",
    )
    max_waiting_checks: int = Field(
        default=8, ge=0, description="Program checks that wait for one of those under way."
    )
    rule_lock_seconds: float = Field(
        default=5.0,
        description="How long adding or removing a rule waits for the one being made, and a "
        "program check for a place among max_concurrent_checks (each takes at most "
        "max_seconds_per_call), before it is refused (429).",
    )
    max_subscribers_per_run: int = Field(
        default=16, description="Live followers (SSE) of one run; more are refused (429)."
    )
    max_subscribers: int = Field(
        default=1024,
        description="Live followers (SSE) of all runs together (429 beyond): more than every "
        "run that may be waiting or going can have (max_pending_runs and the workers, each "
        "max_subscribers_per_run), so that no one's runs can take all of it.",
    )
    max_replays: int = Field(
        default=64,
        ge=1,
        description="Streams of ended runs' events at once (429 beyond; GET /runs/{id}/trace "
        "is the way to read those): each holds a page of events until its reader takes it.",
    )
    keepalive_seconds: float = Field(
        default=10.0, description="An SSE comment this often, so proxies keep the stream open."
    )
    max_request_bytes: int = Field(
        default=256 * 1024, description="Largest request body; programs and rules are small."
    )
    max_program_chars: int = Field(default=64 * 1024, description="Longest program text.")
    max_rule_chars: int = Field(default=16 * 1024, description="Longest rule text in one POST.")
    max_rule_book_chars: int = Field(
        default=32 * 2**20,
        description="Text of all the rules in force together: every worker holds them all "
        "(507 beyond: remove some first).",
    )
    max_rule_book_clauses: int = Field(
        default=20_000,
        ge=1,
        description="Clauses of all the rules in force together (507 beyond): each worker "
        "holds them all and loads them as it starts; 20,000 load in seconds and keep a look's "
        "budget within reach (the knowledge base itself takes up to max_added_clauses).",
    )
    max_rule_book_sensor_rules: int = Field(
        default=2_000,
        ge=0,
        description="Sensor rules users may add in all (507 beyond): a look at the sensors "
        "goes through every one that applies to its run (about 15 us each: 2,000 add 30 ms to "
        "each of a run's dozen full looks, within a look's budget on a machine four times "
        "slower); a rule that names a frame, frame(Name), applies only in runs that declare it.",
    )
    max_data_bytes: int = Field(
        default=8 * 2**30,
        ge=2**20,
        description="The data dir's quota (the database and its journal): past it every write "
        "is refused (507), in words, and nothing stored is touched.",
    )
    max_faults: int = Field(default=16, description="Faults one run may inject.")
    max_campaign_trials: int = Field(
        default=5_000,
        ge=1,
        le=100_000,
        description="Trials one campaign may ask for (its report keeps every one).",
    )
    max_concurrent_campaigns: int = Field(
        default=1,
        ge=1,
        le=16,
        description="Campaigns under way at once (their runs share the run workers); "
        "more are refused (429).",
    )
    max_discovery_trials: int = Field(
        default=2_000,
        ge=1,
        le=100_000,
        description="Trials a discovery may ask for, in its campaign, its held-out trials "
        "and its regression campaign each (it runs them again for every candidate).",
    )
    max_discovery_minutes: float = Field(
        default=60.0,
        gt=0,
        le=24 * 60,
        description="The longest budget a discovery may ask for.",
    )
    discovery_workers: int = Field(
        default=2,
        ge=1,
        le=64,
        description="Worker processes of a discovery's own (it tries rules in force in "
        "them: users' runs never meet a candidate).",
    )
    header_timeout_seconds: float = Field(
        default=10.0,
        description="A connection must send a whole request head within this of opening "
        "(or of its last response): idle and slow clients are cut off.",
    )
    body_timeout_seconds: float = Field(
        default=30.0, description="A request body must arrive within this."
    )
    keep_alive_seconds: int = Field(
        default=5, description="An idle keep-alive connection is closed after this."
    )
    max_connections: int = Field(
        default=512, description="Open connections at once; more are answered 503."
    )

    def unauthenticated_on_open_interface(self) -> bool:
        """True when the service would accept unauthenticated writes from other machines."""
        return self.token is None and self.host not in LOOPBACK

    def host_names(self) -> set[str]:
        """The names the Host header may give (without port)."""
        return {*LOOPBACK, self.host, *self.allowed_hosts}
