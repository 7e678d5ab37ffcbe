"""Campaigns: many runs of one program with faults drawn at random (``draws``), in varied
cells (``variants``), run and judged by the knowledge base (``trials``), and their report
(``report``)."""
