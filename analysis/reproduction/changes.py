"""REPRODUCTION.md's "What changed": the verdicts of the document's last version before the
rerun at the `study` preset beside today's, claim by claim, and why each changed.

The earlier verdicts are data like any other: PREVIOUS (a CSV in the study's folder) holds
the verdicts' table of REPRODUCTION.md at PREVIOUS_COMMIT, as verdict_table reads it from
that document (tests/test_reproduction.py checks the file against `git show`):

    git show <PREVIOUS_COMMIT>:REPRODUCTION.md > old.md   # then verdict_table(old.md's text)
"""

from __future__ import annotations

import re

import pandas as pd

from ..document import Doc, markdown_table
from .study import SWEEPS, Study

PREVIOUS = "verdicts-grid-preset.csv"  # in the study's folder
PREVIOUS_COMMIT = "c41339f"  # the last version of REPRODUCTION.md before the rerun
PREVIOUS_PRESET = "grid"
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


def verdict_table(document: str) -> pd.DataFrame:
    """The verdicts' table of a REPRODUCTION.md text: claim, verdict, in_one_line."""
    rows = re.findall(r"^\| (C\d) \| ([^|]+?) \| (.*) \|$", document, re.M)
    if not rows:
        raise ValueError("no verdicts' table (| C1 | verdict | in one line |) in the document")
    return pd.DataFrame(rows, columns=["claim", "verdict", "in_one_line"])


def section(study: Study, doc: Doc, verdicts: list[tuple[str, str, str]]) -> None:
    path = study.path / PREVIOUS
    if not path.is_file():
        return
    before = pd.read_csv(path).set_index("claim")
    rows = []
    for claim, verdict, _ in verdicts:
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
        rows.append([claim, data, then, verdict, change, why])
    doc.add("## What changed since the study at the `grid` preset\n")
    doc.add(
        f"The verdicts of this document at commit {PREVIOUS_COMMIT} (the study at the `{PREVIOUS_PRESET}` preset, "
        f"3 to 5 seeds a cell; `results/reproduction/{PREVIOUS}`) beside today's. A claim's data is rerun at the "
        "calibrated `study` preset when its sweep's runs are; until then it rests on the earlier runs.\n"
    )
    doc.add(markdown_table(["claim", "its data", "then", "now", "", "why"], rows))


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
