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
            try:
                os.replace(staging, path)
            except BaseException:
                os.replace(old, path)  # the old folder back where it was: never neither of the two
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, path)
    except OSError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise naming(exc, path, staging) from None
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
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:  # gone already, or the disk will not even let it go: the error that matters is exc
            pass
        if isinstance(exc, OSError):
            raise naming(exc, path, Path(tmp)) from None
        raise


def naming(exc: OSError, path: Path, staging: Path) -> OSError:
    """``exc`` as the user should read it: about ``path``, not the staging file or folder it was written
    through (a failed write or fsync names no file at all; a rename names the staging one)."""
    named = Path(exc.filename) if isinstance(exc.filename, str | os.PathLike) else None
    if named is None or named == staging:
        where = path
    elif named.is_relative_to(staging):
        where = path / named.relative_to(staging)
    else:
        return exc
    return OSError(exc.errno, exc.strerror, os.fspath(where))
