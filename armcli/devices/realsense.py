"""Intel RealSense recordings (``.bag``, ROS1, and ``.db3``, rosbag2) read with pyrealsense2's playback,
and the tracked hand turned into depth-interface hand samples.

pyrealsense2 (which needs Debian's ``libusb-1.0-0``) is the optional ``realsense`` extra; without it these
functions raise a one-line hint. Test recordings are written with pyrealsense2's software device and
recorder (which writes rosbag2 ``.db3``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armcli.devices.base import LiveDevice
from armcli.errors import ArmcliError, DeviceError, FormatError
from armcli.events import HandSample
from armcli.vision.handtrack import Intrinsics, track_hand


def _rs():
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        hint = " (and Debian's libusb-1.0-0)" if "libusb" in str(exc) else ""
        raise DeviceError(
            f"reading RealSense files needs pyrealsense2{hint}: pip install 'armcli[realsense]'"
        ) from None
    return rs


def depth_frames(path: str | Path, timeout_ms: int = 2000):
    """Yield (time s from the first frame, depth in m, Intrinsics) for every depth frame of a recording.

    Raises
    ------
    FormatError
        A missing, corrupt or truncated file, or one without a depth stream.
    """
    rs = _rs()
    path = Path(path)
    if not path.exists():
        raise FormatError(f"{path}: file not found")
    pipeline = rs.pipeline()
    config = rs.config()
    try:
        config.enable_device_from_file(str(path), repeat_playback=False)
        profile = pipeline.start(config)
    except RuntimeError as exc:
        raise FormatError(f"{path}: not a readable RealSense recording ({exc})") from None
    try:
        streams = [s for s in profile.get_streams() if s.stream_type() == rs.stream.depth]
        if not streams:
            raise FormatError(f"{path}: the recording has no depth stream")
        playback = profile.get_device().as_playback()
        playback.set_real_time(False)
        scale = profile.get_device().first_depth_sensor().get_depth_scale()
        vsp = streams[0].as_video_stream_profile()
        k = vsp.get_intrinsics()
        intrinsics = Intrinsics(k.width, k.height, k.fx, k.fy, k.ppx, k.ppy)
        first = None
        while True:
            try:
                frames = pipeline.wait_for_frames(timeout_ms)
            except RuntimeError:
                break  # the end of the recording (playback stops delivering)
            depth = frames.get_depth_frame()
            if not depth:
                continue
            stamp = depth.get_timestamp() / 1000.0
            first = stamp if first is None else first
            yield stamp - first, np.asanyarray(depth.get_data()).astype(float) * scale, intrinsics
    finally:
        pipeline.stop()


def hand_samples(path: str | Path) -> list[HandSample]:
    """Hand samples (depth-interface camera frame) from a RealSense recording; frames with no hand are
    skipped (the interface then stops the ball after its hand timeout).

    The file is read in a child process: librealsense can crash (a segmentation fault, not an exception) on
    a damaged recording or while shutting playback down, and that must end in a clear error here, not take
    armcli down. The child reports its results before any shutdown and leaves without running it.
    """
    import json
    import subprocess
    import sys

    path = Path(path)
    if not path.exists():
        raise FormatError(f"{path}: file not found")
    _rs()  # the hint for a missing extra, from this process
    for _ in range(2):
        done = subprocess.run(
            [sys.executable, "-c", "from armcli.devices.realsense import _child; _child()", str(path)],
            capture_output=True,
            text=True,
        )
        lines = done.stdout.splitlines()
        if lines and lines[-1] == "END":
            reply = json.loads(lines[-2])
            if "error" in reply:
                raise FormatError(reply["error"])
            return [HandSample(*row) for row in reply["samples"]]
    raise FormatError(
        f"{path}: the RealSense reader crashed on this file (exit {done.returncode}); is it a complete recording?"
    )


def _track_all(path: Path) -> list[HandSample]:
    samples = []
    last_t = -1.0
    for t, depth, intrinsics in depth_frames(path):
        position = track_hand(depth, intrinsics)
        if position is not None and t > last_t:
            samples.append(HandSample(round(t, 6), *(round(v, 5) for v in position)))
            last_t = t
    if not samples:
        raise FormatError(f"{path}: no hand found in any depth frame")
    return samples


def _child() -> None:
    """Child-process entry of :func:`hand_samples`: one JSON line, then END, then exit without teardown."""
    import json
    import os
    import sys

    try:
        reply = {"samples": [list(s[:4]) for s in _track_all(Path(sys.argv[1]))]}
    except ArmcliError as exc:
        reply = {"error": str(exc)}
    sys.stdout.write(json.dumps(reply) + "\nEND\n")
    sys.stdout.flush()
    os._exit(0)


class CameraSource(LiveDevice):
    """A live event source: a connected RealSense camera's depth stream, the hand tracked in every frame."""

    def __init__(self, timeout_ms: int = 1) -> None:
        rs = _rs()
        self.rs = rs
        if len(rs.context().query_devices()) == 0:
            raise DeviceError("no RealSense camera connected")
        self.pipeline = rs.pipeline()
        config = rs.config()
        config.enable_stream(rs.stream.depth)
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as exc:
            raise DeviceError(f"the RealSense camera would not start: {exc}") from None
        self.scale = profile.get_device().first_depth_sensor().get_depth_scale()
        k = profile.get_stream(rs.stream.depth).as_video_stream_profile().get_intrinsics()
        self.intrinsics = Intrinsics(k.width, k.height, k.fx, k.fy, k.ppx, k.ppy)
        self.lost_at: float | None = None

    def events_until(self, t: float, observation=None) -> list:
        if self.lost_at is not None:
            return []
        try:
            frames = self.pipeline.poll_for_frames()
        except RuntimeError:
            self.lost_at = t
            return []
        if not frames:
            return []
        depth = frames.get_depth_frame()
        if not depth:
            return []
        position = track_hand(np.asanyarray(depth.get_data()).astype(float) * self.scale, self.intrinsics)
        return [] if position is None else [HandSample(t, *(round(v, 5) for v in position))]

    def close(self) -> None:
        try:
            self.pipeline.stop()
        except RuntimeError:
            pass
