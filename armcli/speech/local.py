"""Where armcli finds what ``make speech-voices`` makes beside the checkout (pip cannot install it): piper's
environment and Kokoro's English style vectors."""

from __future__ import annotations

import os
from pathlib import Path


def made_beside(relative: str, variable: str) -> Path | None:
    """``$variable`` when set, else ``relative`` in the working folder or beside armcli's checkout, where it
    exists; None when there is none."""
    named = os.environ.get(variable)
    if named:
        return Path(named)
    for root in (Path.cwd(), Path(__file__).resolve().parents[2]):
        if (root / relative).exists():
            return root / relative
    return None
