"""REPRODUCTION.md's "What changed": the verdicts of the document's last version before the
rerun at the `study` preset, of its last version before the inference rules of issue 31
(paired effects, small-n intervals, the effect/equivalence rule, identical runs counted once),
and of its last version before the evidence was rerun at `study2` on seeds that chose nothing
(issue 32), beside today's, claim by claim, and why each changed.

The earlier verdicts are data like any other: PREVIOUS, RULES_PREVIOUS and FRESH_PREVIOUS (CSVs
in the study's folder) hold the verdicts' table of REPRODUCTION.md at PREVIOUS_COMMIT,
RULES_COMMIT and FRESH_COMMIT, as verdict_table reads it from that document
(tests/test_reproduction.py checks the files against `git show`):

    git show <PREVIOUS_COMMIT>:REPRODUCTION.md > old.md   # then verdict_table(old.md's text)
"""

from __future__ import annotations

import re

import pandas as pd

from ..document import Doc, markdown_table
from .seeds import shared_with_choosing
from .study import CONFIRMED_PRESET, NO_GAIN_P, SWEEPS, Study

PREVIOUS = "verdicts-grid-preset.csv"  # in the study's folder
PREVIOUS_COMMIT = "c41339f"  # the last version of REPRODUCTION.md before the rerun
PREVIOUS_PRESET = "grid"
RULES_PREVIOUS = "verdicts-before-inference-rules.csv"  # in the study's folder
RULES_COMMIT = "c015885"  # the last version of REPRODUCTION.md before the inference rules
RULES = "paired by seed, Student-t, Fieller's and DKW intervals, the effect/equivalence rule"
FRESH_PREVIOUS = "verdicts-before-fresh-seeds.csv"  # in the study's folder
FRESH_COMMIT = "1b7ab1a"  # the last version of REPRODUCTION.md before the rerun on fresh seeds
FRESH_PRESET = CONFIRMED_PRESET  # the baseline confirmed on fresh seeds, the evidence's rerun's preset
STUDY_PRESET = "study"  # the preset of the study the evidence was rerun from
CLAIM_SWEEPS = {
    "C1": (),
    "C2": ("grid",),
    "C3": ("grid", "beta_max"),
    "C4": ("benchmark",),
    "C5": ("replay",),
    "C2 (Ant)": ("ant",),
    "C3 (Ant)": ("ant",),
    "C3 (Humanoid)": ("humanoid",),
}


# what else changed under a claim when the rules came in, beside the rules themselves
RULE_NOTES = {
    "C2": "NGOAC's half is judged on its paired effect",
    "C5": f"no gain is held where P's 90 % interval stays below {NO_GAIN_P:g} (the rule's one-sided test)",
    "C4": "the IQM difference to SAC is tested, and a strategy whose runs reach the solved bar is not called a failure",
    "C3 (Humanoid)": "3 seeds a cell instead of 1, and the rule applied to the end of training too",
}


def verdict_table(document: str) -> pd.DataFrame:
    """The verdicts' table of a REPRODUCTION.md text: claim, verdict, in_one_line."""
    rows = re.findall(r"^\| (C\d(?: \([A-Za-z]+\))?) \| ([^|]+?) \| (.*) \|$", document, re.M)
    if not rows:
        raise ValueError("no verdicts' table (| C1 | verdict | in one line |) in the document")
    # the verdicts' table comes first; the rows of "What changed" below it name the claims again
    table = pd.DataFrame(rows, columns=["claim", "verdict", "in_one_line"])
    return table.drop_duplicates("claim", keep="first").reset_index(drop=True)


def section(study: Study, doc: Doc, verdicts: list[tuple[str, str, str]]) -> None:
    path = study.path / PREVIOUS
    if not path.is_file():
        return
    before = pd.read_csv(path).set_index("claim")
    rules_path = study.path / RULES_PREVIOUS
    ruled = pd.read_csv(rules_path).set_index("claim") if rules_path.is_file() else None
    fresh_path = study.path / FRESH_PREVIOUS
    fresh = pd.read_csv(fresh_path).set_index("claim") if fresh_path.is_file() else None
    shared = set(shared_with_choosing(study))  # the evidence sweeps that share a seed with one that chose
    rows = []
    for claim, verdict, line in verdicts:
        keys = CLAIM_SWEEPS.get(claim, ())
        found = {key: set(study.runs(key)["preset"].dropna()) for key in keys}
        known = claim in before.index
        then = before["verdict"].get(claim, "–")
        rerun = [key for key in keys if found[key] - {PREVIOUS_PRESET}]
        why = why_changed(keys, found) if known else "a claim the document did not measure then"
        same = then == verdict.removesuffix(" (preliminary)")
        if not same and not rerun and known:
            why += ", read by this version's rules (a margin for a claim of no effect)"
        data = ", ".join(f"`{SWEEPS[k]}`" for k in CLAIM_SWEEPS.get(claim, ())) or "`sweep toy`"
        change = "unchanged" if same else "changed" if known else "new"
        row = [claim, data, then]
        if ruled is not None:
            last = ruled["verdict"].get(claim, "–")
            row.append(last)
            change, why = _since_the_rules(claim, verdict, line, ruled, change, why)
        if fresh is not None:
            row.append(fresh["verdict"].get(claim, "–"))
            change, why = since_fresh_seeds(claim, verdict, keys, found, fresh, change, why, shared)
        rows.append(row + [verdict, change, why])
    doc.add("## What changed since the study at the `grid` preset\n")
    doc.add(
        f"The verdicts of this document at commit {PREVIOUS_COMMIT} (the study at the `{PREVIOUS_PRESET}` preset, "
        f"3 to 5 seeds a cell; `results/reproduction/{PREVIOUS}`)"
        + (
            f" and at commit {RULES_COMMIT}, the last before the inference rules of issue 31 "
            f"(`results/reproduction/{RULES_PREVIOUS}`),"
            if ruled is not None
            else ""
        )
        + (
            f" and at commit {FRESH_COMMIT}, the last before the evidence was rerun at `{FRESH_PRESET}` on seeds "
            f"that chose nothing (issue 32; `results/reproduction/{FRESH_PREVIOUS}`),"
            if fresh is not None
            else ""
        )
        + f" beside today's. A claim's data is rerun at the confirmed `{FRESH_PRESET}` preset on fresh seeds when "
        "its sweeps' runs are; until then it rests on the runs at `study`, on seeds that chose.\n"
    )
    header = ["claim", "its data", "at `grid`"] + (["before the rules"] if ruled is not None else [])
    header += ["on the seeds that chose"] if fresh is not None else []
    doc.add(markdown_table(header + ["now", "", "why"], rows))


def _since_the_rules(claim: str, verdict: str, line: str, ruled: pd.DataFrame, change: str, why: str):
    """The change column and the why of a claim against its verdict before the inference rules
    (`ruled`, RULES_PREVIOUS): changed by them, the same verdict read anew (its one line before
    them given), or as it was (the change since the `grid` preset, `change` and `why`, stands)."""
    if claim not in ruled.index:
        return "new", "a claim the document did not measure then"
    last = ruled.loc[claim]
    rules = f"the rules of issue 31 ({RULES})" + (f"; {more}" if (more := RULE_NOTES.get(claim)) else "")
    if last["verdict"].removesuffix(" (preliminary)") != verdict.removesuffix(" (preliminary)"):
        return "changed", f"read by {rules}"
    if last["in_one_line"] != line.split(". ")[0].rstrip(".") + ".":
        return "unchanged", f"the same verdict, its parts read anew by {rules}; before them: {last['in_one_line']}"
    return (
        ("unchanged", "as before the rules; the `grid` study did not measure it") if change == "new" else (change, why)
    )


def since_fresh_seeds(claim, verdict, keys, found, fresh, change, why, shared):
    """The change column and the why of a claim against its verdict before the rerun on fresh seeds
    (`fresh`, FRESH_PREVIOUS): rerun (all its sweeps, or which of them) at a preset after `study`'s
    (FRESH_PRESET; Ant's at study3, where SAC walks), its rerun not yet finished, still to be rerun
    (a sweep of it in `shared`: it shares seeds with one that chose), or never in need of it
    (`found`: the presets of each sweep's finished runs; `change`, `why`: the change before)."""
    if claim not in fresh.index:
        return "new", "a claim the document did not measure then"
    same = fresh.loc[claim, "verdict"].removesuffix(" (preliminary)") == verdict.removesuffix(" (preliminary)")
    rerun = [key for key in keys if found[key] - {STUDY_PRESET}]
    if not rerun:
        unrun = [key for key in keys if not found[key]]
        if unrun:
            return ("unchanged" if same else "changed"), "; ".join(
                f"`{SWEEPS[key]}` has no finished runs yet" for key in unrun
            )
        if not same:
            return "changed", "the same runs, read by this version"
        if not keys:
            return change, why
        if not set(keys) & shared:
            return "unchanged", f"the same runs (no seed of theirs chose a setting); the change before: {why}"
        return "unchanged", f"its sweeps not yet rerun on fresh seeds; the change before: {why}"
    left = [f"`{SWEEPS[key]}` still at `{STUDY_PRESET}`, on seeds that chose" for key in keys if key not in rerun]
    presets = {key: ", ".join(f"`{p}`" for p in sorted(found[key] - {STUDY_PRESET})) for key in rerun}
    said = [
        f"rerun at {at} on seeds that chose nothing ("
        + ", ".join(f"`{SWEEPS[k]}`" for k in rerun if presets[k] == at)
        + ")"
        for at in dict.fromkeys(presets.values())
    ]
    return ("unchanged" if same else "changed"), "; ".join(said + left)


def why_changed(keys: tuple[str, ...], found: dict[str, set[str]]) -> str:
    """Why a claim's verdict may have changed: which of its sweeps were rerun at which preset,
    which are still at the earlier one, and which have no finished runs yet (`found`: the
    presets of each sweep's finished runs)."""
    if not keys:
        return "no runs (the toy example)"
    presets = {key: sorted(found[key] - {PREVIOUS_PRESET}) for key in keys}

    def state(key: str) -> str:
        if not found[key]:
            return f"`{SWEEPS[key]}` has no finished runs yet"
        if presets[key]:
            return f"`{SWEEPS[key]}` rerun at " + ", ".join(f"`{p}`" for p in presets[key])
        return f"`{SWEEPS[key]}` still at `{PREVIOUS_PRESET}`"

    if all(found[key] == {PREVIOUS_PRESET} for key in keys):
        return f"the same runs at `{PREVIOUS_PRESET}`"
    if all(presets[key] for key in keys):
        return "rerun at " + ", ".join(f"`{p}`" for p in sorted({p for key in keys for p in presets[key]}))
    return "; ".join(state(key) for key in keys)
