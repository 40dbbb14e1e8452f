"""One session outside a study (``armcli session``, ``armcli record``, ``armcli import``): a command's
options and files resolved into a plan by the session builder (:mod:`armcli.study.build`), failing early,
before anything runs or is written; then the outputs written, each atomically."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from armcli.errors import ArmcliError
from armcli.formats.names import check_name
from armcli.formats.outputs import check_writable
from armcli.formats.recording import recording_header, write_recording
from armcli.formats.toml_files import load_arm, load_world
from armcli.formats.trials import write_session
from armcli.interfaces import INTERFACES
from armcli.sim.session import SessionConfig
from armcli.sim.tasks import TaskRules
from armcli.study.build import SessionPlan, SessionRun, build_session, plan_replay


def prepare_session(
    *,
    interface,
    task,
    trials,
    participant,
    seed,
    time_limit,
    recording,
    arm,
    world,
    settings,
    audio_anywhere=False,
    live=False,
    speech_audio=False,
) -> SessionPlan:
    """Check every option and file; a recording's header supplies what was not given, and must agree with
    what was (its arm, world and settings included: a difference is an error naming the field)."""
    if interface not in INTERFACES:
        raise ArmcliError(f"unknown interface {interface!r}; choose one of: {', '.join(INTERFACES)}")
    check_name(participant, "participant", "--participant: ")
    if speech_audio and (interface != "depth" or live or recording is not None):
        raise ArmcliError("--speech-audio is for a scripted participant on the depth interface")
    options = dict(task=task, trials=trials, seed=seed, time_limit_s=time_limit)
    if recording is not None and Path(recording).suffix.lower() in (".bag", ".db3"):
        return _realsense_plan(Path(recording), interface, participant, arm, world, settings, options)
    if recording is not None:
        plan = plan_replay(
            recording,
            interface=interface,
            arm=arm,
            world=world,
            settings=settings,
            expect={"task": task, "trials": trials, "seed": seed, "time_limit": time_limit},
            option_prefix="--",
            audio_anywhere=audio_anywhere,
        )
        return plan  # its header's participant is a name: the recording's reader checked it
    given = {k: v for k, v in options.items() if v is not None}
    source = "human" if live else "scripted"
    from armcli.formats.population import load_population

    population = load_population() if source == "scripted" else None
    seed_value = given.get("seed", 0)
    numbers: dict[str, Any] = {k: float(v) if k == "time_limit_s" else v for k, v in given.items()}
    return build_session(
        interface,
        arm=arm,
        world=world,
        settings=settings,
        participant=participant,
        source=source,
        population=population,
        voice_seed=seed_value if speech_audio else None,
        **numbers,
    )


def _realsense_plan(recording: Path, interface, participant, arm, world, settings, options) -> SessionPlan:
    """A RealSense recording: its tracked hand drives the depth interface; the rest comes from options (a
    person's hand, replayed from a file made elsewhere: source ``recorded``)."""
    if interface != "depth":
        raise ArmcliError(f"{recording}: a RealSense recording drives the depth interface, not {interface}")
    from armcli.devices.realsense import hand_samples
    from armcli.formats.session_meta import Segment

    events = hand_samples(recording)
    given = {k: v for k, v in options.items() if v is not None}
    if "time_limit_s" in given:
        given["time_limit_s"] = float(given["time_limit_s"])
    device = f"RealSense file {recording.name}"
    plan = build_session(
        "depth",
        arm=arm,
        world=world,
        settings=settings,
        participant=participant,
        source="recorded",
        device=device,
        **given,
    )
    segment = Segment("recorded", device, 1)
    header = recording_header(plan.arm, plan.layout, plan.config, plan.settings, [segment])
    return dataclasses.replace(plan, replayed=((segment, events),), recording=header)


def _finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def render_session_json(result) -> str:
    """The trial records as a JSON array (times that did not happen are null)."""
    rows = [{k: _finite_or_none(v) for k, v in r.as_dict().items()} for r in result.trials]
    return json.dumps(rows, indent=2)


def finish_session(run: SessionRun, out: Path | None, save_recording: Path | None, live: bool = False) -> None:
    """Write what was asked for, each file atomically: the recording first (it is the data: the trials can
    be made again from it), then the ``--out`` folder. A failure to write is a named error that says what
    was kept; a person's session (``live``) that cannot be written where asked is kept whole in the user's
    temporary folder. A path that cannot work is refused before anything is written."""
    check_session_outputs(out, save_recording)
    if save_recording is not None:
        if live:
            run.write_or_keep(save_recording)
        else:
            try:
                run.write_recording(save_recording)
            except OSError as exc:
                raise ArmcliError(f"{save_recording}: cannot write the recording: {exc.strerror or exc}") from None
    if out is not None:
        try:
            write_session(out, run)
        except OSError as exc:
            if save_recording is not None:
                kept = f" (the recording is in {save_recording})"
            else:
                kept = f"; {run.keep_unfiled()}" if live else ""
            raise ArmcliError(f"{out}: cannot write the session: {exc.strerror or exc}{kept}") from None


def check_session_outputs(out: Path | None, save_recording: Path | None, live: bool = False) -> None:
    """Refuse an output that cannot work (``--out`` a file, ``--save-recording`` a folder); for a person's
    session (``live``) also a folder that cannot be written, before anyone starts."""
    if out is not None and out.exists() and not out.is_dir():
        raise ArmcliError(f"{out}: exists and is not a folder")
    if save_recording is not None and save_recording.is_dir():
        raise ArmcliError(f"{save_recording}: is a folder; --save-recording needs a file name")
    if live:
        for path in {p.parent for p in (out, save_recording) if p is not None}:
            check_writable(path)


def import_hand_recording(
    source: Path,
    out: Path,
    *,
    task: int,
    trials: int,
    seed: int,
    time_limit: float,
    participant: str,
    arm: Path | None,
    world: Path | None,
) -> int:
    """Write hand positions (a CSV, or a RealSense file's tracked hand) as a depth-interface recording;
    returns how many events it holds."""
    check_name(participant, "participant", "--participant: ")
    suffix = source.suffix.lower()
    if suffix in (".bag", ".db3"):
        from armcli.devices.realsense import hand_samples

        events = hand_samples(source)
    elif suffix == ".csv":
        from armcli.formats.hand_csv import read_hand_csv

        events = read_hand_csv(source)
    else:
        raise ArmcliError(
            f"{source}: armcli imports hand positions from CSV (.csv) or RealSense recordings (.bag, .db3)"
        )
    from armcli.formats.session_meta import Segment

    config = SessionConfig("depth", TaskRules(task, trials, time_limit), participant, seed)
    segment = Segment("recorded", f"hand positions {source.name}", 1)  # a person's hand, recorded elsewhere
    write_recording(out, recording_header(load_arm(arm), load_world(world), config, None, [segment]), events)
    return len(events)
