"""The layout's rules, read from the source with ast: one module owns each outside library, and the
pure core never touches files, clocks or the terminal."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "armcli"
OWNERS = {"typer": {"cli"}, "rich": {"render"}, "pymunk": {"world"}, "matplotlib": {"report"},
          "pygame": {"joystick_live"}, "pyrealsense2": {"realsense"}, "mediapipe": {"vision"}, "cv2": {"vision"},
          "pocketsphinx": {"speech"}, "sounddevice": {"microphone"}, "onnxruntime": {"verifier"},
          "sklearn": {"speech_training"}, "openwakeword": set()}
PURE = {"kinematics", "tasks", "stats", "interfaces", "participants", "gestures", "control", "layout", "events"}
IMPURE = {"time", "datetime", "logging", "subprocess", "socket", "tomllib", "shutil", "tempfile"}


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        yield path.relative_to(PACKAGE).with_suffix("").parts, path


def test_each_outside_library_has_one_owner():
    for parts, path in modules():
        for library in imports_of(path) & set(OWNERS):
            assert parts[-1] in OWNERS[library] or parts[0] in OWNERS[library], f"{path.name} imports {library}"


def test_pure_core_touches_no_files_clocks_or_terminal():
    for parts, path in modules():
        if parts[0] not in PURE:
            continue
        found = imports_of(path) & IMPURE
        assert not found, f"{path.name} imports {found}"
        source = path.read_text(encoding="utf-8")
        for call in ("open(", "print(", "input("):
            assert f" {call}" not in source and f"\n{call}" not in source, f"{path.name} calls {call}"
