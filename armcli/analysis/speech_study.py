"""The recogniser measured on a study's own participants: each session whose station ran the speech
enrollment (``study record --browser --mic --enroll``) filed the enrollment screen's audio and the prompts
the participant confirmed on screen; these are speech with known words, from real speakers. Each confirmed
utterance is found again in the audio by the recogniser's endpointer and judged by the shipped verifier and
by the verifier adapted to the speaker's other confirmed utterances (one left out at a time, so no
utterance is judged by a verifier that learnt it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from armcli.errors import ArmcliError, FormatError

#: Two utterances the endpointer cut are the same when their starts are this close, s.
SAME_START_S = 1e-6


@dataclass
class SpeakerScore:
    """One session's enrollment judged: commands recognised and other words taken for commands."""

    participant: str
    session: str
    commands: int = 0
    other_words: int = 0
    shipped_right: int = 0
    shipped_false: int = 0
    adapted_right: int = 0
    adapted_false: int = 0
    not_found: int = 0

    def to_mapping(self) -> dict:
        return dict(self.__dict__)


def enrollment_sessions(folder: Path) -> list[tuple[str, Path, dict]]:
    """(participant, session folder, the segment's ``speech_enrollment``) of every session of the study at
    ``folder`` that filed one, in the order of their folders."""
    from armcli.formats.session_meta import read_session_meta
    from armcli.study import load_study

    load_study(folder)  # a folder that is not a study says why
    found = []
    for meta_path in sorted((folder / "sessions").glob("*/*/session.json")):
        meta = read_session_meta(meta_path.parent)
        for segment in meta.segments:
            if segment.speech_enrollment:
                found.append((meta.participant, meta_path.parent, segment.speech_enrollment))
    return found


def _judged(weights, embeddings, settings) -> str:
    """The command a verifier's weights accept in an utterance's embeddings, or ``""``."""
    from armcli.speech.recognizer import likelier_command
    from armcli.speech.verifier import judge_window

    candidate, confidence, other = likelier_command(judge_window(weights, embeddings))
    return candidate if settings.accepts(confidence, other) else ""


def score_enrollment(participant: str, session: Path, enrollment: dict, verifier, settings) -> SpeakerScore:
    """One session's enrollment: each confirmed prompt's utterance judged by the shipped and the adapted
    verifier (the latter adapted to the other prompts)."""
    from armcli.speech.audio import read_wav
    from armcli.speech.enrollment import ADAPTATION_STRENGTH, adapt_weights, label_of
    from armcli.speech.recognizer import cut_utterances

    path = session / str(enrollment.get("audio", ""))
    if not path.is_file():
        raise FormatError(f"{path}: the enrollment audio named in {session / 'session.json'} is missing")
    prompts = enrollment.get("prompts") or []
    if not isinstance(prompts, list) or not all(
        isinstance(p, dict) and isinstance(p.get("say"), str) and isinstance(p.get("start_s"), (int, float))
        for p in prompts
    ):
        raise FormatError(f"{session / 'session.json'}: speech_enrollment prompts must each have 'say' and 'start_s'")
    utterances = cut_utterances(read_wav(path), settings, 1024 / 16000)
    score = SpeakerScore(participant, session.name)
    examples = []
    for prompt in prompts:
        match = [u for u in utterances if abs(u.start_s - float(prompt["start_s"])) <= SAME_START_S]
        if not match:
            score.not_found += 1
            continue
        examples.append((verifier.embeddings(match[0].samples), label_of(prompt["say"])))
    strength = enrollment.get("strength", ADAPTATION_STRENGTH)
    if isinstance(strength, bool) or not isinstance(strength, (int, float)) or not 0 < strength < 1e6:
        raise FormatError(f"{session / 'session.json'}: speech_enrollment strength must be a number > 0")
    for index, (embeddings, label) in enumerate(examples):
        adapted = adapt_weights(verifier.weights, examples[:index] + examples[index + 1 :], float(strength))
        shipped_said = _judged(verifier.weights, embeddings, settings)
        adapted_said = _judged(adapted, embeddings, settings)
        if label:
            score.commands += 1
            score.shipped_right += shipped_said == label
            score.adapted_right += adapted_said == label
        else:
            score.other_words += 1
            score.shipped_false += bool(shipped_said)
            score.adapted_false += bool(adapted_said)
    return score


def speech_of_study(folder: Path, min_confidence: float | None = None) -> list[SpeakerScore]:
    """Every enrollment of the study judged (:func:`score_enrollment`); an ArmcliError naming the folder
    when none was filed."""
    from armcli.speech.recognizer import SpeechSettings
    from armcli.speech.verifier import CommandVerifier

    sessions = enrollment_sessions(folder)
    if not sessions:
        raise ArmcliError(
            f"{folder}: no session has a speech enrollment (study record --browser --mic --enroll files one)"
        )
    settings = SpeechSettings() if min_confidence is None else SpeechSettings(min_confidence=min_confidence)
    verifier = CommandVerifier()
    return [score_enrollment(p, s, e, verifier, settings) for p, s, e in sessions]


def _row(name: str, session: str, s: SpeakerScore) -> str:
    commands = f"{s.shipped_right:>10}/{s.commands:<7} {s.adapted_right:>3}/{s.commands:<4}"
    others = f"{s.shipped_false:>14}/{s.other_words:<7} {s.adapted_false:>3}/{s.other_words:<4}"
    missing = f"  ({s.not_found} prompt(s) not found in the audio)" if s.not_found else ""
    return f"{name:12} {session:16} {commands} {others}{missing}"


def speech_lines(scores: list[SpeakerScore]) -> list[str]:
    """The table ``armcli speech STUDY`` prints: per session and in all, shipped against adapted."""
    header = f"{'participant':12} {'session':16} {'commands: shipped':>18} {'adapted':>8}"
    lines = [header + f" {'others false: shipped':>22} {'adapted':>8}"]
    total = SpeakerScore("all", "")
    for s in scores:
        lines.append(_row(s.participant, s.session, s))
        for name in ("commands", "other_words", "shipped_right", "shipped_false", "adapted_right", "adapted_false"):
            setattr(total, name, getattr(total, name) + getattr(s, name))
        total.not_found += s.not_found
    lines.append(_row("all", "", total))
    lines.append("(each enrollment's confirmed prompts; adapted: the verifier adapted to the speaker's other prompts)")
    return lines
