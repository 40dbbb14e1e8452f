"""``armcli study record``: the CLI's live device and view for :func:`armcli.study.record.record_participant`."""

from __future__ import annotations

from pathlib import Path


def record_condition(
    folder: Path,
    participant: str,
    *,
    interface: str | None,
    source: Path | None,
    redo: bool,
    say,
    resume: bool = False,
    microphone: bool = False,
) -> tuple[str, bool]:
    """:func:`~armcli.study.record.record_participant` with this terminal's live view and device."""
    from armcli.cli.live import live_runner
    from armcli.study.record import record_participant

    return record_participant(
        folder,
        participant,
        interface=interface,
        source=source,
        redo=redo,
        resume=resume,
        say=say,
        live=live_runner(microphone),
        microphone=microphone,
    )
