"""The runtime: the monitor that runs a program beside the robot (``monitor``), the robot's
side of a recovery (``recovery``), the guards that say when a look may be skipped
(``watch``), a run's events (``events``) and its budget (``budget``)."""
