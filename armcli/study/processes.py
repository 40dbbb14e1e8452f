"""Process-level housekeeping shared by the rooms that fork workers: how a worker starts, and handing freed
memory back to the system."""

from __future__ import annotations

import os
import signal
import sys


def worker_start() -> None:
    """A pool worker dies with the run that started it (even a kill -9 of it), and leaves Ctrl-C to it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
    if os.getppid() == 1:  # the parent died before the line above: do not run as an orphan
        os._exit(1)


def release_freed_memory() -> None:
    """Hand the memory freed so far back to the system (glibc keeps a freed heap for reuse): reading a
    large CSV leaves a third of a gigabyte of parser buffers behind, which would otherwise count in a
    report's peak. Nothing happens where the C library has no ``malloc_trim``."""
    import ctypes
    import ctypes.util

    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


#: Environment set for every armcli process before numpy is first imported (a value the user set is kept).
#: numpy's OpenBLAS otherwise starts a thread per core that spins while it waits for work: in a short report
#: that is 0.3 s of CPU taken from armcli's own second process (the figures), for no gain on a 100,000-
#: participant report (39 s either way, measured). One thread is also what the analysis holds its jobs to, so
#: that a product rounds the same on every machine; armcli's parallel work runs in processes.
PROCESS_ENVIRONMENT = {"OPENBLAS_NUM_THREADS": "1"}
