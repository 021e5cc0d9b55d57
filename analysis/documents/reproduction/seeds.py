"""REPRODUCTION.md's account of seeds (issue 32, item 4): which sweeps' seeds chose a setting (a
preset, a candidate) and which made the evidence of a claim, and where an evidence sweep ran seeds
that a choosing sweep of the same environment ran too. Seeds that chose never serve as the
evidence made with what they chose; until a shared sweep is rerun on disjoint seeds, the table
says so."""

from __future__ import annotations

from ..document import Doc, markdown_table
from ...names import env_name
from .study import SWEEPS, Study, seed_ranges

# the sweeps whose runs chose something (a preset, a candidate), diagnosed or confirmed, with that
# role, and those whose runs are a claim's evidence (changes.CLAIM_SWEEPS); in the document's order
ROLE = dict(
    calibration="chose",
    falls="diagnosed",
    candidates="chose",
    confirmation="confirmed",
    ant_calibration="chose",
    ant_walk="chose",
)
CHOOSING = tuple(ROLE)
EVIDENCE = ("grid", "beta_max", "benchmark", "replay", "ant", "humanoid")
# the sweeps shown beside the evidence with no verdict resting on them, with their role
SHOWN = dict(ant_early="early-learning table, no verdict")


def planned_seeds(study: Study) -> dict[str, dict[str, set[int]]]:
    """Per sweep (CHOOSING, EVIDENCE and SHOWN keys with planned runs), per environment, its seeds."""
    seeds = {}
    for key in CHOOSING + EVIDENCE + tuple(SHOWN):
        planned = study.plan(key)
        if not planned.empty:
            seeds[key] = {env: set(int(s) for s in part["seed"]) for env, part in planned.groupby("env")}
    return seeds


def shared_with_choosing(study: Study) -> dict[str, dict[str, set[int]]]:
    """Per evidence sweep, per environment, the seeds it shares with a sweep of that environment that
    chose, diagnosed or confirmed a setting (only those that share any): what must be empty
    before a claim rests on the sweep alone (tests/test_reproduction.py holds it so for the reruns)."""
    seeds, out = planned_seeds(study), {}
    for key in EVIDENCE:
        for env, mine in seeds.get(key, {}).items():
            common = set().union(*(seeds[k].get(env, set()) & mine for k in CHOOSING if k in seeds))
            if common:
                out.setdefault(key, {})[env] = common
    return out


def section(study: Study, doc: Doc) -> None:
    seeds = planned_seeds(study)
    if not seeds:
        return
    rows, shared_evidence = [], []
    for key, by_env in seeds.items():
        role = ROLE.get(key) or SHOWN.get(key, "evidence")
        for env, mine in sorted(by_env.items()):
            others = [k for k in CHOOSING if k != key and k in seeds and seeds[k].get(env, set()) & mine]
            shared = [f"`{SWEEPS[k]}` ({seed_ranges(seeds[k][env] & mine)})" for k in others]
            if role == "evidence" and shared:
                shared_evidence.append(f"`{SWEEPS[key]}`")
            rows.append([f"`{SWEEPS[key]}`", env_name(env), role, seed_ranges(mine), "; ".join(shared) or "none"])
    doc.add("### Which seeds chose, and which made the evidence\n")
    doc.add(
        "Per sweep and environment, its seeds, and the seeds it shares with a sweep of the same environment that "
        "chose, diagnosed or confirmed a setting (a run's seed fixes its initial networks and its environments' "
        "draws):\n"
    )
    doc.add(
        markdown_table(["sweep", "environment", "role", "seeds", "seeds shared with a sweep that chose, ..."], rows)
    )
    doc.add(
        (
            f"Evidence sweeps that share seeds with a sweep that chose: {', '.join(shared_evidence)}. Until they are "
            "rerun on seeds disjoint from every seed that chose (Cartpole's at `study2`: issue 32, item 4; Ant's at "
            "the preset of a new calibration: issue 33), their claims rest in part on seeds that chose the preset "
            "they ran at.\n"
        )
        if shared_evidence
        else "No evidence sweep shares a seed with a sweep that chose.\n"
    )
