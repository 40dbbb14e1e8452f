"""The station's bundled browser files, and the one 3D renderer (``scene.js`` on three.js) that both the
station's page and the replay page (:mod:`armcli.analysis.replay_page`) draw with."""

from __future__ import annotations

from pathlib import Path

STATIC = Path(__file__).resolve().parent / "static"
#: The files the station's static route serves (name -> content type); any other path is refused.
BUNDLE = {
    "station.js": "text/javascript",
    "scene.js": "text/javascript",
    "webcam.js": "text/javascript",
    "three.module.min.js": "text/javascript",
    "station.css": "text/css",
}


def renderer_sources() -> tuple[str, str]:
    """(three.js's minified module, scene.js): the renderer's source, for a page that carries it inline."""
    return (STATIC / "three.module.min.js").read_text(encoding="utf-8"), (STATIC / "scene.js").read_text(
        encoding="utf-8"
    )


#: MediaPipe Hands for the webcam (the npm package ``@mediapipe/hands``, Apache-2.0, about 20 MB unpacked):
#: an optional download, kept outside git like the speech voices. ``make station-hands`` unpacks it into
#: ``.station-hands/`` (or ``$ARMCLI_STATION_HANDS`` names a folder of it). The files the page may load,
#: each with its SHA-256, checked when a station that uses them starts.
HANDS_VERSION = "0.4.1675469240"
HANDS_VARIABLE = "ARMCLI_STATION_HANDS"
HANDS_FILES = {
    "hands.js": "a68b21c9553d614384f7f459622e46e02e3c9cfdf7392915a2fa1d615e338473",
    "hands.binarypb": "ab76c4215fca99cc2db1b5885cb8398d210e59ebe685245f72e692b4b58421e4",
    "hands_solution_packed_assets.data": "bdce7b66bfc5b39ba86a47775c98e0b186fe73f8308c2279f852af4c89ffdf42",
    "hands_solution_packed_assets_loader.js": "d05c073a62a0c8d2d21c18bc8f158424ece0078ea00a636e9527083b10ca1e17",
    "hands_solution_simd_wasm_bin.js": "7720172e0775636e64955fb1091958c8294e01aa100c3272b59b2a543c028cb5",
    "hands_solution_simd_wasm_bin.wasm": "78ef7eb86ebc6424ac06b13f89b9a1fc01ff35e07520e37de98887cf88c06653",
    "hands_solution_wasm_bin.js": "2e1faa9965a87f496316e85731c41bde1d9b07dd448f6cd30f5c2262bcd35e29",
    "hands_solution_wasm_bin.wasm": "4e70eaf8063e0e9ac10e682d9d6b55c08d0788f0a8d49925e2e484636526e157",
    "hand_landmark_full.tflite": "8c026882c9ec059ce0f8e75266bee5a9a23c341a40e0000df755374d3d1b9b68",
    "hand_landmark_lite.tflite": "d7fde8ac11f8ce03f8663775bfc323f4fc9f2a38062b4f4efa142874ef5b2a48",
}
HANDS_HINT = (
    "the station's webcam hands need MediaPipe Hands (about 13 MB, kept outside git): make station-hands, "
    f"or set {HANDS_VARIABLE} to a folder of @mediapipe/hands@{HANDS_VERSION}"
)


def hands_content_type(name: str) -> str:
    """The content type a MediaPipe Hands file is served with."""
    if name.endswith(".js"):
        return "text/javascript"
    return "application/wasm" if name.endswith(".wasm") else "application/octet-stream"


def hands_folder() -> Path:
    """The folder of MediaPipe Hands' files, each checked against :data:`HANDS_FILES` (a DeviceError with the
    hint to fetch them when one is missing or not the pinned file)."""
    import hashlib

    from armcli.errors import DeviceError
    from armcli.speech.local import made_beside

    folder = made_beside(".station-hands", HANDS_VARIABLE)
    if folder is None:
        raise DeviceError(HANDS_HINT)
    for name, digest in HANDS_FILES.items():
        try:
            data = (folder / name).read_bytes()
        except OSError:
            raise DeviceError(f"{folder / name}: missing; {HANDS_HINT}") from None
        if hashlib.sha256(data).hexdigest() != digest:
            raise DeviceError(f"{folder / name}: not the file of @mediapipe/hands@{HANDS_VERSION}; {HANDS_HINT}")
    return folder
