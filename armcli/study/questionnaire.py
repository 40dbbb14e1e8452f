"""The questionnaires in the terminal (``armcli study questionnaire``): NASA-TLX, its optional pairwise
weights, SUS and, once per participant, the demographics study.toml lists. Every answer is checked as it is
typed; ``b`` goes back one question, and a review at the end changes any answer before anything is saved."""

from __future__ import annotations

from collections.abc import Callable

from armcli.analysis.questionnaires import TLX_PAIRS, raw_tlx, sus_adjective, sus_score, tlx_weights
from armcli.errors import ArmcliError
from armcli.formats.questionnaires import DEMOGRAPHIC_ANSWERS, TLX_SUBSCALES, answers_path, read_answers, save_answers
from armcli.study.lock import study_lock

#: How long a short write (questionnaire answers, a session's filing) waits for another command's, s.
LOCK_WAIT_S = 30.0

TLX_QUESTIONS = {
    "mental": "Mental demand: how mentally demanding was the task?",
    "physical": "Physical demand: how physically demanding was the task?",
    "temporal": "Temporal demand: how hurried or rushed was the pace of the task?",
    "performance": "Performance: how successful were you in doing what you were asked? (0 perfect, 100 failure)",
    "effort": "Effort: how hard did you have to work to reach your level of performance?",
    "frustration": "Frustration: how insecure, discouraged, irritated, stressed and annoyed were you?",
}
#: The ten SUS statements (Brooke 1996), "the system" being the interface just used.
SUS_ITEMS = (
    "I think that I would like to use this system frequently.",
    "I found the system unnecessarily complex.",
    "I thought the system was easy to use.",
    "I think that I would need the support of a technical person to be able to use this system.",
    "I found the various functions in this system were well integrated.",
    "I thought there was too much inconsistency in this system.",
    "I would imagine that most people would learn to use this system very quickly.",
    "I found the system very cumbersome to use.",
    "I felt very confident using the system.",
    "I needed to learn a lot of things before I could get going with this system.",
)
BACK = "b"


class Question:
    """One question: its key, text, and how an answer is checked (returns the value, or raises ValueError)."""

    def __init__(self, key: tuple, text: str, check: Callable[[str], object]) -> None:
        self.key, self.text, self.check = key, text, check


def _whole(low: int, high: int, step: int = 1) -> Callable[[str], int]:
    def check(text: str) -> int:
        value = int(text)
        if not low <= value <= high or value % step:
            raise ValueError(f"{low} to {high}" + (f" in steps of {step}" if step > 1 else ""))
        return value

    return check


def _choice(options: tuple[str, ...] | None) -> Callable[[str], str]:
    def check(text: str) -> str:
        if options is None:
            if not text or not text.isprintable() or len(text) > 100:
                raise ValueError("one line of text")
            return text
        if text not in options:
            raise ValueError("one of " + ", ".join(options))
        return text

    return check


def questions(weighted: bool, demographics: list[str]) -> list[Question]:
    """The questions in the order asked."""
    out = [
        Question(("tlx", s), f"TLX {TLX_QUESTIONS[s]} (0-100, steps of 5)", _whole(0, 100, 5)) for s in TLX_SUBSCALES
    ]
    if weighted:
        for a, b in TLX_PAIRS:
            out.append(
                Question(("pair", a, b), f"Which added more to your workload: 1 {a} or 2 {b}?", _choice(("1", "2")))
            )
    out += [
        Question(("sus", n), f"SUS {n}. {text} (1 strongly disagree - 5 strongly agree)", _whole(1, 5))
        for n, text in enumerate(SUS_ITEMS, start=1)
    ]
    for q in demographics:
        options = DEMOGRAPHIC_ANSWERS[q]
        hint = f" ({', '.join(options)})" if options else ""
        out.append(Question(("demo", q), f"{q.replace('_', ' ').capitalize()}?{hint}", _choice(options)))
    return out


def ask_all(items: list[Question], prompt: Callable[[str], str], say: Callable[[str], None]) -> dict:
    """Ask every question (b: back one), then review: a question's number changes its answer, Enter saves."""
    answers: dict = {}
    i = 0
    while i < len(items):
        reply = prompt(f"[{i + 1}/{len(items)}] {items[i].text}").strip()
        if reply == BACK:
            i = max(i - 1, 0)
            continue
        try:
            answers[items[i].key] = items[i].check(reply)
            i += 1
        except ValueError as exc:
            say(f"  please answer {exc}")
    while True:
        say("Review: " + "; ".join(f"{n}: {answers[q.key]}" for n, q in enumerate(items, start=1)))
        reply = prompt("Number of an answer to change, or Enter to save").strip()
        if not reply:
            return answers
        if reply.isdigit() and 1 <= int(reply) <= len(items):
            question = items[int(reply) - 1]
            while True:
                try:
                    answers[question.key] = question.check(prompt(question.text).strip())
                    break
                except ValueError as exc:
                    say(f"  please answer {exc}")


def asked(study, participant: str, settings: dict) -> list[Question]:
    """The questions a study asks after an interface (``settings``: its [questionnaires]), the demographics
    only if the participant has not answered them yet."""
    answered = {r["participant"] for r in read_answers(answers_path(study, "demographics"), "demographics")}
    demographics = [] if participant in answered else list(settings["demographics"])
    items = questions(settings["tlx_weighted"], demographics)
    if not settings["tlx"]:
        items = [q for q in items if q.key[0] not in ("tlx", "pair")]
    if not settings["sus"]:
        items = [q for q in items if q.key[0] != "sus"]
    return items


def run_questionnaire(study, participant: str, interface: str, settings: dict, prompt, say) -> str:
    """Ask the study's questionnaires about ``interface`` (and the demographics if not yet given) in the
    terminal, save them, and return a one-line summary."""
    answers = ask_all(asked(study, participant, settings), prompt, say)
    return save_all(study, participant, interface, answers)


def save_all(study, participant: str, interface: str, answers: dict) -> str:
    """Store checked answers (question key -> value) as today's questionnaire files, holding the study's
    lock; a one-line summary."""
    with study_lock(study, f"study questionnaire {participant}", wait_s=LOCK_WAIT_S):
        return _save_all(study, participant, interface, answers)


def _save_all(study, participant: str, interface: str, answers: dict) -> str:
    whose = {"participant": participant, "interface": interface}
    ratings = {k[1]: v for k, v in answers.items() if k[0] == "tlx"}
    items_sus = [answers[("sus", n)] for n in range(1, 11)] if ("sus", 1) in answers else []
    parts = []
    if ratings:
        save_answers(study, "tlx", [{**whose, "subscale": s, "rating": r} for s, r in ratings.items()])
        parts.append(f"raw TLX {raw_tlx(ratings):.1f}")
    pairs = {(k[1], k[2]): (k[1] if v == "1" else k[2]) for k, v in answers.items() if k[0] == "pair"}
    if pairs:
        weights = tlx_weights(pairs)
        save_answers(study, "tlx_weights", [{**whose, "subscale": s, "weight": w} for s, w in weights.items()])
    if items_sus:
        save_answers(study, "sus", [{**whose, "item": n, "rating": r} for n, r in enumerate(items_sus, start=1)])
        score = sus_score(items_sus)
        parts.append(f"SUS {score:.1f} ({sus_adjective(score)})")
    demo = {k[1]: v for k, v in answers.items() if k[0] == "demo"}
    if demo:
        save_answers(
            study, "demographics", [{"participant": participant, "question": q, "answer": a} for q, a in demo.items()]
        )
    return f"{participant}, {interface}: " + (", ".join(parts) or "nothing asked") + "; saved"


def check_answers(items: list[Question], given: dict) -> tuple[dict, dict]:
    """Answers given as text (question key -> text), each checked: (the values, the problems by key)."""
    values, problems = {}, {}
    for question in items:
        try:
            values[question.key] = question.check(str(given.get(question.key, "")).strip())
        except ValueError as exc:
            problems[question.key] = f"please answer {exc}"
    return values, problems


def import_answers(study, source, kind: str) -> tuple[int, int]:
    """Add answers from paper forms (a CSV in the study's own format for ``kind``): each participant's (and
    interface's) answers replace any already stored. Returns (answers, forms) imported."""
    from pathlib import Path

    from armcli.formats.questionnaires import KINDS
    from armcli.study import load_study

    if kind not in KINDS:
        raise ArmcliError(f"--kind must be one of {', '.join(KINDS)}, got {kind!r}")
    spec = load_study(study)
    source = Path(source)
    if not source.exists():
        raise ArmcliError(f"{source}: no such file")
    rows = read_answers(source, kind)
    strangers = sorted({r["participant"] for r in rows} - set(spec.participants))
    if strangers:
        raise ArmcliError(f"{source}: {strangers[0]!r} is not a participant of {study}")
    unknown = sorted({r["interface"] for r in rows if "interface" in r} - set(spec.interfaces))
    if unknown:  # it would reach the report's tables as an interface of its own
        raise ArmcliError(
            f"{source}: {unknown[0][:80]!r} is not an interface of {study} ({', '.join(spec.interfaces)})"
        )
    owner = KINDS[kind][2]
    forms = {tuple(row[c] for c in owner) for row in rows}
    if kind == "tlx_weights":
        _check_weights(source, rows)
    # One write for every form (each one's answers replace its owner's): all of the file or none of it, in
    # the time of one rewrite (a rewrite and fsync per form took 73 s for 600 forms).
    with study_lock(study, "study import-questionnaires", wait_s=LOCK_WAIT_S):
        save_answers(study, kind, rows)
    return len(rows), len(forms)


def _check_weights(source, rows: list[dict]) -> None:
    """Each form's TLX weights: the six subscales, 15 choices in all (the pairwise comparisons)."""
    forms: dict[tuple, dict] = {}
    for row in rows:
        forms.setdefault((row["participant"], row["interface"]), {})[row["subscale"]] = row["weight"]
    for (participant, interface), weights in forms.items():
        if set(weights) != set(TLX_SUBSCALES) or sum(weights.values()) != len(TLX_PAIRS):
            raise ArmcliError(
                f"{source}: {participant}, {interface}: TLX weights must give each of the six subscales a count, "
                f"{len(TLX_PAIRS)} in all; got {sum(weights.values())} over {len(weights)} subscale(s)"
            )


def study_questionnaires(study):
    """The questionnaire scores of a study's participants and their TLX subscale answers (None, None when
    nobody answered any)."""
    import pandas as pd

    from armcli.analysis.questionnaires import questionnaire_scores

    rows = {kind: read_answers(answers_path(study, kind), kind) for kind in ("tlx", "tlx_weights", "sus")}
    if not any(rows.values()):
        return None, None
    ratings = pd.DataFrame(rows["tlx"], columns=["participant", "interface", "subscale", "rating"])
    return questionnaire_scores(rows["tlx"], rows["tlx_weights"], rows["sus"]), ratings
