"""Synthetic inputs the tests share: model hands (landmarks), depth images of a hand, RealSense files."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from armcli.devices.realsense import _rs
from armcli.vision.gestures import FINGERS, THUMB
from armcli.vision.handtrack import Intrinsics

# ------------------------------------------------------------------------------------------------------
# Synthetic hands: landmarks of a model hand in any pose
# ------------------------------------------------------------------------------------------------------

_MCP_X = (-0.36, -0.12, 0.12, 0.34)  # index .. pinky knuckles across the palm (right hand, palm to camera)
_SEGMENTS = ((0.45, 0.27, 0.2), (0.5, 0.3, 0.22), (0.47, 0.28, 0.2), (0.37, 0.22, 0.18))


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    x, y, z = axis
    c, s, v = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    return np.array(
        [
            [c + x * x * v, x * y * v - z * s, x * z * v + y * s],
            [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
            [z * x * v - y * s, z * y * v + x * s, c + z * z * v],
        ]
    )


def synthetic_hand(
    finger_flex: list[float],
    thumb_flex: float,
    thumb_spread: float,
    rotation: np.ndarray | None = None,
    scale: float = 1.0,
    offset=(0.0, 0.0, 0.0),
    noise: float = 0.0,
    mirror: bool = False,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Landmarks of a model hand (21, 3), y down, in units of palm length before ``scale``.

    ``finger_flex`` bends each of the four fingers (rad per joint, at MCP, PIP and DIP); ``thumb_flex`` bends
    the thumb's MCP and IP; ``thumb_spread`` opens the thumb away from the palm (rad). In the model's frame
    the fingers point up (-y) with the palm facing the camera; ``rotation`` (3 x 3) then turns the hand,
    ``mirror`` makes it a left hand, and ``noise`` adds Gaussian noise (in palm lengths) to every landmark.
    """
    p = np.zeros((21, 3))
    for f, (x, segments) in enumerate(zip(_MCP_X, _SEGMENTS)):
        base = np.array([x, -1.0 + 0.08 * abs(x), 0.0])
        chain = FINGERS[f]
        p[chain[0]] = base
        direction = np.array([0.0, -1.0, 0.0])
        point = base
        for j, length in enumerate(segments):
            # Curl toward the palm's front (-z, toward the camera).
            direction = _rotation(np.array([1.0, 0.0, 0.0]), finger_flex[f]) @ direction
            point = point + length * direction
            p[chain[j + 1]] = point
    # Thumb: from the wrist out to the index side. Extended it points up and away from the palm (more so as
    # it spreads); as it flexes its two outer segments turn across the front of the curled fingers.
    p[1] = np.array([-0.25, -0.25, -0.05])
    out = _rotation(np.array([0.0, 0.0, 1.0]), thumb_spread) @ np.array([-0.5, -0.75, -0.45])
    out /= np.linalg.norm(out)
    across = np.array([0.8, -0.2, -0.55])
    across /= np.linalg.norm(across)
    u = min(max(thumb_flex / 1.2, 0.0), 1.0)
    point = p[1]
    for j, (length, share) in enumerate(zip((0.35, 0.3, 0.26), (0.0, 0.5, 1.0))):
        direction = (1 - u * share) * out + u * share * across
        point = point + length * direction / np.linalg.norm(direction)
        p[THUMB[j + 1]] = point
    if mirror:
        p[:, 0] = -p[:, 0]
    if rotation is not None:
        p = p @ np.asarray(rotation).T
    if noise:
        rng = rng or np.random.default_rng(0)
        p = p + rng.normal(0.0, noise, p.shape)
    return p * scale + np.asarray(offset, dtype=float)


def rotation_taking(vector: np.ndarray, target: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """A rotation that turns ``vector`` onto ``target``, then rolls by ``roll`` about ``target``."""
    a = np.asarray(vector, float) / np.linalg.norm(vector)
    b = np.asarray(target, float) / np.linalg.norm(target)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        base = (
            np.eye(3)
            if a @ b > 0
            else _rotation(np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0]), math.pi)
        )
    else:
        base = _rotation(axis, math.atan2(s, float(a @ b)))
    return _rotation(b, roll) @ base


def render_hand(
    position_m: tuple[float, float, float], intrinsics: Intrinsics, half_size_m: float = 0.04, background_m: float = 2.0
) -> np.ndarray:
    """A depth image (m) of a flat square hand facing the camera at ``position_m`` (the tracker's frame)
    in front of a wall, for tests and for making recordings."""
    x, y, z = position_m
    image = np.full((intrinsics.height, intrinsics.width), background_m)
    u = -x / z * intrinsics.fx + intrinsics.ppx
    v = -y / z * intrinsics.fy + intrinsics.ppy
    half_u, half_v = half_size_m / z * intrinsics.fx, half_size_m / z * intrinsics.fy
    cols = np.arange(intrinsics.width)[None, :]
    rows = np.arange(intrinsics.height)[:, None]
    # Pixel centres inside the square (symmetric about the true centre, so the centroid is unbiased).
    inside = (np.abs(cols - u) <= half_u) & (np.abs(rows - v) <= half_v)
    image[inside] = z
    return image


def write_depth_recording(
    path: str | Path, images_m: list[np.ndarray], intrinsics: Intrinsics, fps: int = 30, depth_unit_m: float = 0.001
) -> None:
    """Write depth images (m) as a RealSense recording with the software device and recorder (.db3)."""
    rs = _rs()
    device = rs.software_device()
    sensor = device.add_sensor("Depth")
    k = rs.intrinsics()
    k.width, k.height, k.fx, k.fy, k.ppx, k.ppy = (
        intrinsics.width,
        intrinsics.height,
        intrinsics.fx,
        intrinsics.fy,
        intrinsics.ppx,
        intrinsics.ppy,
    )
    k.model, k.coeffs = rs.distortion.none, [0.0] * 5
    stream = rs.video_stream()
    stream.type, stream.index, stream.uid = rs.stream.depth, 0, 0
    stream.width, stream.height, stream.fps, stream.bpp, stream.fmt = (
        intrinsics.width,
        intrinsics.height,
        fps,
        2,
        rs.format.z16,
    )
    stream.intrinsics = k
    profile = sensor.add_video_stream(stream)
    sensor.add_read_only_option(rs.option.depth_units, depth_unit_m)
    recorder = rs.recorder(str(path), device)
    queue = rs.frame_queue()
    sensor.open(profile)
    sensor.start(queue)
    for i, image in enumerate(images_m):
        frame = rs.software_video_frame()
        frame.pixels = np.round(np.asarray(image) / depth_unit_m).astype(np.uint16)
        frame.stride, frame.bpp = intrinsics.width * 2, 2
        frame.timestamp = i * 1000.0 / fps
        frame.domain = rs.timestamp_domain.hardware_clock
        frame.frame_number = i
        frame.profile = profile.as_video_stream_profile()
        sensor.on_video_frame(frame)
        time.sleep(0.002)  # let the recorder take each frame in turn
    sensor.stop()
    sensor.close()
    del recorder


# ------------------------------------------------------------------------------------------------------
# Webcam frames: a model hand seen by a pinhole camera, as MediaPipe Hands reports it
# ------------------------------------------------------------------------------------------------------

#: A grown-up's wrist-to-middle-knuckle length, m (the model hand's unit).
PALM_LENGTH_M = 0.09
OPEN_HAND = ([0.05] * 4, 0.1, 0.5)
THUMBS_UP_HAND = ([1.1] * 4, 0.1, 0.5)


def webcam_frame(
    position_m,
    rotation: np.ndarray | None = None,
    aspect: float = 4 / 3,
    fov_deg: float = 65.0,
    pose=OPEN_HAND,
) -> tuple[list, list]:
    """(image landmarks, world landmarks) of a model hand whose palm centre is at ``position_m`` in the depth
    interface's camera frame (x toward the operator's right, y up, z from the camera, m): the image's
    normalised to its width and height (x across, y down), the world's in metres about the hand's centre,
    as MediaPipe Hands gives them. ``pose`` is ``synthetic_hand``'s finger flex, thumb flex and spread."""
    from armcli.vision.webcam import PALM, focal_length

    hand = synthetic_hand(*pose, rotation=rotation) * PALM_LENGTH_M  # y down, as a camera's image
    x, y, z = position_m
    palm = hand[list(PALM)].mean(axis=0)
    points = hand - palm + np.array([-x, -y, z])  # the camera's frame: the operator's right is its left
    f = focal_length(fov_deg)
    across = 0.5 + f * points[:, 0] / points[:, 2]
    down = (0.5 / aspect + f * points[:, 1] / points[:, 2]) * aspect
    image = np.column_stack([across, down, points[:, 2] - z])
    world = hand - hand.mean(axis=0)
    return image.tolist(), world.tolist()
