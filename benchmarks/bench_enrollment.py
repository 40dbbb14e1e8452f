"""Enrollment benchmark: the grip-command verifier adapted to each speaker (armcli.speech.enrollment) against
the shipped one, on the speech corpus's held-out half.

Each held-out voice says the enrollment screen's nine prompts (``ENROLLMENT_PROMPTS``: "pick", "drop" and
"stop", "kick", "top", three each), made as the corpus makes its clips (rate, pitch, vocal-tract warp and
noise drawn at random) from seeds of their own; the verifier adapted to those nine then judges that voice's
held-out clips (commands, other words, noise). Printed: per voice group, the commands recognised and the
false commands at the default threshold, shipped and adapted, and the commands each recognises at the most
thresholds allow with no more false commands than the shipped verifier's at its default (a matched
operating point). The target is what enrollment is for: the adapted verifier hears at least as many
held-out commands at the default threshold. Embedding the clips takes about 6 minutes on 2 cores.

Run with ``make bench`` (it installs the voices, as for ``bench_speech``).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time

from armcli.study.processes import PROCESS_ENVIRONMENT

for _name, _value in PROCESS_ENVIRONMENT.items():  # numpy's BLAS on one thread, as in every armcli process
    os.environ.setdefault(_name, _value)

import numpy as np  # noqa: E402
from checks import print_checks  # noqa: E402

from armcli.errors import VerifierError  # noqa: E402
from armcli.speech.corpus import Clip, clip_audio, corpus_clips, engines_available, spoken_clip  # noqa: E402
from armcli.speech.enrollment import ENROLLMENT_PROMPTS, adapt_weights, label_of  # noqa: E402
from armcli.speech.recognizer import SpeechSettings, cut_utterances, likelier_command  # noqa: E402
from armcli.speech.verifier import Embedder, judge_window, read_weights, utterance_embeddings  # noqa: E402

_EMBEDDER = None


def embedded(clip: Clip) -> tuple[Clip, list]:
    """A clip and the embedding windows of the utterances the endpointer cuts from it."""
    global _EMBEDDER
    if _EMBEDDER is None:
        _EMBEDDER = Embedder()
    utterances = cut_utterances(clip_audio(clip), SpeechSettings(), 0.02)
    return clip, [utterance_embeddings(u.samples, _EMBEDDER) for u in utterances]


def enrollment_clips(engine: str, voice: str, rng: np.random.Generator) -> list[Clip]:
    """One voice's nine enrollment prompts, drawn as the corpus draws its clips."""
    return [
        spoken_clip(f"enrol-{engine}-{voice}-{index}-{text}", "held", text, label_of(text), engine, voice, rng)
        for index, text in enumerate(ENROLLMENT_PROMPTS)
    ]


def group(clip: Clip) -> str:
    if clip.engine == "kokoro":
        return "kokoro-ja" if clip.voice.startswith("j") else "kokoro-en"
    return clip.engine


def judged(rows, weights_of) -> list:
    """Each clip with its utterances' (likelier command, its probability, P(other)) under the weights
    ``weights_of(clip)`` gives: judged once, whatever thresholds are then applied."""
    return [(clip, [likelier_command(judge_window(weights_of(clip), w)) for w in windows]) for clip, windows in rows]


def verdicts(rows, threshold: float) -> dict:
    """Per voice group of :func:`judged` rows: [commands, recognised, other words, false commands, noises,
    false on noise] at ``threshold``."""
    settings = SpeechSettings(min_confidence=threshold)
    table: dict = {}
    for clip, utterances in rows:
        said = {candidate for candidate, confidence, other in utterances if settings.accepts(confidence, other)}
        for key in (group(clip), "all"):
            cell = table.setdefault(key, [0] * 6)
            if clip.kind == "command":
                cell[0] += 1
                cell[1] += said == {clip.label}
            elif clip.kind == "other":
                cell[2] += 1
                cell[3] += bool(said)
            else:
                cell[4] += 1
                cell[5] += bool(said)
    return table


def matched(rows, most_false: int) -> tuple[int, int, float]:
    """(commands, false commands, threshold): the most commands any threshold gives :func:`judged` rows
    with at most ``most_false`` false ones."""
    best = (0, 0, 1.0)
    for threshold in np.linspace(0.5, 0.999, 200):
        cell = verdicts(rows, float(threshold))["all"]
        if cell[3] <= most_false and cell[1] > best[0]:
            best = (cell[1], cell[3], float(threshold))
    return best


def main() -> int:
    engines = engines_available()
    if not engines:
        print("no synthesiser is installed (make bench installs espeak-ng, flite, Kokoro and piper)")
        return 1
    try:
        shipped = read_weights()
        Embedder()
    except VerifierError as why:
        print(why)
        return 1
    held = [c for c in corpus_clips(engines) if c.half == "held"]
    voices = sorted({(c.engine, c.voice) for c in held})
    enrol = [c for k, (e, v) in enumerate(voices) for c in enrollment_clips(e, v, np.random.default_rng([77, k]))]
    started = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        done = pool.map(embedded, held + enrol, chunksize=8)
    print(f"{len(done)} clips embedded in {time.perf_counter() - started:.0f} s ({', '.join(engines)})")
    tests = [(c, w) for c, w in done if not c.name.startswith("enrol-")]
    examples: dict = {}
    for clip, windows in done:
        if clip.name.startswith("enrol-") and windows:
            examples.setdefault((clip.engine, clip.voice), []).append((windows[0], clip.label))
    adapted = {voice: adapt_weights(shipped, ex) for voice, ex in examples.items()}

    def adapted_of(clip):
        return adapted.get((clip.engine, clip.voice), shipped)

    default = SpeechSettings().min_confidence
    shipped_rows, adapted_rows = judged(tests, lambda c: shipped), judged(tests, adapted_of)
    base, mine = verdicts(shipped_rows, default), verdicts(adapted_rows, default)
    print(f"\nheld-out voices at the default threshold {default}: shipped | adapted to each voice's 9 prompts")
    print(f"{'voices':10} {'commands':>17} {'false on others':>22} {'on noise':>12}")
    for name in sorted(k for k in base if k != "all") + ["all"]:
        b, m = base[name], mine[name]
        commands = f"{b[1]:>4}/{b[0]:<3} | {m[1]:>3}/{m[0]:<3}"
        print(f"{name:10} {commands} {b[3]:>7}/{b[2]:<4} | {m[3]:>3}/{m[2]:<4} {b[5]:>4} | {m[5]}")
    most_false = base["all"][3]
    ship_m, adapt_m = matched(shipped_rows, most_false), matched(adapted_rows, most_false)
    print(f"\nat most {most_false} false commands (the shipped verifier's at {default}), the best threshold of each:")
    print(f"  shipped {ship_m[0]}/{base['all'][0]} commands with {ship_m[1]} false (threshold {ship_m[2]:.3f})")
    print(f"  adapted {adapt_m[0]}/{base['all'][0]} commands with {adapt_m[1]} false (threshold {adapt_m[2]:.3f})")
    checks = [
        (
            f"adapted to each held-out voice, the verifier recognises at least as many of its commands at the "
            f"default threshold ({mine['all'][1]} against {base['all'][1]} of {base['all'][0]})",
            mine["all"][1] >= base["all"][1],
        )
    ]
    return print_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
