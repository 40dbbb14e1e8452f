"""Where a command may write: never over its own inputs, a study's own files or a special file."""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Sequence
from pathlib import Path

from armcli.errors import ArmcliError

#: A study folder's own files and folders, which no output may replace or go into.
STUDY_OWN = ("study.toml", "sessions", "questionnaires", "unfiled", ".armcli-lock")


def check_output(option: str, path: Path, inputs: Sequence[Path] = (), study: Path | None = None) -> None:
    """Refuse an output path that would destroy what the command reads or a study holds: an empty name, a
    folder, a device, FIFO or socket, one of ``inputs`` (or inside an input folder such as a session), or a
    study's own file or folder (``study``: its folder). Raises ArmcliError naming ``option`` and the path."""
    if not str(path).strip():
        raise ArmcliError(f"{option}: give a file name")
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise ArmcliError(f"{option} {path}: cannot be written ({exc.strerror or exc})") from None
    if mode is not None and stat.S_ISDIR(mode):
        raise ArmcliError(f"{option} {path}: is a folder; give a file name")
    if mode is not None and not stat.S_ISREG(mode):
        raise ArmcliError(f"{option} {path}: is not a regular file (a device, FIFO or socket); give a file name")
    where = path.resolve()
    for source in inputs:
        source = Path(source).resolve()
        if where == source or (source.is_dir() and where.is_relative_to(source)):
            raise ArmcliError(f"{option} {path}: is this command's input ({source}); write it elsewhere")
    if study is not None:
        root = Path(study).resolve()
        for name in STUDY_OWN:
            own = root / name
            if where == own or where.is_relative_to(own):
                raise ArmcliError(f"{option} {path}: is the study's own {name}; write it elsewhere")


def check_writable(folder: Path) -> None:
    """Refuse to start a person's session whose files cannot be written (a read-only or full disk), naming
    the folder; the probe goes in the nearest folder that exists (nothing is created for a session that is
    then refused) and asks for room for a session's first write, not only for a name."""
    folder = Path(folder)
    while not folder.exists() and folder.parent != folder:
        folder = folder.parent
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".armcli-write-check.", suffix=".tmp") as probe:
            probe.write(b"\0" * 65536)
            probe.flush()
            os.fsync(probe.fileno())
    except OSError as exc:
        raise ArmcliError(f"{folder}: cannot be written ({exc.strerror or exc}); nothing was run") from None


def unfiled_place(base: Path, name: str) -> Path:
    """Where a person's session that cannot go where it was asked is kept whole: ``base/unfiled/<name>-<UTC
    time>`` (``base`` None: the user's temporary folder's ``armcli``), never a name already used."""
    from datetime import UTC, datetime

    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    first = Path(base) / "unfiled" / f"{name}-{stamp}"
    place, n = first, 1
    while place.exists() or place.with_name(place.name + ".jsonl").exists():
        n += 1
        place = first.with_name(f"{first.name}-{n}")
    return place


def temporary_base() -> Path:
    """The user's temporary folder's ``armcli``: the last place a session is kept when nothing else can be
    written."""
    return Path(tempfile.gettempdir()) / "armcli"
