"""Fault injection, as SQLite tests its I/O: the N-th write, fsync, rename or mkdir of this process fails.

``failing(operation, n, code)`` patches the calls every armcli writer goes through: ``open`` (builtins and
io, so pathlib, gzip, pandas, matplotlib and Pillow are covered) hands back files whose raw writes (the
8 KiB chunks the operating system sees) are counted; ``os.fsync``; ``os.replace`` and ``os.rename``;
``os.mkdir`` (pathlib's, shutil's and tempfile's). The error is the one the system gives: a write or an
fsync names no file, a rename names both, a mkdir names its folder.
"""

from __future__ import annotations

import builtins
import errno
import io
import os
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

OPERATIONS = ("write", "fsync", "rename", "mkdir")
ERRORS = (errno.ENOSPC, errno.EROFS, errno.EIO)


@dataclass
class Plan:
    """Which call fails: the ``n``-th ``operation`` (1-based), with ``code``; ``counts`` counts the calls of
    every operation (a plan that never fires measures a clean run)."""

    operation: str | None
    n: int
    code: int
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(OPERATIONS, 0))
    where: str = ""  # the armcli line whose call failed, for a test's message

    @property
    def fired(self) -> bool:
        return self.operation is not None and self.counts[self.operation] >= self.n

    def hit(self, operation: str, *names) -> None:
        self.counts[operation] += 1
        if operation == self.operation and self.counts[operation] == self.n:
            frames = [f for f in traceback.extract_stack() if "/armcli/" in f.filename and "/tests/" not in f.filename]
            self.where = " < ".join(f"{Path(f.filename).name}:{f.lineno}" for f in reversed(frames[-3:]))
            raise OSError(self.code, os.strerror(self.code), *names)


def _writing(mode: str) -> bool:
    return any(flag in mode for flag in "wax+")


class _CountedFile(io.FileIO):
    """A raw file whose writes go through the plan."""

    plan: Plan

    def write(self, data) -> int:
        self.plan.hit("write")
        return super().write(data)


def _open_counted(plan: Plan, real_open):
    """``open`` as Python's own, but a file opened for writing is built on a :class:`_CountedFile`."""

    def counted_open(file, mode="r", buffering=-1, encoding=None, errors=None, newline=None, closefd=True, opener=None):
        if not _writing(mode):
            return real_open(file, mode, buffering, encoding, errors, newline, closefd, opener)
        raw_mode = mode.replace("b", "").replace("t", "")
        raw = _CountedFile(file, raw_mode, closefd=closefd, opener=opener)
        raw.plan = plan
        if buffering == 0:
            return raw
        size = buffering if buffering > 1 else io.DEFAULT_BUFFER_SIZE
        buffered = io.BufferedRandom(raw, size) if "+" in mode else io.BufferedWriter(raw, size)
        if "b" in mode:
            return buffered
        text = io.TextIOWrapper(buffered, encoding, errors, newline, line_buffering=buffering == 1)
        text.mode = mode
        return text

    return counted_open


@contextmanager
def failing(operation: str | None, n: int = 0, code: int = errno.ENOSPC) -> Iterator[Plan]:
    """Make this process's ``n``-th ``operation`` (one of :data:`OPERATIONS`) fail with ``code``; with
    ``operation`` None nothing fails and the plan counts the calls."""
    plan = Plan(operation, n, code)
    saved = {
        "open": (builtins, "open", builtins.open),
        "io.open": (io, "open", io.open),
        "fsync": (os, "fsync", os.fsync),
        "replace": (os, "replace", os.replace),
        "rename": (os, "rename", os.rename),
        "mkdir": (os, "mkdir", os.mkdir),
    }
    real = {key: value for key, (_, _, value) in saved.items()}
    counted = _open_counted(plan, real["open"])

    def fsync(fd):
        plan.hit("fsync")
        return real["fsync"](fd)

    def replace(src, dst, *args, **kwargs):
        plan.hit("rename", os.fspath(src), None, os.fspath(dst))
        return real["replace"](src, dst, *args, **kwargs)

    def rename(src, dst, *args, **kwargs):
        plan.hit("rename", os.fspath(src), None, os.fspath(dst))
        return real["rename"](src, dst, *args, **kwargs)

    def mkdir(path, mode=0o777, *args, **kwargs):
        plan.hit("mkdir", os.fspath(path))
        return real["mkdir"](path, mode, *args, **kwargs)

    builtins.open = io.open = counted
    os.fsync, os.replace, os.rename, os.mkdir = fsync, replace, rename, mkdir
    try:
        yield plan
    finally:
        for module, name, value in saved.values():
            setattr(module, name, value)


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (symlinks not followed), by its relative path."""
    return {
        str(path.relative_to(folder)): path.read_bytes()
        for path in sorted(folder.rglob("*"))
        if path.is_file() and not path.is_symlink()
    }


def schedule(count: int) -> list[int]:
    """The N to try for an operation a clean run made ``count`` times: the first three, the middle and the
    last (with ARMCLI_FAULTS_EVERY set, as the long run in ``make bench`` does, every one)."""
    if os.environ.get("ARMCLI_FAULTS_EVERY"):
        return list(range(1, count + 1))
    return sorted({n for n in (1, 2, 3, (count + 1) // 2, count) if 1 <= n <= count})
