"""One lock per study: every command that writes into a study folder holds ``.armcli-lock`` while it
writes, so that two of them never interleave their writes and lose one another's data."""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from armcli.errors import StudyError
from armcli.study.spec import LOCK_FILE

#: How often a waiting writer tries the lock again, s.
RETRY_S = 0.05


@contextmanager
def study_lock(folder: str | os.PathLike, command: str, wait_s: float = 0.0) -> Iterator[None]:
    """Hold the study's lock while ``command`` (what the holder is, for the message) writes into
    ``folder``. A second writer waits up to ``wait_s`` seconds, then refuses, naming the holder and since
    when ("held by pid 123 (armcli study run), since 2026-12-25T08:00:00Z"). The lock is flock's: the system
    releases it when the holder dies, so a crashed command never leaves the study locked."""
    path = Path(folder) / LOCK_FILE
    try:
        handle = open(path, "a+", encoding="utf-8")
    except OSError as exc:
        raise StudyError(f"{folder}: cannot open the study's lock ({exc.strerror or exc})") from None
    try:
        deadline = time.monotonic() + max(wait_s, 0.0)
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    handle.seek(0)
                    holder = handle.read().strip() or "another armcli process"
                    waited = f" (waited {wait_s:g} s)" if wait_s > 0 else ""
                    raise StudyError(
                        f"{folder}: the study is being written by another command: held by {holder}{waited}; "
                        "wait for it to finish and try again"
                    ) from None
                time.sleep(RETRY_S)
        since = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        try:
            handle.seek(0)
            handle.truncate()
            handle.write(f"pid {os.getpid()} (armcli {command}), since {since}\n")
            handle.flush()
        except OSError as exc:  # a full or read-only disk: nothing may be written into the study now
            raise StudyError(
                f"{folder}: cannot write the study's lock ({exc.strerror or exc}); nothing was written"
            ) from None
        yield
    finally:
        handle.close()
