"""Watching a session: find its recording (a file, a session folder, or a study folder and the session's
participant, interface and task), replay it from the recording alone into frames, and write the viewer page,
a still or an animation (``armcli replay``, ``armcli report --replays``).

Examples
--------
>>> from armcli.formats.toml_files import package_data
>>> pilot = package_data().parent.parent / "studies" / "pilot"
>>> recording_of(pilot, "P01", "keyboard", 1).name
'events.jsonl.gz'
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from armcli.errors import ArmcliError


def recording_of(source: Path, participant: str | None, interface: str | None, task: int | None) -> Path:
    """The recording a SOURCE names."""
    if not source.exists():
        raise ArmcliError(f"{source}: no such recording, session folder or study folder")
    if source.is_dir() and (source / "study.toml").exists():
        if participant is None or interface is None or task is None:
            raise ArmcliError(f"{source} is a study: name the session with --participant, --interface and --task")
        from armcli.study import load_study, session_folder

        spec = load_study(source)
        # names of the study's own, never a path: --participant ../.. read sessions outside the study
        if participant not in spec.participants:
            raise ArmcliError(f"--participant {participant[:80]!r}: not a participant of {source}")
        if interface not in spec.interfaces:
            raise ArmcliError(f"--interface {interface[:80]!r}: not an interface of {source}")
        if task not in spec.tasks:
            raise ArmcliError(f"--task {task}: not a task of {source}")
        source = session_folder(spec, participant, interface, task)
        if not source.is_dir():
            raise ArmcliError(f"{source}: no such session in the study")
    if source.is_dir():
        for name in ("events.jsonl.gz", "events.jsonl"):
            if (source / name).exists():
                return source / name
        raise ArmcliError(f"{source}: a folder without a recording (events.jsonl.gz)")
    if not source.is_file():  # a FIFO or a device would block the read forever
        raise ArmcliError(f"{source}: not a regular file (a FIFO, device or socket); give a recording")
    return source


#: The most frames a replay may draw (two hours of session at 30 frames/s; the pilot's sessions, 15 trials of
#: up to 60 s, at most 27,000).
MAX_REPLAY_FRAMES = 216_000
#: The most frames an animation draws (a GIF of a whole session would take minutes: cut a trial, or lower
#: the rate).
MAX_ANIMATION_FRAMES = 1500


def write_replay_outputs(
    recording: Path,
    *,
    fps: float,
    html: Path | None = None,
    png: Path | None = None,
    at_s: float = 0.0,
    animation: Path | None = None,
    trial: int | None = None,
    settings: Path | None = None,
    progress=None,
) -> list[str]:
    """Replay ``recording`` once and write what was asked (each file atomically); returns a line per file.
    ``progress(done, total)``: called after each frame of an animation."""
    from armcli.analysis import figures
    from armcli.formats.atomic import atomic_write, naming

    if html is None and png is None and animation is None:
        raise ArmcliError("name what to write: --html, --png, --gif or --mp4")
    from armcli.formats.outputs import check_output

    session = recording.parent if (recording.parent / "session.json").exists() else None
    inputs = [recording, *([session] if session else []), *([settings] if settings else [])]
    for option, out in (("--html", html), ("--png", png), ("--gif/--mp4", animation)):
        if out is not None:
            check_output(option, out, inputs)
    if not math.isfinite(at_s) or at_s < 0:
        raise ArmcliError(f"--at must be a time of 0 s or more, got {at_s}")
    data, title = replayed_frames(recording, fps, settings)
    if trial is not None and trial not in {t["trial"] for t in data["trials"]}:
        raise ArmcliError(
            f"{recording}: no trial {trial} (trials {data['trials'][0]['trial']}-{data['trials'][-1]['trial']})"
        )
    lines = []
    if html is not None:
        from armcli.analysis.replay_page import replay_html
        from armcli.station.bundle import renderer_sources

        shown = data if trial is None else {**data, "frames": [f for f in data["frames"] if f["trial"] == trial]}
        page = replay_html(shown, title, renderer_sources())
        with atomic_write(html) as handle:
            handle.write(page)
        lines.append(f"{html}: {len(shown['frames'])} frames at {fps:g} Hz, {len(page) / 1e6:.2f} MB")
    if png is not None:
        image = figures.replay_still(data, at_s)
        with atomic_write(png, "wb") as handle:
            handle.write(image)
        lines.append(f"{png}: the scene at {at_s:g} s")
    if animation is not None:
        count = sum(1 for f in data["frames"] if trial is None or f["trial"] == trial)
        if count > MAX_ANIMATION_FRAMES:
            raise ArmcliError(
                f"{count} frames would take minutes to draw (at most {MAX_ANIMATION_FRAMES}): cut one trial with "
                "--trial N, or lower --fps"
            )
        suffix = animation.suffix
        staging = animation.with_name(f".{animation.name}.part{suffix}")
        try:
            figures.replay_animation(data, staging, fps, trial, progress)
            os.replace(staging, animation)  # whole or not at all
        except RuntimeError as exc:
            raise ArmcliError(str(exc)) from None
        except BaseException as exc:
            try:
                staging.unlink(missing_ok=True)
            except OSError:
                pass
            if isinstance(exc, OSError):
                raise naming(exc, animation, staging) from None
            raise
        lines.append(f"{animation}: {count} frames at {fps:g} Hz")
    return lines


def replay_plan(recording: Path, settings: Path | None = None):
    """The plan a recording replays (arm, world, settings and segments from its header; ``settings``, when
    given, must equal the header's, and are used for a version-1 recording, which kept none)."""
    from armcli.study.build import plan_replay

    return plan_replay(recording, settings=settings)


def replayed_frames(recording: Path, fps: float, settings=None) -> tuple[dict, str]:
    """The replay's frames (:func:`armcli.analysis.replay.replay_frames`) and the page's title."""
    from armcli.analysis.replay import replay_frames

    plan = replay_plan(recording, settings)
    rules = plan.config.rules
    most = rules.trials * rules.time_limit_s * fps  # every trial to its time limit: the frames it may draw
    if most > MAX_REPLAY_FRAMES:
        # a header-only recording of 24 one-hour trials replayed for 8 minutes into 5.2 GB
        raise ArmcliError(
            f"{recording}: {rules.trials} trials of up to {rules.time_limit_s:g} s at {fps:g} frames/s may be "
            f"{most:,.0f} frames; a replay draws at most {MAX_REPLAY_FRAMES:,}: lower --fps"
        )
    try:
        data = replay_frames(plan, fps)
    except ValueError as exc:
        raise ArmcliError(str(exc)) from None
    config = plan.config
    return data, f"{config.participant}: {config.interface}, task {config.rules.task} ({recording.name})"
