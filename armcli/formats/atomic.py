"""Atomic writes: a file or a folder appears whole, or not at all, with the permissions a plain open gives."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


def _read_umask() -> int:
    current = os.umask(0)  # reading the umask means setting it; it is put back at once
    os.umask(current)
    return current


# Read once, at import: setting the umask (even back) while other threads create files would be a race.
_UMASK = _read_umask()


def default_file_mode() -> int:
    """The permissions a plain ``open`` gives a new file here (0o666 less the umask)."""
    return 0o666 & ~_UMASK


@contextmanager
def atomic_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Build a folder under a temporary name beside ``path`` and rename it into place only on success,
    replacing any folder already there. A crash part way leaves the old folder (or none), plus at most a
    hidden ``.<name>.*.tmp`` staging folder that the next run may delete."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        os.chmod(staging, 0o777 & ~_UMASK)  # mkdtemp's folders are owner-only; give what mkdir would
        yield staging
        if path.exists():
            old = path.with_name(f".{path.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(path, old)
            os.replace(staging, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


@contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w") -> Iterator[Any]:
    """Write ``path`` through a temporary file in the same folder, renamed into place only on success.

    A crash or Ctrl-C part way leaves the old file (or none) and no partial one. The file gets the
    permissions a plain ``open`` would give it (the temporary file's are owner-only).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        text: dict[str, Any] = {} if "b" in mode else {"encoding": "utf-8", "newline": ""}
        with os.fdopen(fd, mode, **text) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
