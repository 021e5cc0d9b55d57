"""REPRODUCTION.md's C2 and C3 on Ant (issue 19, item 4): the thesis's corner cells of Tables
C.5 and C.6 (beta_UB 4 and 16, delta 1 and 1000) beside ours, in relative terms.

The thesis ran Isaac Gym's Ant, whose reward differs from Gymnasium's Ant-v5 (ours), so
scores are compared as ratios: each strategy's score at delta 1000 over its score at delta 1
(with their difference), and each cell as a share of plain SAC's score at the same preset.
Where SAC itself has not learned to stand (ANT_STANDING), the verdicts say "early learning".
Plain SAC at the study's preset is the calibration's runs of its chosen candidate, the settings
that preset is made of, at the same seeds: the corners sweep runs only OAC and NGOAC, and SAC is
not run twice. SAC runs of the corners sweep itself, if any, are taken first. Each beta_UB row
run gets its learning curves (corner_curves) and its action histograms. The section links the
picture of bang-bang (item 6), a video made once by `sweep video` and committed, and gives the
command that makes it (video_command).

Issue 33 reruns the corners at a preset where SAC walks (ant_walk's choice). Then KEY names those
corners, whose verdicts stand, and EARLY the first corners (ant-corners, at the first calibration's
preset, where SAC stands but does not walk): their own table follows as the early-learning
regime, with its SAC, its shares at the bounds and a sentence comparing the two regimes' effects;
no verdict rests on it.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ... import figures
from ... import inference
from ..document import Doc, fmt, fmt_ci, fmt_effect, markdown_table, plural, relative
from ...inference import mean_interval
from ...names import algorithm_name, fmt_value
from .ant_calibration import KEY as CALIBRATION, ant_choice, ant_frontier, draw_bars
from .study import (
    ANT_COST_AT_BOUNDS,
    ANT_STANDING,
    ANT_WALKING,
    AT_BOUND,
    NO_FALL_RATIO,
    SWEEPS,
    Study,
    bound_verdict,
    claim_half,
    reading,
    verdict_of,
)

KEY = "ant"  # the corners the verdicts rest on
EARLY = "ant_early"  # the first corners, kept as the early-learning regime once KEY walks (in SWEEPS then)
CORNERS = (1.0, 1000.0)  # the small and the large delta of the corners
BETA_UBS = (4.0, 16.0)  # the thesis's rows of the corners (its strongest cell: beta_UB 16)
STRATEGIES = ("oac", "ngoac")
THESIS_TABLES = dict(oac="C.5", ngoac="C.6")

TITLE = "## C2 and C3 on Ant: the thesis's corners (Tables C.5, C.6)\n"

# The picture of bang-bang (item 6): `sweep video` of OAC's and NGOAC's exploration policies at
# delta 1000, beta_UB 16, side by side, written once by hand (video_command) and committed with
# its two runs' policy.pt, so that it can be made again; the section links it. A video belongs
# to the sweep whose runs it plays (video_file), at the smallest seed that sweep planned.
VIDEO_STEPS = 300  # steps in all, the episodes starting again as they end (OAC's end early)
VIDEO_EPISODES = 100  # a cap on episodes that VIDEO_STEPS reaches first
VIDEO_FPS = 20  # Ant-v5's real time (a step is 0.05 s): 15 s
VIDEO_SIZE = "320x240"  # each run's panel


# C2's margin on Ant as the bounds of the ratios that do not matter: a fall or a rise by a tenth
RATIO_MARGIN = (NO_FALL_RATIO, 1 / NO_FALL_RATIO)


def corner_effects(
    runs: pd.DataFrame, pooled_over: list[float] | None = None
) -> dict[tuple[str, float | None], inference.GridEffect]:
    """Per (strategy, beta_UB), and pooled over the beta_UB rows `pooled_over` (key None; every
    row run where None), the delta effect from delta 1 to delta 1000 (inference.grid_effect:
    difference and ratio, paired by seed where the cells ran the same seeds)."""
    out = {}
    for alg in STRATEGIES:
        mine = runs[(runs["algorithm"] == alg) & runs["delta"].isin(CORNERS)]
        pooled = mine if pooled_over is None else mine[mine["beta_ub"].isin(pooled_over)]
        out[(alg, None)] = inference.grid_effect(pooled, ["beta_ub", "delta"], small=CORNERS[:1], large=CORNERS[1:])
        for b in sorted(mine["beta_ub"].unique()):
            part = mine[mine["beta_ub"] == b]
            out[(alg, b)] = inference.grid_effect(part, ["delta"], small=CORNERS[:1], large=CORNERS[1:])
    return out


def share_of_sac(cell: pd.DataFrame, sac: pd.DataFrame) -> inference.Effect:
    """A cell's mean score over SAC's (Fieller's interval), paired by seed where both ran the
    same seeds."""
    if sorted(cell["seed"]) == sorted(sac["seed"]) and cell["seed"].is_unique:
        x, y = cell.sort_values("seed")["score"], sac.sort_values("seed")["score"]
        return inference.ratio(x, y, paired=True)
    return inference.ratio(cell["score"], sac["score"], paired=False)


def sac_runs(study: Study, key: str = KEY) -> tuple[pd.DataFrame, str]:
    """Plain SAC at a corners sweep's preset, and where its runs come from: the sweep's own SAC
    runs where it plans any, else the first calibration's runs of its chosen candidate
    (ant_calibration.ant_choice), the preset the first corners ran at (they plan no SAC run)."""
    own = (study.runs(key, algorithm="sac"), f"the {SWEEPS[key]} sweep")
    calibration = study.runs(CALIBRATION)
    if (study.plan(key)["algorithm"] == "sac").any() or calibration.empty:
        return own
    choice = ant_choice(ant_frontier(calibration, study.plan(CALIBRATION)))
    if choice is None:
        return own
    chosen = choice[0]
    return calibration.loc[chosen["members"]], f"the calibration's runs of its chosen candidate ({chosen['candidate']})"


def _thesis_cells(study: Study) -> pd.Series:
    t = study.thesis.runs
    t = t[
        (t["env"] == "ant") & t["algorithm"].isin(STRATEGIES) & t["beta_ub"].isin(BETA_UBS) & t["delta"].isin(CORNERS)
    ]
    return t.groupby(["algorithm", "beta_ub", "delta"])["score"].mean()


def _cell_runs(runs: pd.DataFrame, alg: str, beta: float, delta: float) -> pd.DataFrame:
    return runs[(runs["algorithm"] == alg) & (runs["beta_ub"] == beta) & (runs["delta"] == delta)]


def _cell(runs: pd.DataFrame, alg: str, beta: float, delta: float) -> pd.Series:
    return _cell_runs(runs, alg, beta, delta).sort_values("seed")["score"]


def _row_runs(runs: pd.DataFrame, beta: float, algorithms: tuple[str, ...] = STRATEGIES) -> int:
    """How many corner runs of `algorithms` (OAC's and NGOAC's) `runs` holds in one beta_UB row:
    of a sweep's plan (study.sweeps[key].runs, finished or not) or of its finished runs."""
    return int((runs["algorithm"].isin(algorithms) & (runs["beta_ub"] == beta) & runs["delta"].isin(CORNERS)).sum())


def pooled_rows(study: Study, key: str = KEY) -> list[float]:
    """The beta_UB rows C2's ratios pool: those whose planned OAC and NGOAC corner runs have all
    finished, so that a row still running (a block added later) neither unbalances the pooled
    means nor, at one seed a cell, leaves them without an interval; where no row has finished,
    every row run (the verdicts then say preliminary)."""
    planned, done = study.sweeps[key].runs, study.runs(key)
    complete = [b for b in _corner_rows(planned) if _row_runs(done, b) == _row_runs(planned, b)]
    return complete or _corner_rows(done)


def section(study: Study, doc: Doc) -> None:
    doc.add(TITLE)
    doc.add(
        "**The thesis** (Isaac Gym's Ant, 5 seeds): OAC's score collapses from δ = 1 to δ = 1000, NGOAC's does "
        "not. Its reward is not Gymnasium's Ant-v5 reward, which ours uses (1 a step for staying healthy, minus "
        "the control cost, plus the forward velocity), so the comparison is in relative terms: each strategy's "
        "score at δ = 1000 over its score at δ = 1, and each cell as a share of plain SAC's score at the same "
        f"preset. An action at the bounds of all 8 dimensions costs {fmt(ANT_COST_AT_BOUNDS, 0)} a step against the "
        "1 for staying healthy, so a policy that flails there scores below zero, and so does a ratio whose δ = 1000 "
        "score did. Intervals are 95%: Student-t over seeds for a mean; for a ratio or a difference of two cells "
        "that ran the same seeds, paired by seed (Fieller's interval for a ratio, Student-t for a difference), "
        "else unpaired.\n"
    )
    runs = study.runs(KEY)
    sac_frame, sac_source = sac_runs(study)
    sac_mean, sac_said = _sac_scores(sac_frame)
    early = regime(sac_mean) == NOT_STANDING
    if runs.empty:
        doc.add(
            f"No run of the {SWEEPS[KEY]} sweep has finished yet (`sweeps/reproduction/{SWEEPS[KEY]}.toml`): "
            "the thesis's cells alone.\n"
        )
    else:
        doc.add(
            f"**Plain SAC** at the same preset ({sac_source}): {sac_said}; standing still is "
            f"~{fmt(ANT_STANDING, 0)}, walking ≥ {fmt(ANT_WALKING, 0)}."
            + (
                " **Early learning:** SAC has not learned to stand at this preset, so what follows is about "
                "early learning only."
                if early
                else ""
            )
            + "\n"
        )
    rows = pooled_rows(study)
    effects = corner_effects(runs, rows)
    doc.add(
        "**The corners** (measured: mean ± standard deviation over seeds (n); ratio δ 1000 / δ 1 and difference "
        "δ 1000 − δ 1 [95% CI]; share of SAC's mean score [95% CI]):\n"
    )
    table, left_out = corners_table(study, KEY, sac_frame, effects)
    doc.add(table)
    if runs.empty:
        for claim in ("C2 (Ant)", "C3 (Ant)"):
            doc.verdict(
                claim,
                "not measured",
                f"The {SWEEPS[KEY]} sweep has no finished runs yet"
                + (f"; the early-learning corners ({SWEEPS[EARLY]}) carry no verdict." if EARLY in SWEEPS else "."),
                named=True,
            )
        if EARLY in SWEEPS:
            _early_regime(study, sac_mean, rows, doc)
        return
    if left_out:
        doc.add(
            f"Left out: {', '.join(left_out)}: not in the sweep, whose budget ran the thesis's strongest cell, "
            "β_UB 16, first.\n"
        )
    _bounds(runs, sac_frame, doc)
    res = study.sweeps[KEY]
    for b in sorted(BETA_UBS, reverse=True):  # the strongest row, beta_UB 16, first
        if not runs[runs["beta_ub"] == b].empty:
            doc.figure(
                lambda b=b: corner_curves(runs, res.metrics, b),
                f"ant-curves-beta{fmt_value(b)}",
                f"Evaluation return of OAC and NGOAC on Ant at δ 1 and δ 1000, β_UB = {fmt_value(b)}, over "
                "environment steps (mean and 95% bootstrap band over seeds), the standing and walking bars dashed",
            )
        for alg in STRATEGIES:
            sel = runs[(runs["algorithm"] == alg) & (runs["beta_ub"] == b)]
            if sel.empty:
                continue
            doc.figure(
                lambda sel=sel, alg=alg, b=b: figures.plot_histograms(
                    sel, res.histograms, "delta", algorithm=alg, env="ant", beta_ub=b, epoch="all"
                ),
                f"ant-histograms-{alg}-beta{fmt_value(b)}",
                f"Action histograms of {algorithm_name(alg)} on Ant, β_UB = {fmt_value(b)}, all 8 action "
                "dimensions, seeds and evaluations pooled",
            )
    _video(study, runs, doc)
    _verdicts(study, runs, effects, rows, early, sac_mean, doc)
    if EARLY in SWEEPS:
        _early_regime(study, sac_mean, rows, doc)


def corners_table(
    study: Study, key: str, sac_frame: pd.DataFrame, effects: dict[tuple[str, float | None], inference.GridEffect]
) -> tuple[str, list[str]]:
    """The corners of one sweep beside the thesis's cells (a row per strategy and beta_UB), and
    the rows its plan leaves out."""
    runs, thesis = study.runs(key), _thesis_cells(study)
    rows, left_out = [], []
    for alg in STRATEGIES:
        for b in BETA_UBS:
            small, large = (_cell(runs, alg, b, d) for d in CORNERS)
            th_small, th_large = (thesis.get((alg, b, d)) for d in CORNERS)
            name = f"{algorithm_name(alg)}, β_UB {fmt_value(b)}"
            if not runs.empty and not _row_runs(study.sweeps[key].runs, b, (alg,)):
                left_out.append(name)
            eff = effects.get((alg, b))
            rows.append(
                [
                    name,
                    fmt(th_small),
                    fmt(th_large),
                    fmt(th_large / th_small, 2) if th_small else "–",
                    _mean_sd(small),
                    _mean_sd(large),
                    "–" if eff is None else fmt_effect(eff.ratio, 2),
                    "–" if eff is None else fmt_effect(eff.difference, 0),
                    "–" if eff is None else ("paired" if eff.difference.paired else "unpaired"),
                    fmt_effect(share_of_sac(_cell_runs(runs, alg, b, CORNERS[0]), sac_frame), 2),
                    fmt_effect(share_of_sac(_cell_runs(runs, alg, b, CORNERS[1]), sac_frame), 2),
                ]
            )
    header = [
        "cell",
        "thesis: δ 1",
        "thesis: δ 1000",
        "thesis: ratio",
        "measured: δ 1",
        "measured: δ 1000",
        "ratio [95% CI]",
        "difference [95% CI]",
        "by seed",
        "δ 1 / SAC",
        "δ 1000 / SAC",
    ]
    return markdown_table(header, rows), left_out


def _early_regime(study: Study, sac_mean: float, pooled: list[float], doc: Doc) -> None:
    """The first corners as their own table, the early-learning regime, and a sentence comparing
    each strategy's effect of delta there with its effect in the regime the verdicts rest on, over
    the beta_UB rows both ran (of the verdicts' rows, `pooled`)."""
    doc.add("### The early-learning regime: the corners where SAC does not walk\n")
    runs = study.runs(EARLY)
    if runs.empty:
        doc.add(f"No run of the {SWEEPS[EARLY]} sweep has finished.\n")
        return
    sac_frame, sac_source = sac_runs(study, EARLY)
    early_mean, sac_said = _sac_scores(sac_frame)
    early_effects = corner_effects(runs)
    doc.add(
        f"The corners first ran at the preset of Ant's first calibration (`sweeps/reproduction/{SWEEPS[EARLY]}.toml`), "
        f"where plain SAC ({sac_source}) scores {sac_said}: {regime(early_mean)} (standing still is "
        f"~{fmt(ANT_STANDING, 0)}, walking ≥ {fmt(ANT_WALKING, 0)}). They stay here as the early-learning "
        "regime, read as above; no verdict rests on them:\n"
    )
    doc.add(corners_table(study, EARLY, sac_frame, early_effects)[0])
    _bounds(runs, sac_frame, doc)
    _video(study, runs, doc, EARLY)
    walking = study.runs(KEY)
    if walking.empty:
        doc.add(f"**The two regimes** are compared once runs of the {SWEEPS[KEY]} sweep have finished.\n")
        return
    # like beside like: the effect of delta over the beta_UB rows both sweeps ran, so that a row
    # only one of them ran does not move its pooled ratio
    common = sorted(set(pooled) & set(_corner_rows(runs)))
    if not common:
        doc.add("**The two regimes** ran no β_UB row in common: they are not compared.\n")
        return
    here_effects, there_effects = (corner_effects(r, common) for r in (walking, runs))
    compared = []
    for alg in STRATEGIES:
        here, there = here_effects[(alg, None)].ratio, there_effects[(alg, None)].ratio
        compared.append(
            f"{algorithm_name(alg)}'s ratio δ 1000 / δ 1 is {fmt_effect(here, 2)} where SAC scores "
            f"{fmt(sac_mean, 0)} ({regime(sac_mean)}), against {fmt_effect(there, 2)} where it scores "
            f"{fmt(early_mean, 0)} ({regime(early_mean)}; the intervals {_overlap(here, there)})"
        )
    rows = " and ".join(fmt_value(b) for b in common)
    over = f"over the β_UB row both ran, {rows}" if len(common) == 1 else f"pooled over the β_UB rows both ran, {rows}"
    doc.add(f"**The two regimes compared** ({over}): {'; '.join(compared)}.\n")


def _corner_rows(runs: pd.DataFrame) -> list[float]:
    """The beta_UB rows in which a corners sweep ran OAC or NGOAC."""
    return sorted(runs.loc[runs["algorithm"].isin(STRATEGIES), "beta_ub"].unique())


NOT_STANDING = "not yet standing"  # the regime whose verdicts say "early learning"


def regime(sac_mean: float) -> str:
    """What plain SAC has learned at a preset, by Ant's bars: the regime its corners are evidence
    from (a mean that is not a number, no SAC run, counts as not yet standing)."""
    if sac_mean >= ANT_WALKING:
        return "walking"
    return "standing, not walking" if sac_mean >= ANT_STANDING else NOT_STANDING


def _sac_scores(sac_frame: pd.DataFrame) -> tuple[float, str]:
    """Plain SAC's mean score, and its reading: the mean [95% CI] over its seeds, with the seeds'
    scores in seed order."""
    scores = sac_frame.sort_values("seed")["score"]
    mean, low, high = mean_interval(scores)
    return (
        mean,
        f"{fmt_ci(mean, low, high)} over {plural(len(scores), 'seed')} ({', '.join(fmt(v, 0) for v in scores) or '–'})",
    )


def _pooling(oac: inference.GridEffect, ng: inference.GridEffect, rows: list[float], study: Study) -> str:
    """How C2's two ratios were taken: pooled over the beta_UB rows `rows` (pooled_rows; a row
    still running is named with its count), paired by seed where every cell ran the same two seeds or
    more (inference.grid_effect), else unpaired."""

    def how(effect: inference.GridEffect) -> str:
        paired = "paired by seed over" if effect.ratio.paired else "unpaired, over"
        return f"{paired} {plural(effect.seeds, 'seed')}"

    each = how(oac) if how(oac) == how(ng) else f"OAC's {how(oac)}, NGOAC's {how(ng)}"
    planned, done = study.sweeps[KEY].runs, study.runs(KEY)
    running = [b for b in _corner_rows(done) if b not in rows]
    if not running:
        return f"Both pooled over the β_UB rows run, {each}"
    waits = " and ".join(
        f"the β_UB {fmt_value(b)} row ({_row_runs(done, b)} of {_row_runs(planned, b)} runs finished)" for b in running
    )
    join = "joins" if len(running) == 1 else "join"
    over = " and ".join(fmt_value(b) for b in rows)
    return f"Both pooled over the β_UB rows whose runs have all finished ({over}; {waits} {join} once all have), {each}"


def _overlap(a: inference.Effect, b: inference.Effect) -> str:
    if any(pd.isna(v) for v in (a.low, a.high, b.low, b.high)):
        return "not both measured"
    return "overlap" if a.low <= b.high and b.low <= a.high else "do not overlap"


def corner_curves(runs: pd.DataFrame, metrics: pd.DataFrame, beta_ub: float):
    """OAC's and NGOAC's evaluation return over environment steps at one beta_UB row: a panel per
    strategy, a line per corner delta (mean and band over its finished seeds), with Ant's standing
    and walking bars drawn across."""
    sel = runs[runs["algorithm"].isin(STRATEGIES) & (runs["beta_ub"] == beta_ub) & runs["delta"].isin(CORNERS)]
    fig = figures.plot_curves(
        sel, metrics, "delta", panels="algorithm", title=f"OAC and NGOAC on Ant at β_UB {fmt_value(beta_ub)}"
    )
    for axis in fig.axes:
        draw_bars(axis)
    return fig


def video_file(key: str = KEY) -> str:
    """The video's file name under the study's figures folder: the sweep's whose runs it plays."""
    return f"{SWEEPS[key]}-oac-ngoac-explore.mp4"


def video_runs(runs: pd.DataFrame, seed: int) -> list[Path] | None:
    """The run directories the video plays, OAC's then NGOAC's (delta 1000, the largest
    beta_UB, `seed`), or None until both have finished."""
    paths = []
    for alg in STRATEGIES:
        sel = _cell_runs(runs, alg, max(BETA_UBS), max(CORNERS))
        sel = sel[sel["seed"] == seed]
        if sel.empty:
            return None
        paths.append(Path(sel["path"].iloc[0]))
    return paths


def video_command(paths: list[Path], out: Path, start: Path, seed: int) -> str:
    """The `sweep video` command line that makes the video from these runs (its episodes drawn
    from `seed`, the runs' own), run in `start` (the document's folder, the checkout's root: its
    paths are relative to it, as its links)."""
    dirs = " ".join(relative(p, start) for p in paths)
    return (
        f"sweep video {dirs} --policy explore --seed {seed} --episodes {VIDEO_EPISODES} "
        f"--steps {VIDEO_STEPS} --fps {VIDEO_FPS} --size {VIDEO_SIZE} --out {relative(out, start)}"
    )


def _video(study: Study, runs: pd.DataFrame, doc: Doc, key: str = KEY) -> None:
    """The video of sweep `key`'s corners (`runs`): its link once made, else the command that makes it."""
    seed = int(study.plan(key)["seed"].min())
    paths = video_runs(runs, seed)
    if paths is None:
        doc.add(
            f"**The picture of bang-bang** (a video of both exploration policies at δ {fmt_value(max(CORNERS))}) "
            f"is made once OAC's and NGOAC's runs at seed {seed} there have finished.\n"
        )
        return
    out = doc.figures_dir / video_file(key)
    what = (
        f"OAC's exploration policy (left) and NGOAC's (right) at δ {fmt_value(max(CORNERS))}, "
        f"β_UB {fmt_value(max(BETA_UBS))}, seed {seed}, in real time for {VIDEO_STEPS} steps, an "
        "episode starting again where one ends (its torso left Ant-v5's healthy height range): each action "
        "sampled from the strategy's exploration policy against the run's final critics"
    )
    command = f"`{video_command(paths, out, doc.document.parent, seed)}`"
    if out.is_file():
        doc.add(
            f"**The picture of bang-bang:** [the video]({relative(out, doc.document.parent)}) ({what}). "
            f"Made by {command}; the two runs' policy.pt are committed for it.\n"
        )
    else:
        doc.add(f"**The picture of bang-bang** ({what}) is not made yet: {command}.\n")


def _mean_sd(scores: pd.Series) -> str:
    if scores.empty:
        return "–"
    sd = f" ± {fmt(scores.std(), 0)}" if len(scores) > 1 else ""
    return f"{fmt(scores.mean(), 0)}{sd} ({len(scores)})"


def _bounds(runs: pd.DataFrame, sac_runs: pd.DataFrame, doc: Doc) -> None:
    rows = []
    for alg in STRATEGIES:
        for b in BETA_UBS:
            cells = [_cell_runs(runs, alg, b, d)["bound_fraction"] for d in CORNERS]
            if all(c.empty for c in cells):
                continue
            rows.append(
                [f"{algorithm_name(alg)}, β_UB {fmt_value(b)}"]
                + [fmt_ci(*mean_interval(c, within=(0, 1)), d=3) for c in cells]
            )
    sac = sac_runs["bound_fraction"]
    if len(sac):
        rows.append(["SAC (its own policy)", fmt_ci(*mean_interval(sac, within=(0, 1)), d=3), ""])
    doc.add(
        f"**The share of exploration actions with |a| > {AT_BOUND}**, all 8 action dimensions (mean over "
        "training after the warm-up; mean over seeds [95% Student-t CI]):\n"
    )
    doc.add(markdown_table(["cell", "δ 1", "δ 1000"], rows))


def _verdicts(
    study: Study, runs: pd.DataFrame, effects: dict, rows: list[float], early: bool, sac_mean: float, doc: Doc
) -> None:
    partial = study.partial(KEY)
    caveat = (
        f"At early learning only (SAC's mean score {fmt(sac_mean, 0)} is below standing, ~{fmt(ANT_STANDING, 0)}): "
        if early
        else ""
    )
    label = " (early learning)" if early else ""
    oac, ng = effects[("oac", None)], effects[("ngoac", None)]
    pooling = _pooling(oac, ng, rows, study)
    if pd.isna(oac.difference.estimate) or pd.isna(ng.difference.estimate):
        doc.verdict(
            "C2 (Ant)", "not measured", "OAC and NGOAC need finished runs at δ 1 and at δ 1000.", partial, named=True
        )
    else:
        # by the one rule, on the ratio, with the margin fixed before the first Ant run
        verdict = verdict_of(
            [claim_half(oac.ratio, RATIO_MARGIN, "falls"), claim_half(ng.ratio, RATIO_MARGIN, "does not fall")]
        )
        doc.verdict(
            "C2 (Ant)",
            verdict + label,
            f"{caveat}OAC's score from δ 1 to δ 1000: {reading(oac.ratio, RATIO_MARGIN)} (ratio "
            f"{fmt_effect(oac.ratio, 2)}); NGOAC's: {reading(ng.ratio, RATIO_MARGIN)} (ratio "
            f"{fmt_effect(ng.ratio, 2)}). {pooling} (Fieller's interval); the verdict rests on the "
            f"ratio of mean scores, by the rule with a margin of a tenth ({fmt(NO_FALL_RATIO, 1)} to {fmt(1 / NO_FALL_RATIO, 2)}), fixed before the "
            "first Ant run.",
            partial,
            named=True,
        )
    shares = (
        runs[runs["algorithm"].isin(STRATEGIES)].groupby(["algorithm", "beta_ub", "delta"])["bound_fraction"].mean()
    )
    oac_shares = shares.get("oac", pd.Series(dtype=float)).groupby(level="delta").mean()
    ng_cells = shares.get("ngoac", pd.Series(dtype=float))
    if len(oac_shares) < 2 or ng_cells.empty:
        doc.verdict(
            "C3 (Ant)", "not measured", "OAC needs finished runs at δ 1 and δ 1000, and NGOAC one.", partial, named=True
        )
        return
    doc.verdict(
        "C3 (Ant)",
        bound_verdict(oac_shares.iloc[0], oac_shares.iloc[-1], ng_cells.max()) + label,
        f"{caveat}OAC's share of exploration actions at the bounds goes from {fmt(oac_shares.iloc[0], 3)} at δ 1 to "
        f"{fmt(oac_shares.iloc[-1], 3)} at δ 1000; NGOAC's is at most {fmt(ng_cells.max(), 3)} in any cell. The "
        f"verdict rests on that share (|a| > {AT_BOUND}, all 8 action dimensions), by the same rule as on Cartpole.",
        partial,
        named=True,
    )
