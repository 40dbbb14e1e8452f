"""The terminal as a live keyboard: key presses turned into held keys (key-down / key-up events).

A terminal sends a byte sequence when a key is pressed and then, while it is held, the same sequence again
at the keyboard's auto-repeat rate; it never says when a key is released. :class:`HeldKeys` therefore holds
a key from its first press until no repeat has come for a while: long enough to cover the keyboard's
initial repeat delay after the first press, shorter once repeats are flowing. Repeats never produce a
second key-down; the caller supplies the times. :class:`TerminalKeys` reads a terminal in cbreak mode
without blocking and is a session's event source.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import tty
from contextlib import contextmanager

from armcli.devices.base import LiveDevice
from armcli.errors import DeviceError
from armcli.events import KeyDown, KeyUp

#: Byte sequences of the keys armcli uses, as xterm-like terminals send them.
SEQUENCES = {
    "\x1b[A": "up",
    "\x1b[B": "down",
    "\x1b[C": "right",
    "\x1b[D": "left",
    "\x1bOA": "up",
    "\x1bOB": "down",
    "\x1bOC": "right",
    "\x1bOD": "left",
    "\x1b[5~": "page_up",
    "\x1b[6~": "page_down",
}


def _skip_escape(text: str, i: int) -> int:
    """Index after the escape sequence at ``i``: CSI (ESC [ params final), SS3 (ESC O x) or a lone ESC."""
    if text.startswith("\x1b[", i):
        j = i + 2
        while j < len(text) and 0x20 <= ord(text[j]) <= 0x3F:
            j += 1
        return j + 1 if j < len(text) else j
    if text.startswith("\x1bO", i):
        return min(i + 3, len(text))
    return i + 1


def parse(text: str) -> list[str]:
    """Key names in a chunk of terminal input (letters lower-cased; unknown escapes dropped)."""
    keys = []
    i = 0
    while i < len(text):
        if text[i] == "\x1b":
            for seq, name in SEQUENCES.items():
                if text.startswith(seq, i):
                    keys.append(name)
                    i += len(seq)
                    break
            else:
                end = _skip_escape(text, i)  # a sequence armcli does not use: skip all of it
                if end == i + 1:
                    keys.append("escape")  # a lone Esc (a key armcli's key maps cannot use)
                i = end
            continue
        ch = text[i]
        if ch.isprintable():
            keys.append(ch.lower())
        i += 1
    return keys


class HeldKeys:
    """Tracks which keys are held from their presses and repeats.

    Parameters
    ----------
    first_release_s : float
        After a key's first press, it counts as released if no repeat follows within this (covers the
        keyboard's initial repeat delay, typically 0.25-0.6 s).
    repeat_release_s : float
        Once repeats are coming, it counts as released when none has come for this long (typical repeat
        intervals are 0.03-0.05 s).
    """

    def __init__(self, first_release_s: float = 0.6, repeat_release_s: float = 0.12) -> None:
        self.first = first_release_s
        self.repeat = repeat_release_s
        self.held: dict[str, tuple[float, bool]] = {}  # key -> (last press time, repeats seen)

    def press(self, key: str, t: float) -> list:
        """A press (or auto-repeat) of ``key`` at ``t``; returns the events it causes."""
        if key in self.held:
            self.held[key] = (t, True)
            return []
        self.held[key] = (t, False)
        return [KeyDown(t, key)]

    def expire(self, t: float) -> list:
        """Key-ups for the keys whose repeats have stopped by ``t``."""
        events = []
        for key in sorted(self.held):
            last, repeating = self.held[key]
            if t - last > (self.repeat if repeating else self.first):
                del self.held[key]
                events.append(KeyUp(t, key))
        return events


class TerminalKeys(LiveDevice):
    """A live event source: the terminal's key presses, stamped with simulation time."""

    def __init__(self, fd: int, held: HeldKeys | None = None) -> None:
        self.fd = fd
        self.held = held or HeldKeys()
        self.quit = False
        self.interrupted = False
        self._escapes = 0  # lone Esc presses in a row, across reads (a person types them apart)

    def events_until(self, t: float, observation=None) -> list:
        events = []
        while select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 1024)
            if not data:
                break
            text = data.decode("utf-8", errors="ignore")
            if "\x03" in text:  # Ctrl-C typed as a key (the terminal sends no signal): stop
                self.quit = self.interrupted = True
            for key in parse(text):
                if key == "escape":
                    self._escapes += 1
                    self.quit = self.quit or self._escapes >= 2  # Esc twice: stop
                    continue
                self._escapes = 0
                events += self.held.press(key, t)
        return events + self.held.expire(t)


@contextmanager
def cbreak(fd: int):
    """The terminal in cbreak mode for the duration, restored afterwards whatever happens."""
    if not os.isatty(fd):
        raise DeviceError("--live needs a terminal (standard input is not one)")
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


def stdin_fd() -> int:
    """Standard input's file descriptor; a DeviceError when there is none (a closed or captured stdin)."""
    try:
        return sys.stdin.fileno()
    except (AttributeError, ValueError, OSError):
        raise DeviceError("--live needs a terminal (standard input is not one)") from None
