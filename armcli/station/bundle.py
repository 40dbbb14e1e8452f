"""The station's bundled browser files, and the one 3D renderer (``scene.js`` on three.js) that both the
station's page and the replay page (:mod:`armcli.analysis.replay_page`) draw with."""

from __future__ import annotations

from pathlib import Path

STATIC = Path(__file__).resolve().parent / "static"
#: The files the station's static route serves (name -> content type); any other path is refused.
BUNDLE = {
    "station.js": "text/javascript",
    "scene.js": "text/javascript",
    "three.module.min.js": "text/javascript",
    "station.css": "text/css",
}


def renderer_sources() -> tuple[str, str]:
    """(three.js's minified module, scene.js): the renderer's source, for a page that carries it inline."""
    return (STATIC / "three.module.min.js").read_text(encoding="utf-8"), (STATIC / "scene.js").read_text(
        encoding="utf-8"
    )
