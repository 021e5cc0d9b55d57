"""REPRODUCTION.md's last two sections: the study's scale against the thesis's, and what the
study cost in training seconds."""

from __future__ import annotations

import pandas as pd

from ..document import Doc, fmt, markdown_table
from ...names import algorithm_name
from .study import SWEEPS, Study


# The thesis's Cartpole runs (Tables B.1 and B.2): environments, vectorized steps per epoch,
# updates per step, batch, epochs, hidden layers (rl_games' network).
THESIS_SCALE = dict(num_envs=512, n_steps=8, updates_per_step=12, batch_size=4096, epochs=1000, hidden=(512, 256))


def section(study: Study, doc: Doc) -> None:
    scale(study, doc)
    cost(study, doc)


def scale(study: Study, doc: Doc) -> None:
    doc.add("## Where the claims may depend on scale\n")
    # the Cartpole claims' runs: the grid's, at the preset they ran at (not a calibration candidate)
    r = study.runs("grid")
    if r.empty:
        return
    first = r.iloc[0]
    ours = {k: first[k] for k in THESIS_SCALE}
    presets = " and ".join(f"`{p}`" for p in sorted(r["preset"].unique()))
    hidden = tuple(ours["hidden"]) if not isinstance(ours["hidden"], str) else ours["hidden"]

    def numbers(c) -> tuple[float, float, float]:
        steps = c["epochs"] * c["n_steps"] * c["num_envs"]
        updates = c["epochs"] * c["n_steps"] * c["updates_per_step"]
        return steps, updates, updates * c["batch_size"]

    o, t = numbers(ours), numbers(THESIS_SCALE)
    uniform = all(
        r[k].astype(str).nunique() == 1
        for k in ("num_envs", "n_steps", "updates_per_step", "batch_size", "epochs", "hidden")
    )
    doc.add(
        markdown_table(
            [
                "per run",
                f"this study ({SWEEPS['grid']}, {presets} preset)" + ("" if uniform else ", first run"),
                "the thesis (Tables B.1, B.2)",
                "thesis / ours",
            ],
            [
                ["environment steps", f"{o[0]:,.0f}", f"{t[0]:,.0f}", fmt(t[0] / o[0])],
                ["gradient updates (warm-up included)", f"{o[1]:,.0f}", f"{t[1]:,.0f}", fmt(t[1] / o[1])],
                ["transitions drawn by the updates", f"{o[2]:,.0f}", f"{t[2]:,.0f}", fmt(t[2] / o[2])],
                ["hidden layers", "-".join(str(h) for h in hidden), "-".join(map(str, THESIS_SCALE["hidden"])), ""],
            ],
        )
    )
    doc.add(
        "The reward is the thesis's (Isaac Gym's Cartpole, erratum 6: at most 499 per episode here), so scores "
        "are in the same units; what differs is how much each agent learns from. The C4 claims are about "
        "learning speed, which depends on that scale most; the δ effects of C2 and C3 come from the geometry of "
        "the exploration step (OAC's shift of √(2δ) in Σ-norm), which does not.\n"
    )


def cost(study: Study, doc: Doc) -> None:
    doc.add("## What the study cost\n")
    r = study.per_run
    order = {a: i for i, a in enumerate(("sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang"))}
    rows = [
        [f"`{sweep}`", algorithm_name(a), int(w.count()), fmt(w.median()), fmt(w.max())]
        for (sweep, a), w in sorted(
            r.groupby(["sweep", "algorithm"])["wall"], key=lambda g: (g[0][0], order.get(g[0][1], 9))
        )
    ]
    doc.add(
        "Training seconds per run (one torch thread, two runs at a time on a 2-core machine), from the "
        "runs' own `wall_seconds`, per sweep (the sweeps ran on different machines: below):\n"
    )
    doc.add(markdown_table(["sweep", "strategy", "runs", "median s", "max s"], rows))
    unique = r.drop_duplicates("run_id")  # a run of two sweeps (the same config, so the same id) trained once
    doc.add(
        f"In all {len(unique)} finished runs took {fmt(unique['wall'].sum() / 3600, 2)} core-hours"
        + (f" ({len(r) - len(unique)} runs belong to two sweeps and count once)" if len(unique) < len(r) else "")
        + ".\n"
    )
    doc.add(machines(r))


def machines(runs: pd.DataFrame) -> str:
    """Which machines made the runs, per sweep, from the runs' own records (config.json's
    machine and git_commit): runs repeat bit for bit only on the same kind of CPU."""
    r = runs.assign(
        machine=[
            f"{cpu}, {int(cores)} logical cores, host `{host}`" if isinstance(cpu, str) else "not recorded"
            for cpu, cores, host in zip(runs["cpu_model"], runs["logical_cores"], runs["host"])
        ],
        commit=[c[:7] if isinstance(c, str) else "–" for c in runs["git_commit"]],
    )
    rows = [
        [f"`{sweep}`", machine, ", ".join(sorted(part["commit"].unique())), int(len(part))]
        for (sweep, machine), part in r.groupby(["sweep", "machine"], sort=True)
    ]
    return (
        "Which machine made the data, from the runs' own records (`config.json`; runs made before it recorded "
        'the machine say "not recorded"), and the commits of the code that made them:\n\n'
        + markdown_table(["sweep", "machine", "commits", "runs"], rows)
    )
