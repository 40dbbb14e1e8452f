"""What ``armcli gesture`` does: landmark frames from a JSON file (:mod:`armcli.formats.landmarks`) or an
image/video through the vision adapter, each hand classified, the first hand's gestures debounced into grip
commands."""

from __future__ import annotations

from pathlib import Path

from armcli.formats.landmarks import read_landmark_file
from armcli.vision.gestures import Debouncer, classify


def gesture_report(source: Path):
    """Per frame the gestures of each hand; and the grip commands of the first hand, debounced."""
    if source.suffix.lower() == ".json":
        frames = read_landmark_file(source)
    else:
        from armcli.vision.mediapipe import landmark_frames

        frames = landmark_frames(source)
    debouncer = Debouncer()
    rows, commands = [], []
    for t, hands in frames:
        labels = [classify(hand) for hand in hands]
        rows.append({"t": t, "gestures": labels})
        command = debouncer.update(labels[0] if labels else "unknown")
        if command:
            commands.append((t, command))
    return rows, commands
