"""Persistence on an embedded SQLite database under ``REPRISE_DATA_DIR``.

Programs, runs, each run's events and the pictures of its key moments, the
rules users added, campaigns and each campaign trial's outcome, and discoveries are written
as they happen, each in its own
transaction (WAL journal), so that after the server is killed everything
it had acknowledged is still there. A run or a campaign the server was in
the middle of when it stopped is marked ``interrupted`` when it starts
again (a campaign keeps the trials it had done).

The rule set has versions: every rule added or removed makes a new one,
recorded in ``rule_versions`` in the same transaction as the rule, so a
decision's ``rules_in_force`` can be resolved to the rules in force then.

Every failure to read or write is a :class:`StorageError` (503), never a
half-done change. The database file is watched: if it is deleted or
replaced while the server runs, every later write is refused (and
``/health`` says so) rather than going to a file nobody will open again.
"""

from __future__ import annotations

from reprise.server.store_campaigns import CampaignRecords
from reprise.server.store_discoveries import DiscoveryRecords
from reprise.server.store_programs import ProgramRecords
from reprise.server.store_rules import RuleRecords
from reprise.server.store_runs import RunRecords


class Store(ProgramRecords, RunRecords, CampaignRecords, DiscoveryRecords, RuleRecords):
    """One SQLite database, shared by the request handlers and the run threads.

    Its tables, a module each: ``store_programs.py``, ``store_runs.py`` (runs, their
    events and pictures), ``store_campaigns.py``, ``store_discoveries.py``,
    ``store_rules.py``; the database itself (opened, locked, transactions, quota):
    ``database.py``.
    """
