"""PyBullet, quietly.

PyBullet's C code prints its build time when it is imported and at every
``connect``, which would corrupt ``reprise run --json``; :func:`quiet_stdout` sends those lines to
/dev/null. Everything in ``sim`` takes ``pybullet`` from here.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send what C code writes on file descriptors 1 and 2 to /dev/null meanwhile."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
        ctypes.CDLL(None).fflush(None)  # C buffers the line: flush it while it goes nowhere
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


with quiet_stdout():
    import pybullet
    import pybullet_data

__all__ = ["pybullet", "pybullet_data", "quiet_stdout"]
