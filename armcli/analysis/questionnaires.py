"""Scoring the questionnaires asked after each interface: NASA-TLX (raw and weighted) and the System
Usability Scale, with the SUS adjective of Bangor, Kortum & Miller (2009). Pure: answers in, scores out;
invalid answers raise ValueError naming the item."""

from __future__ import annotations

from itertools import combinations

import pandas as pd

from armcli.formats.questionnaires import TLX_SUBSCALES

#: The 15 pairs of the weighted TLX's comparisons.
TLX_PAIRS = tuple(combinations(TLX_SUBSCALES, 2))
#: The mean SUS score of each adjective of the 7-point rating added to the SUS (Bangor, Kortum & Miller 2009,
#: 964 participants), worst to best.
SUS_ADJECTIVES = (
    ("worst imaginable", 12.5),
    ("awful", 20.3),
    ("poor", 35.7),
    ("OK", 50.9),
    ("good", 71.4),
    ("excellent", 85.5),
    ("best imaginable", 90.9),
)


def check_tlx_ratings(ratings: dict[str, int]) -> None:
    """Each subscale rated once, 0-100 in steps of 5 (the form's 21 marks)."""
    if set(ratings) != set(TLX_SUBSCALES):
        missing = sorted(set(TLX_SUBSCALES) - set(ratings)) or sorted(set(ratings) - set(TLX_SUBSCALES))
        raise ValueError(f"TLX ratings must be the six subscales {', '.join(TLX_SUBSCALES)}; check {missing[0]!r}")
    for name, value in ratings.items():
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 100 or value % 5:
            raise ValueError(f"TLX {name}: a rating is 0 to 100 in steps of 5, got {value!r}")


def raw_tlx(ratings: dict[str, int]) -> float:
    """Raw TLX: the mean of the six subscale ratings, 0-100."""
    check_tlx_ratings(ratings)
    return sum(ratings.values()) / len(TLX_SUBSCALES)


def tlx_weights(choices: dict[tuple[str, str], str]) -> dict[str, int]:
    """The weighted TLX's weights: for each of the 15 pairs, the subscale chosen as the more important
    source of workload; a subscale's weight is how often it was chosen (0-5, 15 in all)."""
    if set(choices) != set(TLX_PAIRS):
        raise ValueError("the weighted TLX needs a choice for each of its 15 pairs")
    weights = dict.fromkeys(TLX_SUBSCALES, 0)
    for pair, chosen in choices.items():
        if chosen not in pair:
            raise ValueError(f"TLX pair {pair[0]} / {pair[1]}: the choice must be one of the two, got {chosen!r}")
        weights[chosen] += 1
    return weights


def weighted_tlx(ratings: dict[str, int], weights: dict[str, int]) -> float:
    """Weighted TLX: the ratings weighted by the pairwise choices, sum(w x r) / 15, 0-100."""
    check_tlx_ratings(ratings)
    if sorted(weights) != sorted(TLX_SUBSCALES) or sum(weights.values()) != len(TLX_PAIRS):
        raise ValueError("TLX weights must give each subscale a count, 15 in all")
    return sum(weights[k] * ratings[k] for k in TLX_SUBSCALES) / len(TLX_PAIRS)


def sus_score(items: list[int]) -> float:
    """The System Usability Scale score (Brooke 1996), 0-100: ten items rated 1-5; the odd (positive)
    items give rating - 1, the even (negative) ones 5 - rating, and the sum is multiplied by 2.5.

    Examples
    --------
    >>> sus_score([4, 2, 4, 2, 4, 2, 4, 2, 4, 2])
    75.0
    """
    if len(items) != 10:
        raise ValueError(f"SUS has 10 items, got {len(items)}")
    for number, value in enumerate(items, start=1):
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 5:
            raise ValueError(f"SUS item {number}: a rating is 1 to 5, got {value!r}")
    contributions = [(v - 1) if n % 2 else (5 - v) for n, v in enumerate(items, start=1)]
    return 2.5 * sum(contributions)


def sus_adjective(score: float) -> str:
    """The adjective whose mean SUS score in Bangor, Kortum & Miller (2009) is nearest the score."""
    if not 0 <= score <= 100:
        raise ValueError(f"a SUS score is 0 to 100, got {score!r}")
    return min(SUS_ADJECTIVES, key=lambda pair: abs(pair[1] - score))[0]


def questionnaire_scores(tlx: list[dict], weights: list[dict], sus: list[dict]) -> pd.DataFrame:
    """One row per participant and interface answered: ``tlx_raw``, ``tlx_weighted`` (when the pairwise
    comparisons were made), ``sus`` and its adjective; a questionnaire not (fully) answered is NaN."""
    cells: dict[tuple[str, str], dict] = {}
    for row in tlx:
        cells.setdefault((row["participant"], row["interface"]), {}).setdefault("tlx", {})[row["subscale"]] = row[
            "rating"
        ]
    for row in weights:
        cells.setdefault((row["participant"], row["interface"]), {}).setdefault("w", {})[row["subscale"]] = row[
            "weight"
        ]
    for row in sus:
        cells.setdefault((row["participant"], row["interface"]), {}).setdefault("sus", {})[row["item"]] = row["rating"]
    out = []
    for (participant, interface), answers in sorted(cells.items()):
        ratings, counts, items = answers.get("tlx", {}), answers.get("w"), answers.get("sus", {})
        complete = len(ratings) == len(TLX_SUBSCALES)
        score = sus_score([items[i] for i in range(1, 11)]) if len(items) == 10 else float("nan")
        out.append(
            {
                "participant": participant,
                "interface": interface,
                "tlx_raw": raw_tlx(ratings) if complete else float("nan"),
                "tlx_weighted": weighted_tlx(ratings, counts) if complete and counts else float("nan"),
                "sus": score,
                "sus_adjective": sus_adjective(score) if score == score else "",
            }
        )
    return pd.DataFrame(out, columns=["participant", "interface", "tlx_raw", "tlx_weighted", "sus", "sus_adjective"])


#: The questionnaire scores a report summarises and tests, with how each is described.
MEASURES = {"tlx_raw": "raw NASA-TLX", "tlx_weighted": "weighted NASA-TLX", "sus": "SUS"}


def analyse_questionnaires(
    scores: pd.DataFrame, condition: str = "interface", subscales: pd.DataFrame | None = None
) -> dict:
    """Per interface the median and IQR of each score (and the SUS adjective of the median), and across
    interfaces Friedman's test and Wilcoxon-Holm pairs on the participants who answered for every one
    (the same tests as task time's); with ``subscales`` (participant, interface, subscale, rating), each TLX
    subscale's median and IQR too. Returns ``{"summary": DataFrame, "tests": {measure: {...}}}``."""
    from armcli.analysis import stats

    rows, tests = [], {}
    for measure, label in MEASURES.items():
        present = scores.dropna(subset=[measure])
        if present.empty:
            continue
        for interface, group in present.groupby("interface", sort=True):
            values = group[measure]
            median = float(values.median())
            rows.append(
                {
                    "measure": label,
                    condition: interface,
                    "n": int(len(values)),
                    "median": median,
                    "q1": float(values.quantile(0.25)),
                    "q3": float(values.quantile(0.75)),
                    "adjective": sus_adjective(median) if measure == "sus" else "",
                }
            )
        frame = present.rename(columns={measure: "value"})[["participant", "interface", "value"]]
        wide = frame.pivot(index="participant", columns="interface", values="value").dropna()
        entry: dict = {"participants": int(len(wide))}
        if len(wide) >= 3 and wide.shape[1] >= 2:
            kept = frame[frame["participant"].isin(wide.index)]
            if wide.shape[1] >= 3:
                entry["friedman"] = stats.friedman(kept, dv="value", subject="participant", within="interface")
            entry["wilcoxon"] = stats.wilcoxon_pairwise(kept, dv="value", subject="participant", within="interface")
        tests[measure] = entry
    if subscales is not None and not subscales.empty:  # the TLX's six subscales, each by interface
        for (subscale, interface), group in subscales.groupby(["subscale", "interface"], sort=True):
            values = group["rating"]
            rows.append(
                {
                    "measure": f"TLX {subscale}",
                    condition: interface,
                    "n": int(len(values)),
                    "median": float(values.median()),
                    "q1": float(values.quantile(0.25)),
                    "q3": float(values.quantile(0.75)),
                    "adjective": "",
                }
            )
    columns = ["measure", condition, "n", "median", "q1", "q3", "adjective"]  # the same when no form is complete
    return {"summary": pd.DataFrame(rows, columns=columns), "tests": tests}


def repeated_measures_correlation(frame: pd.DataFrame, x: str, y: str, subject: str = "participant") -> dict:
    """The repeated-measures correlation of ``x`` and ``y`` (Bakdash & Marusich 2017): the common
    within-participant association, each participant's own mean taken out of both, so that no participant
    counts more than once and between-participant differences do not masquerade as it. Returns ``{"r",
    "df", "p", "n", "participants"}`` (df = observations - participants - 1)."""
    import math

    from armcli.analysis.stats import t_two_sided_p

    data = frame.dropna(subset=[x, y])
    data = data[data.groupby(subject)[x].transform("size") >= 2]
    centred_x = data[x] - data.groupby(subject)[x].transform("mean")
    centred_y = data[y] - data.groupby(subject)[y].transform("mean")
    n, k = len(data), data[subject].nunique()
    df = n - k - 1
    sxx, syy = float((centred_x**2).sum()), float((centred_y**2).sum())
    if df < 1 or sxx == 0 or syy == 0:
        return {"r": math.nan, "df": df, "p": math.nan, "n": n, "participants": k}
    r = float((centred_x * centred_y).sum()) / math.sqrt(sxx * syy)
    t = r * math.sqrt(df / max(1 - r * r, 1e-300))
    return {"r": r, "df": df, "p": t_two_sided_p(t, df), "n": n, "participants": k}


def demographics_summary(answers: list[dict], participants: list[str]) -> tuple[list[str], pd.DataFrame]:
    """The demographics of ``participants`` as a method section gives them: per question, how many gave
    each answer (the choices in the form's order, free text by count), and for the age bands the range they
    span. ``answers``: rows of ``participant, question, answer`` (demographics.csv).

    Returns (one line per question after a line of how many answered; a table ``question, answer,
    participants``).

    Examples
    --------
    >>> rows = [{"participant": "P1", "question": "age_band", "answer": "25-34"},
    ...         {"participant": "P2", "question": "age_band", "answer": "18-24"}]
    >>> demographics_summary(rows, ["P1", "P2", "P3"])[0]
    ['2 of 3 participants answered the demographic questions.', 'age band: 18-24 1, 25-34 1 (ages 18 to 34).']
    """
    from armcli.formats.questionnaires import DEMOGRAPHIC_ANSWERS

    whose = set(participants)
    given = [row for row in answers if row["participant"] in whose]
    counts: dict[str, dict[str, int]] = {}
    for row in given:
        answered_as = counts.setdefault(row["question"], {})
        answered_as[row["answer"]] = answered_as.get(row["answer"], 0) + 1
    known = [q for q in DEMOGRAPHIC_ANSWERS if q in counts]
    table_rows: list[dict] = []
    lines: list[str] = []
    answered = len({row["participant"] for row in given})
    if counts:
        lines.append(f"{answered} of {len(participants)} participants answered the demographic questions.")
    for question in known + sorted(set(counts) - set(known)):
        options = DEMOGRAPHIC_ANSWERS.get(question)
        tally = counts[question]
        ordered = [a for a in options if a in tally] if options else sorted(tally, key=lambda a: (-tally[a], a))
        ordered += sorted(set(tally) - set(ordered))
        table_rows += [{"question": question, "answer": a, "participants": tally[a]} for a in ordered]
        line = f"{question.replace('_', ' ')}: " + ", ".join(f"{a} {tally[a]}" for a in ordered)
        if question == "age_band":
            line += f" ({_age_range(ordered)})"
        lines.append(line + ".")
    return lines, pd.DataFrame(table_rows, columns=["question", "answer", "participants"])


def _age_range(bands: list[str]) -> str:
    """The ages that the answered bands span: "ages 18 to 44", or "ages 25 and over" when 65+ is among them."""
    lows = [int(b.split("-")[0].rstrip("+")) for b in bands]
    highs = [None if b.endswith("+") else int(b.split("-")[1]) for b in bands]
    if None in highs:
        return f"ages {min(lows)} and over"
    return f"ages {min(lows)} to {max(h for h in highs if h is not None)}"
