"""What ``armcli power`` does: simulate (or reuse) a pool of participants for the study's design and draw
cohorts from it (pool mode), or simulate every cohort afresh (fresh mode), on the local or the Dask engine;
then write the power table, its figure and a summary into ``DIR/power/results/``."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import shutil
import time
import zlib
from collections.abc import Callable
from pathlib import Path

from armcli.errors import ArmcliError

#: The pool holds this many times the largest cohort (drawn with replacement, within each order).
POOL_FACTOR = 4


def pool_key(spec, size: int) -> str:
    """What the pool depends on: the study file, the population table, the arm and world files, the pool's
    size and armcli's version. A change in any of them simulates the pool again."""
    from armcli import __version__
    from armcli.formats.population import DEFAULT_POPULATION_PATH
    from armcli.formats.toml_files import DEFAULT_ARM_PATH, DEFAULT_WORLD_PATH

    digest = hashlib.sha256()
    for path in (
        spec.folder / "study.toml",
        spec.population_path or DEFAULT_POPULATION_PATH,
        spec.arm_path or DEFAULT_ARM_PATH,
        spec.world_path or DEFAULT_WORLD_PATH,
        *sorted(spec.settings_paths.values()),
    ):
        digest.update(Path(path).read_bytes())
    digest.update(f"{size}/{__version__}".encode())
    return digest.hexdigest()


#: The largest cohort power simulates (its pool is 4x as many participants, each with every session).
MAX_COHORT = 10_000
#: How cohorts are made: ``pool`` (drawn from one simulated pool) or ``fresh`` (new participants each time).
MODES = ("pool", "fresh")


def cohort_tables(trials):
    """A cohort's trials as the analysis's inputs: the mean log time of the successful trials per
    participant and cell (``participant, interface, task, value``) and the successes and trials per cell
    (``participant, interface, task, wins, trials``)."""
    from armcli.analysis import stats

    cells = stats.cell_means(
        trials, dv="task_time_s", subject="participant", within=["interface", "task"], success="success"
    )
    success = (
        trials.groupby(["participant", "interface", "task"], observed=True)["success"]
        .agg(wins="sum", trials="size")
        .reset_index()
    )
    return cells, success.astype({"wins": float, "trials": float})


def _trials_frame(records: list[dict], source: str):
    import pandas as pd

    from armcli.analysis.analyse import Columns, prepare_table

    return prepare_table(pd.DataFrame(records), Columns(), source)


def _complete(cells, success, cells_per_person: int):
    counts = cells.groupby("participant")["value"].count()
    complete = set(counts[counts == cells_per_person].index)
    return cells[cells["participant"].isin(complete)], success[success["participant"].isin(complete)], complete


def _pool_key(stamp: Path) -> str | None:
    """The key a pool was simulated for (None: a damaged pool.json, which makes the pool be simulated again)."""
    try:
        key = json.loads(stamp.read_text(encoding="utf-8")).get("key")
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        return None
    return key if isinstance(key, str) else None


def _simulated_pool(spec, folder: Path, size: int, *, workers, engine, scheduler, say, progress):
    """The pool of ``size`` scripted participants in ``folder/power/pool``, simulated where missing (all of
    it again when the study, population, arm or world changed), stamped with what it was made from."""
    from armcli.formats.atomic import atomic_write
    from armcli.study import run_study

    pool_folder = folder / "power" / "pool"
    key = pool_key(spec, size)
    stamp = pool_folder / "pool.json"
    for inside in (folder / "power", pool_folder):
        if inside.is_symlink():  # deleting through it would delete a folder outside the study
            raise ArmcliError(f"{inside}: is a symbolic link; power keeps its pool inside the study, remove the link")
    if stamp.exists() and _pool_key(stamp) != key:
        say(f"{pool_folder}: the study, population, arm or world changed: simulating the pool again")
        shutil.rmtree(pool_folder)
    pool_folder.mkdir(parents=True, exist_ok=True)
    width = max(2, len(str(size)))
    pool = dataclasses.replace(
        spec,
        folder=pool_folder,
        participants=tuple(f"S{i:0{width}d}" for i in range(1, size + 1)),
        kind="scripted",
        kinds={},
        recordings=(),
    )
    # The pool's sessions keep their trials only: nobody replays them, and the event logs are a tenth of the cost.
    ran = run_study(
        pool,
        workers=workers,
        engine=engine,
        scheduler=scheduler,
        keep_events=False,
        progress=lambda done, total: progress("pool sessions", done, total),
    )
    say(f"pool: {size} simulated participants, {len(ran)} session(s) run now, the rest reused")
    with atomic_write(stamp) as handle:  # a half-written stamp would make the next run unable to read it
        handle.write(json.dumps({"key": key, "participants": size}) + "\n")
    return pool


def pool_cohorts(
    spec, folder: Path, *, sizes, replicates, alpha, seed, primary, workers, engine, scheduler, say, progress
):
    """Pool mode: simulate (or reuse) a pool of POOL_FACTOR x the largest N participants, then draw every
    cohort from it. Returns the power table and the assumptions to state."""
    import numpy as np

    from armcli.analysis.power import explain, power_table
    from armcli.study.table import load_study_trials

    size = math.ceil(POOL_FACTOR * max(sizes) / spec.cycle()) * spec.cycle()
    pool = _simulated_pool(
        spec, folder, size, workers=workers, engine=engine, scheduler=scheduler, say=say, progress=progress
    )
    pool_folder = pool.folder
    data = load_study_trials(pool)
    from armcli.analysis.analyse import Columns, prepare_table

    cells, success = cohort_tables(prepare_table(data.trials, Columns(), str(pool_folder)))
    cells, success, complete = _complete(cells, success, len(spec.interfaces) * len(spec.tasks))
    if len(complete) < 2:
        raise ArmcliError(
            f"{folder}: {len(complete)} of the pool's {size} simulated participants succeeded at least once in "
            f"every interface and task (time limit {spec.time_limit_s:g} s), so no cohort can be analysed; check "
            "the time limit and the population"
        )
    orders = pool.orders()
    groups = {p: " > ".join(orders[p]) for p in complete}
    start = time.perf_counter()
    result = power_table(
        cells,
        groups,
        sizes=sizes,
        replicates=replicates,
        rng=np.random.default_rng(seed),
        primary=primary,
        alpha=alpha,
        success=success,
        progress=lambda done, total: progress("cohorts", done, total),
    )
    took = time.perf_counter() - start
    cohorts = replicates * len(sizes)
    say(f"analysis: {cohorts} cohorts in {took:.1f} s ({1000 * took / cohorts:.1f} ms per cohort)")
    from armcli.analysis.power import cohort_arrays

    result = explain(result, cohort_arrays(cells, success), len(spec.interfaces), alpha)
    return result, {
        "mode": "pool",
        "pool_participants": size,
        "pool_complete": len(complete),
        "cohorts": "drawn with replacement from the pool, the same number from each counterbalancing order",
    }


def fresh_seed(seed: int, n: int, replicate: int) -> int:
    """The study seed of fresh replicate ``replicate`` at cohort size ``n``: new participants every time."""
    return zlib.crc32(f"armcli-power/{seed}/{n}/{replicate}".encode())


def fresh_cohorts(
    spec, folder: Path, *, sizes, replicates, alpha, seed, primary, workers, engine, scheduler, say, progress
):
    """Fresh mode: every replicate is a new study of N simulated participants (its own seed, the study's
    counterbalancing), every session simulated; only each session's trials come back. Exact, and costly:
    replicates x sum(sizes) x conditions sessions."""
    import pandas as pd

    from armcli.analysis.power import cohort_arrays, cohort_effects, explain, tally
    from armcli.formats.trials import parse_trials_csv
    from armcli.study.runner import map_jobs, plan_runs, simulate_trials

    jobs, replicate_of, expected = [], {}, {}
    for n in sizes:
        for r in range(replicates):
            width = max(2, len(str(n)))
            cohort = dataclasses.replace(
                spec,
                folder=folder / "power" / "fresh" / f"n{n}-r{r}",  # never written: only the trials come back
                participants=tuple(f"P{i:0{width}d}" for i in range(1, n + 1)),
                seed=fresh_seed(seed, n, r),
                kind="scripted",
                kinds={},
                recordings=(),
            )
            planned = plan_runs(cohort, force=True)
            expected[(n, r)] = len(planned)
            for job in planned:
                replicate_of[id(job)] = (n, r)
            jobs += planned
    say(f"fresh: {len(jobs)} sessions to simulate ({replicates} replicates of {', '.join(map(str, sizes))})")
    collected: dict[tuple[int, int], list[dict]] = {}
    largest: list = []
    hits: dict[int, dict[str, int]] = {n: {} for n in sizes}
    done = 0
    for job, text in map_jobs(simulate_trials, jobs, engine=engine, workers=workers, scheduler=scheduler):
        n, r = replicate_of[id(job)]
        collected.setdefault((n, r), []).extend(
            parse_trials_csv(text, f"{job.participant}/{job.interface}-task{job.task}")  # type: ignore[arg-type]
        )
        expected[(n, r)] -= 1
        done += 1
        progress("sessions", done, len(jobs))
        if expected[(n, r)]:
            continue  # a session of this replicate is still running
        cells, success = cohort_tables(_trials_frame(collected.pop((n, r)), f"replicate {r} of N = {n}"))
        cells, success, _ = _complete(cells, success, len(spec.interfaces) * len(spec.tasks))
        if n == max(sizes):  # the largest cohorts, pooled, say what the effects are
            largest.append((cells.assign(participant=f"r{r}-" + cells["participant"].astype(str)),
                            success.assign(participant=f"r{r}-" + success["participant"].astype(str))))  # fmt: skip
        if cells["participant"].nunique() < 2:
            effects = {}
        else:
            effects = cohort_effects(cells, primary=primary, alpha=alpha, success=success)
        for effect, significant in effects.items():
            hits[n][effect] = hits[n].get(effect, 0) + int(significant)
    pooled = None
    if largest:
        pooled = cohort_arrays(pd.concat([c for c, _ in largest]), pd.concat([w for _, w in largest]))
    return explain(tally(hits, replicates), pooled, len(spec.interfaces), alpha), {
        "mode": "fresh",
        "sessions_simulated": len(jobs),
        "cohorts": "every replicate a new study of N simulated participants (its own seed), counterbalanced",
    }


def run_power(
    folder: str | os.PathLike,
    *,
    sizes: list[int],
    replicates: int = 200,
    alpha: float = 0.05,
    seed: int = 1,
    workers: int = 1,
    say: Callable[[str], None] = lambda text: None,
    mode: str = "pool",
    engine: str = "local",
    scheduler: str | None = None,
    progress: Callable[[str, int, int], None] = lambda stage, done, total: None,
):
    """Power at each cohort size (``sizes``) for every effect the report tests, from ``replicates``
    simulated cohorts per size (``mode``: ``pool`` or ``fresh``); writes ``DIR/power/results/`` and returns
    (power table, smallest sizes, the folder written). ``say`` gets the progress lines."""
    folder = Path(folder)
    from armcli.analysis.power import smallest_sizes
    from armcli.study import load_study

    spec = load_study(folder)
    cycle = spec.cycle()
    sizes = sorted(set(sizes))
    bad = [n for n in sizes if n < cycle or n % cycle]
    if not sizes:
        raise ArmcliError("--participants: give at least one cohort size")
    if bad:
        raise ArmcliError(f"--participants {bad[0]}: cohorts must be multiples of the {cycle} counterbalancing orders")
    if sizes[-1] > MAX_COHORT:
        raise ArmcliError(f"--participants {sizes[-1]}: a cohort is at most {MAX_COHORT:,} participants")
    if not 10 <= replicates <= 100_000:
        raise ArmcliError(f"--replicates must be from 10 to 100000, got {replicates}")
    if seed < 0:
        raise ArmcliError(f"--seed must be 0 or more, got {seed}")
    if not 0 < alpha < 1:
        raise ArmcliError(f"--alpha must be between 0 and 1, got {alpha}")
    if mode not in MODES:
        raise ArmcliError(f"--mode {mode!r}: choose one of {', '.join(MODES)}")
    from armcli.study.lock import study_lock

    with study_lock(folder, "power"):  # the pool and the results are written into the study
        primary = spec.primary if spec.primary in ("rm_anova", "friedman") else "rm_anova"
        make = pool_cohorts if mode == "pool" else fresh_cohorts
        result, how = make(
            spec,
            folder,
            sizes=sizes,
            replicates=replicates,
            alpha=alpha,
            seed=seed,
            primary=primary,
            workers=workers,
            engine=engine,
            scheduler=scheduler,
            say=say,
            progress=progress,
        )
        smallest = smallest_sizes(result)
        assumptions = {
            "study": str(folder),
            **{k: v for k, v in how.items() if k != "cohorts"},
            "population": str(spec.population_path or "the shipped population table (armcli/data/population.toml)"),
            "primary": primary + (" (the LMM's power is estimated with the RM-ANOVA)" if spec.primary == "lmm" else ""),
            "alpha": alpha,
            "replicates": replicates,
            "seed": seed,
            "engine": engine,
            "cohorts": how["cohorts"],
        }
        target = _write_results(folder / "power" / "results", result, smallest, assumptions, sizes)
        return result, smallest, target


def _write_results(target: Path, result, smallest, assumptions: dict, sizes: list[int]) -> Path:
    """power.csv, smallest_n.csv, power.json, power.png/.svg and power.md, written whole into ``target``."""
    from armcli.analysis.figures import power_figure
    from armcli.formats.atomic import atomic_folder

    png, svg = power_figure(result)
    with atomic_folder(target) as staging:
        result.to_csv(staging / "power.csv", index=False)
        smallest.to_csv(staging / "smallest_n.csv", index=False)
        (staging / "power.json").write_text(
            json.dumps(
                {
                    "assumptions": assumptions,
                    "power": result.to_dict("records"),
                    "smallest_n": json.loads(smallest.to_json(orient="records")),
                },
                indent=2,
            )
            + "\n",
            encoding="utf-8",
        )
        (staging / "power.png").write_bytes(png)
        (staging / "power.svg").write_bytes(svg)
        lines = ["# Power by simulated cohorts", ""]
        lines += [f"- {k.replace('_', ' ')}: {v}" for k, v in assumptions.items()]
        lines += [
            "",
            "| effect | " + " | ".join(f"N = {n}" for n in sizes) + " | N for 80% | N for 90% |",
            "| --- |" + " --- |" * (len(sizes) + 2),
        ]
        for effect, part in result.groupby("effect", sort=False):
            row = smallest[smallest["effect"] == effect].iloc[0]
            cells_text = [f"{p:.2f}" for p in part.sort_values("n")["power"]]
            n80, n90 = (("-" if math.isnan(row[c]) else str(int(row[c]))) for c in ("n_for_80", "n_for_90"))
            lines.append(f"| {effect} | " + " | ".join(cells_text) + f" | {n80} | {n90} |")
        lines += ["", "What each effect is in the simulated population (95% CIs over its participants):", ""]
        for effect, part in result.groupby("effect", sort=False):
            lines.append(f"- {effect}: {part['effect_size'].iloc[0] or 'not measured'}")
        why = result[result["why"] != ""]
        if len(why):
            lines += ["", "Where power is under 5%:", ""]
            lines += [f"- {row['effect']}, N = {row['n']}: {row['why']}" for _, row in why.iterrows()]
        lines += ["", "![power](power.png)"]
        (staging / "power.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return target
