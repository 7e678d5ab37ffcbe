"""The runtime: the monitor that runs a program beside the robot (``monitor``) and the
guards that say when a look may be skipped (``watch``)."""
