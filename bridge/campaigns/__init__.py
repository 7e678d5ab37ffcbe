"""Campaigns: many runs of one program with faults drawn at random, judged by the knowledge
base (``trials``), and their report (``report``)."""
