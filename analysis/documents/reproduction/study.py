"""The reproduction study's data and what its sections share: its folders and constants,
Study (the finished runs of its sweeps, with the numbers the sections read per run), and the
helpers more than one section uses. It imports none of the sections.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from agents.schema import RunFileError

from ... import tables
from ..document import ROOT, Doc
from ... import inference, stats
from ...inference import identical_runs
from ...intervals import BOOTSTRAP_REPS, SEED
from ...load import NotAResultsFolder, Results, load
from ...names import fmt_value
from ...thesis import THESIS_DIR

RESULTS_DIR = ROOT / "results" / "reproduction"
DOCUMENT = ROOT / "REPRODUCTION.md"
FIGURES = "figures"  # under the results folder
SWEEPS = dict(
    calibration="calibration",
    ant_calibration="ant-calibration",
    ant_walk="ant-walk-calibration",  # where SAC walks (issue 33)
    grid="c2-grid-study2",  # rerun at study2 on fresh seeds (issue 32); c2-grid stays committed
    benchmark="c4-benchmark-study2",  # rerun at study2 on fresh seeds (issue 32); c4-benchmark stays committed
    replay="c5-replay-study2",  # likewise; c5-replay stays committed
    beta_max="ngoac-beta-max-study2",  # likewise; ngoac-beta-max stays committed
    ant="ant-walk-corners",  # at study3, where SAC walks (issue 33)
    ant_early="ant-corners",  # the first corners, at study: the early-learning regime
    humanoid="humanoid-geometry",
    falls="sac-falls",
    candidates="baseline-candidates",
    confirmation="baseline-confirmation",
)
TOY = "toy"
# the baseline confirmed on fresh seeds (issue 32; agents/config.py's PRESETS): the preset the
# evidence sweeps are rerun at, on seeds that chose nothing
CONFIRMED_PRESET = "study2"

SOLVED = tables.CARTPOLE_SOLVED  # the evaluation return that counts as solved (the bar)
# The range of a Cartpole score (erratum 6): a step pays at most 1 (499 an episode), an episode
# that fails at once -2. inference.bounded_interval uses it, and refuses a score outside it.
CARTPOLE_RANGE = (-2.0, 499.0)
# Gymnasium's Ant-v5: 1 a step for staying healthy (1000 steps an episode) minus the control
# cost, plus the forward velocity: ~1000 is standing still without flailing, >= 2000 walking.
ANT_STANDING = 1000.0
ANT_WALKING = 2000.0
# Its control cost (ctrl_cost_weight 0.5 times |a|^2) for an action at the bounds of all 8 dimensions:
# a policy flailing there pays up to 4 a step against the 1 for staying healthy.
ANT_COST_AT_BOUNDS = 0.5 * 8
AT_BOUND = 0.95  # agents.schema.BOUND_THRESHOLD, restated for the text
DIAGNOSTICS = ("bound_fraction", "binding_fraction", "kl", "ls_step", "mean_shift")
PER_RUN = ("auc", "solved_at", "wall", "twin_of") + DIAGNOSTICS  # what Study adds to a run's row

# The margins of the claims (inference.judge, and claim_half on a claim's side), fixed before the
# rerun at the `study` preset (issue 18, in its note of 2026-12-18): C2 says OAC's score falls and
# NGOAC's does not fall for large delta, C5 that the online fraction brings no gain.
NO_FALL_SCORE = 50.0  # C2: a fall of NGOAC's mean score by 50 points (of 499) or more would matter
NO_GAIN_P = 0.65  # C5: a probability of improvement above 0.65 would be a gain that matters
# C2 on Ant, in relative terms (its rewards differ from the thesis's): NGOAC's score at large delta
# as a share of its score at small delta; a fall by a tenth or more would matter (Cartpole's
# margin is 50 of 499 points, the same size). Fixed before the first Ant run (2026-12-20).
NO_FALL_RATIO = 0.9

# C3's reading of the share of exploration actions at the bounds (AT_BOUND), the same on every
# environment: a strategy turns bang-bang where its share at the largest delta is above
# BANG_BANG_SHARE and BANG_BANG_RISE times its share at the smallest; it stays inside where its
# share is below INSIDE_SHARE in every cell.
BANG_BANG_SHARE = 0.5
BANG_BANG_RISE = 5.0
INSIDE_SHARE = 0.25


# ----------------------------------------------------------------------------- data
def _where(runs: pd.DataFrame, where: dict) -> pd.DataFrame:
    for col, value in where.items():
        runs = runs[runs[col].isin(value)] if isinstance(value, (list, tuple)) else runs[runs[col] == value]
    return runs


@dataclass
class Study:
    """The study's results, one Results per sweep (None where a sweep has no run yet)."""

    path: Path
    sweeps: dict[str, Results | None]
    thesis: Results
    toy: pd.DataFrame | None
    per_run: pd.DataFrame = field(default=None, repr=False)

    @classmethod
    def load(cls, path: Path, thesis: Path = THESIS_DIR) -> "Study":
        path = Path(path)
        if not path.is_dir():
            raise NotAResultsFolder(f"{path}: no such results folder (run the sweeps of sweeps/reproduction/ first)")
        sweeps = {}
        for key, name in SWEEPS.items():
            folder = path / name
            sweeps[key] = load(folder) if folder.is_dir() else None
        toy_csv = path / TOY / "toy.csv"
        study = cls(path, sweeps, load(thesis), pd.read_csv(toy_csv) if toy_csv.is_file() else None)
        study.per_run = study._per_run()
        return study

    def partial(self, *keys: str) -> str:
        """A sentence saying how much of these sweeps has finished, if not all of it."""
        missing, unrun = [], []
        for key in keys:
            res = self.sweeps.get(key)
            planned = 0 if res is None else len(res.runs)
            done = len(self.runs(key))
            if not done:
                unrun.append(SWEEPS[key])
            elif done < planned:
                missing.append(f"{done} of {planned} runs of {SWEEPS[key]}")
        said = [f"only {', '.join(missing)} have finished"] if missing else []
        said += [f"{' and '.join(unrun)} {'has' if len(unrun) == 1 else 'have'} no finished runs yet"] if unrun else []
        return f" Preliminary: {'; '.join(said)}." if said else ""

    def runs(self, key: str, **where) -> pd.DataFrame:
        """The finished, scored runs of one sweep (with their exploration diagnostics)."""
        res = self.sweeps.get(key)
        if res is None:
            return self.per_run.iloc[0:0]
        return _where(self.per_run[self.per_run["sweep"] == SWEEPS[key]], where)

    def plan(self, key: str, **where) -> pd.DataFrame:
        """Every run of one sweep's plan, finished or not (its configs, no diagnostics): what a
        table counts its cells' planned seeds from."""
        res = self.sweeps.get(key)
        return self.per_run.iloc[0:0] if res is None else _where(res.runs, where)

    def _per_run(self) -> pd.DataFrame:
        """One row per finished run of every sweep: the run's columns, `auc` (the mean of all its
        evaluations), `solved_at` (env steps of its first evaluation >= SOLVED; NaN if never),
        `wall` (its training seconds), `twin_of` (the first run of its sweep whose metrics are
        identical: itself if none; inference.identical_runs) and its exploration diagnostics
        after the warm-up."""
        frames = []
        for res in self.sweeps.values():
            if res is None:
                continue
            runs = res.runs[(res.runs["status"] == "finished") & res.runs["score"].notna()]
            if runs.empty:
                continue
            m = res.metrics[res.metrics["run"].isin(list(runs["run"]))]
            m = m.assign(run=m["run"].astype(str))
            evals = m.dropna(subset=["eval_return"])
            solved = evals[evals["eval_return"] >= SOLVED].groupby("run")["env_steps"].min()
            explore = m.dropna(subset=["kl"]).groupby("run")[list(DIAGNOSTICS)].mean()
            extra = pd.DataFrame(
                {
                    "auc": evals.groupby("run")["eval_return"].mean(),
                    "solved_at": solved,
                    "wall": m.groupby("run")["wall_seconds"].max(),
                    "twin_of": identical_runs(m),
                }
            ).join(explore)
            frames.append(runs.join(extra, on="run"))
        if not frames:
            raise RunFileError(
                f"{self.path}: no finished runs in any of the study's sweeps ({', '.join(SWEEPS.values())})"
            )
        return pd.concat(frames, ignore_index=True)


# ----------------------------------------------------------------------------- shared by sections
def open_claim(study: Study, doc: Doc, claim: str, key: str, title: str, thesis: str) -> pd.DataFrame | None:
    """Open a claim's section: its title and what the thesis shows; the finished runs of the
    sweep `key` it is measured on, or None (and the verdict "not measured") if there are none."""
    doc.add(title)
    doc.add(thesis)
    runs = study.runs(key)
    if runs.empty:
        doc.verdict(claim, "not measured", f"The {SWEEPS[key]} sweep has no finished runs yet.")
        return None
    return runs


def bound_verdict(oac_smallest_delta: float, oac_largest_delta: float, ngoac_worst_cell: float) -> str:
    """C3's verdict, by one rule on every environment, from shares of exploration actions at
    the bounds: OAC's at its smallest and largest delta (it should turn bang-bang) and
    NGOAC's in its worst cell (it should stay inside everywhere)."""
    oac_bang = oac_largest_delta > BANG_BANG_SHARE and oac_largest_delta > BANG_BANG_RISE * max(
        oac_smallest_delta, 1e-3
    )
    return verdict_of(["yes" if oac_bang else "no", "yes" if ngoac_worst_cell < INSIDE_SHARE else "no"])


def bootstrap_effect(func, x, y, null: float = 0.0) -> inference.Effect:
    """func(x, y) (stats.iqm_difference, stats.probability_of_improvement) with its 95 % and
    90 % stratified bootstrap intervals (stats.interval_estimates: x and y resampled on their
    own), as an Effect the one rule can judge."""
    at = {
        c: stats.interval_estimates({"e": (x, y)}, func, reps=BOOTSTRAP_REPS, seed=SEED, confidence=c).loc["e"]
        for c in (0.95, 0.90)
    }
    return inference.Effect(
        float(at[0.95]["estimate"]),
        float(at[0.95]["low"]),
        float(at[0.95]["high"]),
        float(at[0.90]["low"]),
        float(at[0.90]["high"]),
        int(min(len(x), len(y))),
        False,
        "stratified bootstrap",
        null,
    )


def reading(effect: inference.Effect, margin) -> str:
    """An effect judged by the one rule (inference.judge) against its margin, in words."""
    label = inference.judge(effect, margin)
    if label == inference.MATTERS:
        return f"{inference.direction(effect)} by more than the margin"
    if label == inference.SMALL:
        return f"{inference.direction(effect)} by less than the margin"
    return "no change that matters" if label == inference.NONE else "inconclusive"


def claim_half(effect: inference.Effect, margin, claim: str) -> str:
    """One half of a claim, "yes", "no" or "open" (verdict_of), from its effect by the one rule
    (inference.judge) read on the claim's side of the margin: "falls" / "rises" is shown by an
    interval all beyond the margin that way, refuted where the 90 % interval rules out such an
    effect (the one-sided test of the equivalence rule); "does not fall" / "does not rise" the
    other way round: held where the 90 % interval rules out a fall (rise) that matters, refuted
    by a 95 % interval all beyond the margin. A fall smaller than the margin holds "does not fall"."""
    if claim not in ("falls", "rises", "does not fall", "does not rise"):
        raise ValueError(f"claim_half: unknown claim {claim!r}")
    lo, hi = inference.margin_bounds(effect, margin)
    if any(pd.isna(v) for v in (effect.low, effect.high, effect.low90, effect.high90)):
        return "open"
    fell, rose = effect.high < lo, effect.low > hi  # beyond the margin, at 95 %
    no_fall, no_rise = effect.low90 > lo, effect.high90 < hi  # the one-sided tests at 5 %
    shown, ruled_out = {
        "falls": (fell, no_fall),
        "rises": (rose, no_rise),
        "does not fall": (no_fall, fell),
        "does not rise": (no_rise, rose),
    }[claim]
    return "yes" if shown else "no" if ruled_out else "open"


def units(runs: pd.DataFrame, effect: inference.GridEffect | None = None) -> str:
    """The units behind a table's effect: its seeds, and how many of the runs are distinct
    (identical runs under other names count once; Study's twin_of)."""
    seeds = effect.seeds if effect is not None else runs["seed"].nunique()
    distinct = runs["twin_of"].nunique() if "twin_of" in runs else len(runs)
    return f"{seeds} seeds, {distinct} of {len(runs)} runs distinct" if distinct < len(runs) else f"{seeds} seeds"


def verdict_of(parts: list[str]) -> str:
    """A claim's verdict from its parts, each "yes" (the data show it), "no" (they refute it) or
    "open" (the intervals cannot tell): reproduced if all show it, partly reproduced if some do,
    not reproduced if none does and one is refuted, else inconclusive."""
    if parts and all(p == "yes" for p in parts):
        return "reproduced"
    if "yes" in parts:
        return "partly reproduced"
    return "not reproduced" if "no" in parts else "inconclusive"


def beta_max_runs(study: Study, planned: bool = False) -> pd.DataFrame:
    """NGOAC at every beta_UB of the beta-max sweep, with beta_max = 1 from the grid and the
    lifted caps from the sweep; `setting` names the (beta_UB, beta_max) pair, in order. The
    grid's rows come only at the sweep's preset (a rerun moves one sweep at a time): see
    preset_gap. Finished runs, or with `planned` every run of both plans."""
    runs = study.plan if planned else study.runs
    lifted = runs("beta_max")
    if lifted.empty:
        return lifted.assign(setting=pd.Series(dtype=str))
    capped = runs("grid", algorithm="ngoac", beta_ub=sorted(lifted["beta_ub"].unique()))
    capped = capped[capped["preset"].isin(lifted["preset"].unique())]
    both = pd.concat([capped, lifted], ignore_index=True).sort_values(["beta_ub", "beta_max", "delta"], kind="stable")
    return both.assign(
        setting=[f"β_UB {fmt_value(b)}, β_max {fmt_value(m)}" for b, m in zip(both["beta_ub"], both["beta_max"])]
    )


def preset_gap(study: Study, key: str, other: str) -> str:
    """A sentence saying that sweep `key`'s runs were made at another preset than sweep
    `other`'s (so a section does not set them side by side), or "" where the presets agree."""
    a, b = (sorted(study.runs(k)["preset"].unique()) for k in (key, other))
    if not a or not b or a == b:
        return ""
    names = (", ".join(f"`{p}`" for p in ps) for ps in (a, b))
    return f"{SWEEPS[key]}'s runs were made at the {next(names)} preset, {SWEEPS[other]}'s at {next(names)}"


def seed_ranges(seeds) -> str:
    """Sorted seeds as ranges: 0-4, 100-103, 7."""
    seeds, out = sorted(int(s) for s in seeds), []
    for s in seeds:
        if out and s == out[-1][1] + 1:
            out[-1][1] = s
        else:
            out.append([s, s])
    return ", ".join(f"{a}-{b}" if b > a else str(a) for a, b in out) or "–"
