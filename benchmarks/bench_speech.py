"""Speech benchmark: the grip-command recogniser on the synthetic corpus (armcli.speech_corpus).

The keyword threshold is chosen on the tuning half (lowest false-command rate, then most commands); the
targets are judged on the held-out half (other voices, and other words the tuning half never says):
>= 90% of commands recognised, <= 2% false commands on other words, none on noise, the command known within
0.5 s of the end of speech. Audio is streamed in 20 ms chunks, as a microphone delivers it.

Run with ``make bench`` (needs espeak-ng and flite: ``apt install espeak-ng flite``).
"""

from __future__ import annotations

import sys
import time

import numpy as np
from checks import print_checks

from armcli.speech import Recognizer, SpeechSettings
from armcli.speech_corpus import clip_audio, corpus_clips, engines_available

THRESHOLDS = (1e-5, 1e-10, 1e-15, 1e-20)


def score(recognizer, clips, audio):
    """Per (engine, kind): [right, total]; latencies of recognised commands; decode seconds."""
    table, latencies, wall = {}, [], 0.0
    for clip in clips:
        start = time.perf_counter()
        heard = recognizer.recognize(audio[clip.name])
        wall += time.perf_counter() - start
        commands = [h for h in heard if h.command]
        if clip.kind == "command":
            right = len(commands) == 1 and commands[0].command == clip.label
            if right:
                latencies.append(commands[0].latency_s)
        else:
            right = not commands
        for key in ((clip.engine, clip.kind), ("all", clip.kind)):
            cell = table.setdefault(key, [0, 0])
            cell[0] += right
            cell[1] += 1
    return table, latencies, wall


def rates(table, engine="all"):
    command = table.get((engine, "command"), [0, 1])
    other = table.get((engine, "other"), [0, 1])
    noise = table.get((engine, "noise"), [0, 0])
    return (command[0] / command[1], 1 - other[0] / other[1], noise[1] - noise[0], command, other, noise)


def main() -> int:
    engines = engines_available()
    if not engines:
        print("espeak-ng and flite are not installed (apt install espeak-ng flite): no speech benchmark")
        return 0
    clips = corpus_clips(engines)
    start = time.perf_counter()
    audio = {clip.name: clip_audio(clip) for clip in clips}
    seconds = sum(len(a) for a in audio.values()) / 16000
    print(f"speech corpus: {len(clips)} clips, {seconds:.0f} s of audio from {', '.join(engines)}, "
          f"made in {time.perf_counter() - start:.1f} s")
    tune = [c for c in clips if c.half == "tune"]
    held = [c for c in clips if c.half == "held"]

    print("\ntuning half: keyword threshold vs. commands recognised / false commands on other words / on noise")
    choices = []
    for threshold in THRESHOLDS:
        table, _, _ = score(Recognizer(SpeechSettings(keyword_threshold=threshold)), tune, audio)
        hit, false, noise, *_ = rates(table)
        print(f"  {threshold:>7g}  {hit:6.1%}  {false:6.1%}  {noise}")
        choices.append((false + (noise > 0), -hit, threshold))
    chosen = min(choices)[2]

    recognizer = Recognizer(SpeechSettings(keyword_threshold=chosen))
    table, latencies, wall = score(recognizer, held, audio)
    print(f"\nheld-out half, keyword threshold {chosen:g} (chosen on the tuning half)")
    print(f"{'engine':8} {'commands':>14} {'false on others':>16} {'false on noise':>15}")
    for engine in engines + ("all",):
        hit, false, noise, command, other, noises = rates(table, engine)
        print(f"{engine:8} {command[0]:>5}/{command[1]:<3} {hit:5.1%} {other[1] - other[0]:>5}/{other[1]:<3} "
              f"{false:5.1%} {noise:>7}/{noises[1]}")
    held_seconds = sum(len(audio[c.name]) for c in held) / 16000
    p95 = float(np.percentile(latencies, 95)) if latencies else float("nan")
    print(f"latency, end of speech to command: median {np.median(latencies) if latencies else float('nan'):.2f} s, "
          f"p95 {p95:.2f} s, max {max(latencies, default=float('nan')):.2f} s")
    print(f"decoding: {held_seconds / wall:.0f}x real time on one core")
    hit, false, noise, *_ = rates(table)
    print_checks([
        (f"held-out commands recognised {hit:.1%} >= 90%", hit >= 0.90),
        (f"held-out false commands on other words {false:.1%} <= 2%", false <= 0.02),
        (f"held-out false commands on noise {noise} == 0", noise == 0),
        (f"command known within {max(latencies, default=float('nan')):.2f} s of the end of speech <= 0.5 s",
         bool(latencies) and max(latencies) <= 0.5),
    ])
    return 0


if __name__ == "__main__":
    sys.exit(main())
