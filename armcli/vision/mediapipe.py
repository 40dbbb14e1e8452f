"""Hand landmarks from images and videos with MediaPipe Hands (the optional ``vision`` adapter).

mediapipe 0.10.21 ships its palm-detection and hand-landmark models inside the wheel and runs offline
(newer releases download models at run time). It needs numpy < 2, so it lives in its own environment:
``pip install mediapipe==0.10.21 opencv-python-headless`` there, with armcli on the path. Imports are lazy;
without mediapipe the functions raise a one-line hint. Landmarks come out in image coordinates
(x right, y down, normalised to the image) as :mod:`armcli.vision.gestures` expects.
"""

from __future__ import annotations

from pathlib import Path

from armcli.errors import ArmcliError, FormatError

HINT = (
    "reading hands from images needs mediapipe 0.10.21 (which needs numpy < 2): in a separate "
    "environment, pip install mediapipe==0.10.21 opencv-python-headless"
)
VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".webm"}


def _imports():
    try:
        import cv2
        import mediapipe as mp
    except ImportError:
        raise ArmcliError(HINT) from None
    return cv2, mp


def landmark_frames(path: str | Path, max_hands: int = 1) -> list[tuple[float, list]]:
    """(time s, [hands, each 21 (x, y, z) landmarks]) for an image (time 0) or each frame of a video."""
    path = Path(path)
    if not path.exists():
        raise FormatError(f"{path}: file not found")
    cv2, mp = _imports()
    video = path.suffix.lower() in VIDEO_SUFFIXES
    hands = mp.solutions.hands.Hands(static_image_mode=not video, max_num_hands=max_hands)
    frames = []
    if not video:
        image = cv2.imread(str(path))
        if image is None:
            raise FormatError(f"{path}: not an image OpenCV can read")
        frames.append((0.0, _detect(hands, cv2, image)))
        return frames
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise FormatError(f"{path}: not a video OpenCV can read")
    rate = capture.get(cv2.CAP_PROP_FPS) or 30.0
    index = 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append((index / rate, _detect(hands, cv2, image)))
        index += 1
    capture.release()
    return frames


def _detect(hands, cv2, image) -> list:
    result = hands.process(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
    found = result.multi_hand_landmarks or []
    return [[(p.x, p.y, p.z) for p in hand.landmark] for hand in found]
