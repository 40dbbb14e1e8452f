"""The report's figures, drawn with matplotlib (the only module that imports it) and returned as file bytes."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the analysis modules are imported where used: a figures worker loads matplotlib first
    from armcli.analysis.analyse import Analysis


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.artist

    # As matplotlib defines each Artist class it writes the class's set() docstring, listing every property
    # from its setter's docstring: about 0.1 s of the 0.4 s import (measured). Only help() reads those lists
    # and the figures never do, so they are left empty while armcli imports matplotlib, and only then.
    kwdoc = matplotlib.artist.kwdoc
    matplotlib.artist.kwdoc = _no_property_list
    try:
        import matplotlib.pyplot as plt
    finally:
        matplotlib.artist.kwdoc = kwdoc
    plt.rcParams.update(
        {
            "svg.hashsalt": "armcli",
            "figure.dpi": 100,
            "font.size": 9,
            # A title at a fixed height: matplotlib otherwise measures every axes' top tick labels at each
            # draw to lift the title clear of them, and these axes have none (7% of the drawing, measured;
            # the same pixels).
            "axes.titley": 1.0,
        }
    )
    return plt


def _no_property_list(artist) -> str:
    """What matplotlib's ``kwdoc`` gives while armcli imports it: no property list (see :func:`_pyplot`)."""
    return ""


#: PNG compression: zlib's fastest level. On the report's figures the files are 8% larger than at the default
#: level 6 and take 57% of the time to encode (measured).
PNG_OPTIONS = {"compress_level": 1}


#: The most trials drawn as dots per box; past it a seeded sample is drawn (the boxes use every trial).
MAX_DOTS = 1500
#: The most participants drawn as lines per panel of the participants figure (the first ones, in order) and
#: the most named there (a colour and a label each; more cannot be told apart).
MAX_LINES, MAX_NAMED = 200, 20
#: The most participants whose trial-by-trial lines the learning figure draws (more hide the curves).
MAX_TRIAL_LINES = 40


def _seconds_axis(ax) -> None:
    """A log time axis labelled in plain seconds (1, 2, 5, 10, 20 s), not powers of ten."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    # No minor ticks: the 1-2-5 marks are enough to read, and each unlabelled minor tick costs a text layout.
    ax.yaxis.set_minor_locator(NullLocator())


#: The report's figures in the order they are shown; each is drawn by its own function from the same inputs.
FIGURE_NAMES = ("task_times", "learning", "participants", "success", "questionnaires")


def figure_data(a: Analysis, names: tuple[str, ...] = FIGURE_NAMES) -> dict[str, dict]:
    """What each figure of ``names`` shows, by name, as numbers and text (numpy arrays, lists, strings: no
    pandas), for :func:`draw_figures`; only the figures the analysis has data for (no learning figure
    without a fitted curve, no questionnaire figure without scores, only the success figure when no trial
    succeeded). It needs only :func:`armcli.analysis.analyse.describe`'s part of the analysis, and the
    drawing needs only numpy and matplotlib: a worker that never imports pandas can draw them."""
    c = a.columns
    success = c.success or "_success"
    ok = a.trials[a.trials[success].astype(bool)]
    conditions = [
        str(x)
        for x in (
            a.trials[c.condition].cat.categories
            if hasattr(a.trials[c.condition], "cat")
            else sorted(str(x) for x in a.trials[c.condition].unique())
        )
    ]
    tasks = sorted(a.trials[c.task].unique())
    colour = interface_colours(conditions)
    if ok.empty:  # no successful trial: no time to draw, only the success rates
        names = tuple(n for n in names if n == "success")
    builders = {
        "task_times": lambda: _task_times_data(a, ok, conditions, tasks, colour),
        "learning": lambda: _learning_data(a, ok, conditions, tasks, colour),
        "participants": lambda: _participants_data(a, conditions, tasks),
        "success": lambda: _success_data(a, conditions, tasks, colour),
        "questionnaires": lambda: _questionnaire_data(a, conditions, colour),
    }
    present = {
        "learning": a.curve is not None and a.fits is not None,
        # a score to draw: only incomplete forms give none (a figure of no panels would not draw)
        "questionnaires": bool(a.questionnaires)
        and any(a.questionnaires["scores"][m].notna().any() for m in ("tlx_raw", "sus")),
    }
    return {name: builders[name]() for name in FIGURE_NAMES if name in names and present.get(name, True)}


def _task_times_data(a: Analysis, ok, conditions: list[str], tasks: list, colour: dict) -> dict:
    """Per task and interface, every successful trial's time (the box) and the dots drawn (x jittered)."""
    from armcli.analysis.stats import text_categories

    c = a.columns
    rng = np.random.default_rng(0)
    condition_text = text_categories(ok[c.condition])  # a string per interface, not per trial
    panels = []
    for task in tasks:
        boxes, dots = [], []
        for i, cond in enumerate(conditions, start=1):
            times = ok[(ok[c.task] == task) & (condition_text == cond)][c.time].to_numpy(float)
            boxes.append(times if len(times) else np.array([np.nan]))
            if len(times) > MAX_DOTS:  # a seeded sample: the file stays small whatever the study's size
                times = rng.choice(times, MAX_DOTS, replace=False)
            dots.append((i + rng.uniform(-0.18, 0.18, len(times)), times))
        panels.append({"title": f"Task {task}", "boxes": boxes, "dots": dots})
    return {"conditions": conditions, "colours": [colour[x] for x in conditions], "panels": panels}


def _draw_task_times(plt, data: dict):
    """Per task, a box of the successful trials' times per interface, with the trials as dots."""
    panels, conditions = data["panels"], data["conditions"]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.4), sharey=True, squeeze=False)
    for ax, panel in zip(axes[0], panels):
        ax.boxplot(panel["boxes"], showfliers=False)
        for (x, y), dot_colour in zip(panel["dots"], data["colours"]):
            # rasterized: in the SVG the dots are one embedded image, not thousands of elements
            ax.scatter(x, y, s=4, alpha=0.35, color=dot_colour, rasterized=True)
        ax.set_xticks(range(1, len(conditions) + 1), conditions)
        _seconds_axis(ax)
        ax.set_title(panel["title"])
        ax.set_ylabel("task time (s, log)")
    fig.tight_layout()
    return fig


def _learning_data(a: Analysis, ok, conditions: list[str], tasks: list, colour: dict) -> dict:
    """Per task, the grey lines of the first participants (log mean per trial) and each interface's geometric
    mean per trial with its power-law fit."""
    c = a.columns
    curve, fits = a.curve, a.fits
    assert curve is not None and fits is not None  # figure_data asks for this figure only then
    last_trial = a.trials[c.trial].max()
    curve_cells = curve[c.condition].astype(str).to_numpy(), curve[c.task].to_numpy()
    fit_cells = fits[c.condition].astype(str).to_numpy(), fits[c.task].to_numpy()
    panels = []
    for task in tasks:
        mine = ok[ok[c.task] == task]
        shown = mine[mine[c.subject].isin(mine[c.subject].drop_duplicates().iloc[:MAX_TRIAL_LINES])]
        per = (
            shown.assign(_log=np.log(shown[c.time]), _cond=shown[c.condition].astype(str))
            .groupby([c.subject, "_cond", c.trial], observed=True)["_log"]
            .mean()
            .unstack(c.trial)  # (as a pivot table, in half the time)
            .sort_index(axis=1)
        )
        trials = per.columns.to_numpy(float)
        grey = [np.column_stack([trials, np.exp(row)])[np.isfinite(row)] for row in per.to_numpy()]
        lines = []
        for cond in conditions:
            cur = curve[(curve_cells[0] == cond) & (curve_cells[1] == task)]
            fit = fits[(fit_cells[0] == cond) & (fit_cells[1] == task)]
            fitted = None
            if len(fit) and np.isfinite(fit["a"].iloc[0]):
                x = np.linspace(1, last_trial, 50)
                fitted = (x, fit["a"].iloc[0] * x ** (-fit["b"].iloc[0]))
            lines.append(
                {
                    "label": cond,
                    "colour": colour[cond],
                    "trial": cur[c.trial].to_numpy(),
                    "geo_mean": cur["geo_mean"].to_numpy(float),
                    "fit": fitted,
                }
            )
        panels.append({"title": f"Task {task}", "grey": grey, "lines": lines})
    return {"panels": panels}


def _draw_learning(plt, data: dict):
    """Per task, the geometric mean time per trial and interface with its power-law fit, over grey lines of
    the first participants."""
    from matplotlib.collections import LineCollection

    panels = data["panels"]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.4 * len(panels), 3.6), sharey=True, squeeze=False)
    for ax, panel in zip(axes[0], panels):
        # one collection for all the grey lines: a line per participant and interface
        ax.add_collection(LineCollection(panel["grey"], colors="0.85", linewidths=0.5, zorder=1))
        for line in panel["lines"]:
            ax.plot(
                line["trial"], line["geo_mean"], marker="o", ms=3, label=line["label"], zorder=3, color=line["colour"]
            )
            if line["fit"] is not None:
                ax.plot(*line["fit"], ls="--", lw=1, zorder=2, color=line["colour"])
        _seconds_axis(ax)
        ax.set_xlabel("trial")
        ax.set_title(panel["title"])
    axes[0][0].set_ylabel("task time (s, log; geometric mean)")
    axes[0][-1].legend(frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle("Learning over trials (grey: participants; dashed: power law)")
    fig.tight_layout()
    return fig


def _participants_data(a: Analysis, conditions: list[str], tasks: list) -> dict:
    """Per task, each participant's geometric mean time per interface: named lines when few, else the first
    participants' lines as segments."""
    c = a.columns
    cells = a.cells
    panels = []
    for task in tasks:
        wide = cells[cells[c.task] == task].pivot(index=c.subject, columns=c.condition, values="value")
        wide = wide.reindex(columns=[x for x in conditions if x in wide.columns])
        panel: dict[str, Any] = {"title": f"Task {task}: each participant", "columns": [str(x) for x in wide.columns]}
        if len(wide) <= MAX_NAMED:  # few enough to tell apart: a colour and a name each
            panel["named"] = [(str(person), np.exp(row.to_numpy(float))) for person, row in wide.iterrows()]
        else:  # many: grey lines, the first MAX_LINES participants
            values = np.exp(wide.iloc[:MAX_LINES].to_numpy(float))
            x = np.arange(values.shape[1], dtype=float)
            panel["segments"] = [np.column_stack([x, row])[np.isfinite(row)] for row in values]
        panels.append(panel)
    return {"panels": panels}


def _draw_participants(plt, data: dict):
    """Per task, each participant's geometric mean time per interface, as a line (named when few)."""
    from matplotlib.collections import LineCollection

    panels = data["panels"]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.4), sharey=True, squeeze=False)
    for ax, panel in zip(axes[0], panels):
        if "segments" in panel:  # one collection for them all
            ax.add_collection(LineCollection(panel["segments"], colors="tab:gray", alpha=0.4, linewidths=0.8))
            ax.autoscale_view()
        for n, (person, values) in enumerate(panel.get("named", ())):
            line_colour = plt.cm.tab20(n % 20)
            ax.plot(range(len(values)), values, color=line_colour, alpha=0.8, lw=0.8, marker="o", ms=2)
            if np.isfinite(values[-1]):
                ax.annotate(
                    person,
                    (len(values) - 1, float(values[-1])),
                    xytext=(3, 0),
                    textcoords="offset points",
                    fontsize=6,
                    color=line_colour,
                    va="center",
                )
        ax.set_xticks(range(len(panel["columns"])), panel["columns"])
        _seconds_axis(ax)
        ax.set_title(panel["title"])
        ax.set_ylabel("geometric mean time (s, log)")
    fig.tight_layout()
    return fig


def _questionnaire_data(a: Analysis, conditions: list[str], colour: dict) -> dict:
    """Per measure (raw NASA-TLX, SUS), each interface's scores (the box) and the dots drawn (x jittered)."""
    scores = a.questionnaires["scores"]
    rng = np.random.default_rng(0)
    panels = []
    for measure, label in (("tlx_raw", "raw NASA-TLX (workload)"), ("sus", "SUS (usability)")):
        if not scores[measure].notna().any():
            continue
        shown = [c for c in conditions if (scores["interface"] == c).any()]
        values = [scores.loc[scores["interface"] == c, measure].dropna().to_numpy(float) for c in shown]
        panels.append(
            {
                "label": label,
                "shown": shown,
                "colours": [colour[c] for c in shown],
                "boxes": [v if len(v) else np.array([np.nan]) for v in values],
                "dots": [(i + rng.uniform(-0.15, 0.15, len(v)), v) for i, v in enumerate(values, start=1)],
            }
        )
    return {"panels": panels}


def _draw_questionnaires(plt, data: dict):
    """Raw NASA-TLX and SUS per interface: a box per interface, a dot per participant."""
    panels = data["panels"]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.4), squeeze=False)
    for ax, panel in zip(axes[0], panels):
        ax.boxplot(panel["boxes"], showfliers=False)
        for (x, y), dot_colour in zip(panel["dots"], panel["colours"]):
            ax.scatter(x, y, s=10, alpha=0.6, color=dot_colour)
        ax.set_xticks(range(1, len(panel["shown"]) + 1), panel["shown"])
        ax.set_ylim(0, 100)
        ax.set_title(panel["label"])
        ax.set_ylabel("score (0-100)")
    fig.tight_layout()
    return fig


def interface_colours(conditions: list[str]) -> dict[str, Any]:
    """One colour per interface, the same in every figure (matplotlib's tab10, in the study's order)."""
    palette = [
        "tab:blue",
        "tab:orange",
        "tab:green",
        "tab:red",
        "tab:purple",
        "tab:brown",
        "tab:pink",
        "tab:olive",
        "tab:cyan",
        "tab:gray",
    ]
    return {cond: palette[i % len(palette)] for i, cond in enumerate(conditions)}


def _success_data(a: Analysis, conditions: list[str], tasks: list, colour: dict) -> dict:
    """Per task, the success rate per interface with its Wilson interval, and where its bar goes."""
    c = a.columns
    s = a.summary
    width = 0.8 / len(tasks)
    bars = []
    for j, task in enumerate(tasks):
        part = s[s[c.task] == task].set_index(s[s[c.task] == task][c.condition].astype(str)).reindex(conditions)
        rate = part["success_rate"].to_numpy(float)
        low, high = part["success_ci_low"].to_numpy(float), part["success_ci_high"].to_numpy(float)
        bars.append(
            {
                "x": np.arange(len(conditions)) + (j - (len(tasks) - 1) / 2) * width,
                "rate": rate,
                "err": np.vstack([rate - low, high - rate]),
                "label": f"task {task}",
                "alpha": 1.0 - 0.45 * j,
            }
        )
    return {"conditions": conditions, "colours": [colour[k] for k in conditions], "width": width, "bars": bars}


def _draw_success(plt, data: dict):
    """Success rate per interface (its colour) and task (shade), with Wilson intervals."""
    fig, ax = plt.subplots(figsize=(5.5, 3.2))
    for bar in data["bars"]:
        ax.bar(
            bar["x"],
            bar["rate"],
            data["width"],
            yerr=bar["err"],
            capsize=3,
            label=bar["label"],
            color=data["colours"],
            alpha=bar["alpha"],
            edgecolor="black",
            linewidth=0.5,
        )
    ax.set_xticks(np.arange(len(data["conditions"])), data["conditions"])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate (95% Wilson CI)")
    ax.legend(frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    return fig


_DRAW = {
    "task_times": _draw_task_times,
    "learning": _draw_learning,
    "participants": _draw_participants,
    "success": _draw_success,
    "questionnaires": _draw_questionnaires,
}


def draw_figures(data: dict[str, dict]) -> dict[str, tuple[bytes, bytes]]:
    """Each figure of :func:`figure_data`'s result as ``(PNG bytes, SVG bytes)``, by name; no time stamps, so
    equal data give equal files."""
    plt = _pyplot()
    files = {}
    for name, spec in data.items():
        fig = _DRAW[name](plt, spec)
        png, svg = io.BytesIO(), io.BytesIO()
        fig.savefig(png, format="png", dpi=150, metadata={"Software": None}, pil_kwargs=PNG_OPTIONS)
        fig.savefig(svg, format="svg", dpi=150, metadata={"Date": None})  # dpi: of the rasterized dots
        plt.close(fig)
        files[name] = (png.getvalue(), svg.getvalue())
    return files


def figure_files(a: Analysis, names: tuple[str, ...] = FIGURE_NAMES) -> dict[str, tuple[bytes, bytes]]:
    """The report's figure files of an analysis, by name (:func:`figure_data` drawn by :func:`draw_figures`)."""
    return draw_figures(figure_data(a, names))


def load_matplotlib() -> None:
    """Import matplotlib as the figures use it (a worker does this once, before it forks to draw)."""
    _pyplot()


# ------------------------------------------------------------------------------------------------------
# Replay stills and animations (frames of armcli.analysis.replay.replay_frames)
# ------------------------------------------------------------------------------------------------------


def _replay_axes(plt):
    fig = plt.figure(figsize=(10.5, 3.8))
    grid = fig.add_gridspec(1, 3, width_ratios=(1.3, 1, 1))
    view = fig.add_subplot(grid[0], projection="3d")
    top, side = fig.add_subplot(grid[1]), fig.add_subplot(grid[2])
    return fig, view, top, side


def _draw_replay(axes, data: dict, i: int) -> None:
    """Frame ``i``: the arm, ball, object and bin in a 3D view, from the top and from the side, with the
    end-effector path of the trial so far."""
    view, top, side = axes
    frames, scene = data["frames"], data["scene"]
    f = frames[i]
    arm = np.array([[0, 0, 0], scene["shoulder"], *f["arm"]], dtype=float) / 1000
    path = np.array([g["arm"][-1] for g in frames[: i + 1] if g["trial"] == f["trial"]], dtype=float) / 1000
    bx, bz, hx, hz, bh = (v / 1000 for v in scene["bin"])
    rim = np.array([[bx - hx, bz - hz], [bx + hx, bz - hz], [bx + hx, bz + hz], [bx - hx, bz + hz], [bx - hx, bz - hz]])
    for ax in axes:
        ax.cla()
    # world (x, y up, z) drawn as matplotlib's (x, z, y)
    view.plot(arm[:, 0], arm[:, 2], arm[:, 1], "-o", color="0.2", lw=3, ms=3)
    view.plot(path[:, 0], path[:, 2], path[:, 1], color="tab:blue", lw=1, alpha=0.6)
    for y in (0.0, bh):
        view.plot(rim[:, 0], rim[:, 1], [y] * 5, color="tab:brown", lw=1)
    ball = np.array(f["ball"]) / 1000
    view.scatter([ball[0]], [ball[2]], [ball[1]], color="tab:red", s=12)
    obj = f["object"]
    if obj is None and f["carrying"]:  # carried: under the gripper
        ee = f["arm"][-1]
        obj = [ee[0], ee[1] - scene["ee_radius"] - scene["object_height"] / 2, ee[2]]
    if obj is not None:
        o = np.array(obj) / 1000
        view.scatter([o[0]], [o[2]], [o[1]], color="tab:orange", s=40, marker="s")
    view.set(xlim=(-1, 1), ylim=(-1, 1), zlim=(0, 1.2), xlabel="x (m)", ylabel="z (m)")
    view.set(xticks=[-1, 0, 1], yticks=[-1, 0, 1], zticks=[0, 0.6, 1.2])  # up is y: the height, m
    for ax, (a, b), label in ((top, (0, 2), "top: x, z (m)"), (side, (0, 1), "side: x, y (m)")):
        ax.plot(arm[:, a], arm[:, b], "-o", color="0.2", lw=2, ms=3)
        ax.plot(path[:, a], path[:, b], color="tab:blue", lw=1, alpha=0.6)
        if b == 2:
            ax.plot(rim[:, 0], rim[:, 1], color="tab:brown", lw=1)
        if obj is not None:
            o = np.array(obj) / 1000
            ax.scatter([o[a]], [o[b]], color="tab:orange", s=30, marker="s")
        ax.scatter([ball[a]], [ball[b]], color="tab:red", s=10)
        ax.set(xlim=(-1.2, 1.2), ylim=(-1.2, 1.2) if b == 2 else (-0.05, 1.3), title=label.split(":")[0])
        ax.set(xlabel="x (m)", ylabel="z (m)" if b == 2 else "y (m)")
        ax.set_aspect("equal")
    view.figure.suptitle(
        f"{data['participant']}, {data['interface']} task {data['task']}: t = {f['t']:.2f} s, trial {f['trial']}"
    )


def replay_still(data: dict, at_s: float) -> bytes:
    """The frame nearest ``at_s`` as a 150 dpi PNG."""
    plt = _pyplot()
    times = np.array([f["t"] for f in data["frames"]])
    i = int(np.argmin(np.abs(times - at_s)))
    fig, *axes = _replay_axes(plt)
    _draw_replay(axes, data, i)
    fig.tight_layout()
    out = io.BytesIO()
    fig.savefig(out, format="png", dpi=150, metadata={"Software": None}, pil_kwargs=PNG_OPTIONS)
    plt.close(fig)
    return out.getvalue()


def replay_animation(data: dict, path, fps: float, trial: int | None = None, progress=None) -> int:
    """The frames (of one ``trial``, or all) as an animated GIF (Pillow) or MP4 (ffmpeg), by the path's
    suffix; returns the frame count. ``progress(done, total)``, when given, is called after each frame
    (about 0.1-0.4 s each). Raises RuntimeError naming what is missing when no writer can."""
    from matplotlib import animation

    plt = _pyplot()
    chosen = [i for i, f in enumerate(data["frames"]) if trial is None or f["trial"] == trial]
    if not chosen:
        raise ValueError(f"no frames of trial {trial}")
    suffix = str(path).lower().rsplit(".", 1)[-1]
    if suffix == "mp4" and not animation.writers.is_available("ffmpeg"):
        raise RuntimeError("MP4 needs ffmpeg (apt install ffmpeg); --gif writes an animation without it")
    rate = max(1, round(fps))
    writer = animation.PillowWriter(fps=rate) if suffix == "gif" else animation.FFMpegWriter(fps=rate)
    fig, *axes = _replay_axes(plt)
    with writer.saving(fig, str(path), dpi=80):
        for done, i in enumerate(chosen, start=1):
            _draw_replay(axes, data, i)
            writer.grab_frame()
            if progress is not None:
                progress(done, len(chosen))
    plt.close(fig)
    return len(chosen)


def trajectory_figure(sessions: dict[str, list[dict]]) -> tuple[bytes, bytes]:
    """The end-effector paths of the replayed sessions (``replay_frames`` data by interface), from the top:
    a panel per interface, a line per trial, the bin; as (PNG, SVG) bytes."""
    plt = _pyplot()
    from matplotlib.collections import LineCollection

    names = list(sessions)
    colour = interface_colours(names)
    fig, axes = plt.subplots(1, max(len(names), 1), figsize=(3.4 * max(len(names), 1), 3.4), squeeze=False)
    for ax, name in zip(axes[0], names):
        lines = []
        for data in sessions[name]:
            for trial in sorted({f["trial"] for f in data["frames"]}):
                points = np.array([f["arm"][-1] for f in data["frames"] if f["trial"] == trial], dtype=float)
                if len(points) > 1:
                    lines.append(points[:, [0, 2]] / 1000)
        ax.add_collection(LineCollection(lines, colors=colour[name], linewidths=0.6, alpha=0.35))
        bx, bz, hx, hz, _ = (v / 1000 for v in sessions[name][0]["scene"]["bin"])
        ax.plot(
            [bx - hx, bx + hx, bx + hx, bx - hx, bx - hx],
            [bz - hz, bz - hz, bz + hz, bz + hz, bz - hz],
            color="tab:brown",
        )
        ax.set(
            xlim=(-1.2, 1.2), ylim=(-1.2, 1.2), title=f"{name} ({len(lines)} trials)", xlabel="x (m)", ylabel="z (m)"
        )
        ax.set_aspect("equal")
    fig.tight_layout()
    png, svg = io.BytesIO(), io.BytesIO()
    fig.savefig(png, format="png", dpi=150, metadata={"Software": None}, pil_kwargs=PNG_OPTIONS)
    fig.savefig(svg, format="svg", dpi=150, metadata={"Date": None})
    plt.close(fig)
    return png.getvalue(), svg.getvalue()


def power_family(effect: str) -> str:
    """The panel of the power figure an effect goes in: the interfaces' main effects and interaction, the
    pairwise tests of each task, the success rates."""
    if "(Wilcoxon" in effect:
        return "pairs, task " + effect.split(", task ")[1].split(" (")[0]
    if effect.startswith("success"):
        return "success rates"
    return "interfaces"


POWER_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
POWER_LINES = ("-", "--", ":", "-.")


def power_axes(table):
    """The power figure as a matplotlib figure: a panel per family of effects (see :func:`power_family`),
    each effect its own marker and line style, 95% Monte Carlo bands, the 80% and 90% lines, and x ticks only
    at the cohort sizes that were run (multiples of the counterbalancing)."""
    plt = _pyplot()
    families: dict[str, list[str]] = {}
    for effect in dict.fromkeys(table["effect"]):
        families.setdefault(power_family(effect), []).append(effect)
    sizes = sorted(int(n) for n in table["n"].unique())
    fig, axes = plt.subplots(1, len(families), figsize=(4.2 * len(families), 3.8), sharey=True, squeeze=False)
    for ax, (family, effects) in zip(axes[0], families.items()):
        for i, effect in enumerate(effects):
            part = table[table["effect"] == effect].sort_values("n")
            label = (
                effect.split(" (")[0].replace(f", task {family.split('task ')[-1]}", "")
                if "pairs" in family
                else effect
            )
            (line,) = ax.plot(
                part["n"], part["power"], marker=POWER_MARKERS[i % len(POWER_MARKERS)], ms=4,
                ls=POWER_LINES[i % len(POWER_LINES)], lw=1.2, label=label,
            )  # fmt: skip
            ax.fill_between(part["n"], part["ci_low"], part["ci_high"], color=line.get_color(), alpha=0.12)
        for level in (0.8, 0.9):
            ax.axhline(level, color="0.6", lw=0.8, ls="--")
        ax.set_xticks(sizes)
        ax.set(title=family, xlabel="participants", ylim=(0, 1.02))
        ax.legend(frameon=False, fontsize=7, loc="lower right")
    axes[0][0].set_ylabel("power")
    fig.tight_layout()
    return fig


def power_figure(table) -> tuple[bytes, bytes]:
    """:func:`power_axes` as (PNG, SVG) bytes."""
    plt = _pyplot()
    fig = power_axes(table)
    png, svg = io.BytesIO(), io.BytesIO()
    fig.savefig(png, format="png", dpi=150, metadata={"Software": None}, pil_kwargs=PNG_OPTIONS)
    fig.savefig(svg, format="svg", metadata={"Date": None})
    plt.close(fig)
    return png.getvalue(), svg.getvalue()
