"""Synthetic results folders with known scores, written with agents.schema's writers, for the
analysis tests and the notebook test. Not a test module itself.

Every finished run's evaluation returns end in five values whose mean is exactly its
target score, so the loaded `score` (mean of the last five evaluations) is known.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from agents import schema
from agents.config import preset

PARAM_OF = {"oac": "delta", "ngoac": "delta", "oac_reptrick": "lambda_"}
ACTION_DIMS = {"cartpole": 1, "ant": 2, "humanoid": 2}  # kept small; the real ones are 1, 8, 21
ENV_BASE = {"cartpole": 400.0, "ant": 3000.0, "humanoid": 2000.0}


def known_score(algorithm: str, env: str, beta_ub: float, value: float, seed: int) -> float:
    """Distinct cell means: grows with beta_ub's index, falls with log10(value); seed adds seed."""
    betas = [0, 1, 2, 4, 8, 16, 32, 64]
    bi = betas.index(int(beta_ub)) if beta_ub in betas else int(beta_ub)
    return (
        ENV_BASE.get(env, 100.0)
        + 10.0 * bi
        - 3.0 * math.log10(value)
        + float(seed)
        + (5.0 if algorithm == "ngoac" else 0.0)
    )


def run_id(cfg: dict) -> str:
    """Readable, and unique per config (a short hash of all of it)."""
    p = PARAM_OF.get(cfg["algorithm"], "delta")
    digest = hashlib.sha1(json.dumps(cfg, sort_keys=True).encode()).hexdigest()[:6]
    return (
        f"{cfg['algorithm']}_{cfg['env']}_b{cfg['beta_ub']:g}_{p.rstrip('_')}{cfg[p]:g}"
        f"_f{cfg['online_fraction']:g}_s{cfg['seed']}_{digest}"
    )


def make_config(
    algorithm="oac", env="cartpole", seed=0, beta_ub=0.0, value=1.0, epochs=30, eval_interval=5, **extra
) -> dict:
    p = PARAM_OF.get(algorithm, "delta")
    kw = {p: float(value)} if algorithm in PARAM_OF else {}
    return preset(
        "laptop",
        env,
        algorithm=algorithm,
        seed=seed,
        beta_ub=float(beta_ub),
        epochs=epochs,
        eval_interval=eval_interval,
        **kw,
        **extra,
    ).to_dict()


def eval_curve(score: float, n_evals: int) -> list[float]:
    """n_evals returns rising towards `score`; the last five average exactly `score`."""
    tail = [score - 2, score - 1, score, score + 1, score + 2]
    head = [score * (k + 1) / (n_evals - 4) for k in range(max(0, n_evals - 5))]
    return (head + tail)[-n_evals:]


def write_run(
    sweep_dir: Path,
    cfg: dict,
    *,
    score: float,
    status: str = "finished",
    epochs_done: int | None = None,
    histograms: bool = True,
    reason: str | None = None,
    rid: str | None = None,
) -> Path:
    rid = rid or run_id(cfg)
    d = Path(sweep_dir) / rid
    epochs, interval = cfg["epochs"], cfg["eval_interval"]
    done = epochs if epochs_done is None else epochs_done
    evals = eval_curve(score, epochs // interval)
    schema.write_json(
        d / schema.CONFIG,
        {
            "config": cfg,
            "run_id": rid,
            "git_commit": "0" * 40,
            "versions": {"python": "3"},
            "device": "cpu",
            "created": "2024-01-01T00:00:00",
        },
    )
    rows, hist = [], []
    steps_per_epoch = cfg["num_envs"] * cfg["n_steps"]
    dims = ACTION_DIMS.get(cfg["env"], 1)
    for e in range(1, done + 1):
        ev = evals[e // interval - 1] if e % interval == 0 else None
        rows.append(
            dict(
                epoch=e,
                env_steps=e * steps_per_epoch,
                wall_seconds=0.5 * e,
                train_return=(ev or 0.0) * 0.9,
                eval_return=ev,
                critic_loss=1.0 / e,
                actor_loss=-1.0,
                temperature=0.1,
                kl=0.01,
                mean_shift=0.1,
                ls_step=1.0,
                bound_fraction=0.0,
            )
        )
        if ev is not None and histograms:
            hist += _histogram_rows(cfg, e, dims)
    if done:
        schema.write_table(d / schema.METRICS, rows, schema.METRICS_SCHEMA)
        if histograms and hist:
            schema.write_table(d / schema.HISTOGRAMS, hist, schema.HISTOGRAM_SCHEMA)
    sc = schema.score(r["eval_return"] for r in rows)
    schema.write_json(
        d / schema.STATUS,
        {
            "status": status,
            "reason": reason,
            "traceback": None,
            "epoch": done,
            "score": sc,
            "updated": "2024-01-01T00:00:00",
        },
    )
    return d


def _histogram_rows(cfg: dict, epoch: int, dims: int) -> list[dict]:
    """Exploration actions at the bounds for OAC with a large delta (bang-bang), else bell-shaped."""
    centers = (schema.HIST_EDGES[:-1] + schema.HIST_EDGES[1:]) / 2
    bell = np.round(1000 * np.exp(-0.5 * (centers / 0.3) ** 2)).astype(int)
    bang = np.zeros(schema.HIST_BINS, int)
    bang[[0, -1]] = 5000
    bang[1:-1] = 20
    big = cfg["algorithm"] == "oac" and cfg["delta"] >= 10 and cfg["beta_ub"] > 0
    out = []
    for source in schema.HIST_SOURCES:
        counts = bang if (big and source == "exploration") else bell
        for dim in range(dims):
            out += [dict(epoch=epoch, source=source, dim=dim, bin=b, count=int(c)) for b, c in enumerate(counts)]
    return out


def make_sweep(
    root: Path,
    name: str,
    configs: Iterable[dict],
    *,
    score: Callable[[dict], float] | None = None,
    overrides: dict[str, dict] | None = None,
    histograms: bool = True,
) -> Path:
    """Write sweep.json planning `configs` and every run; overrides[run_id] = dict(status=...,
    epochs_done=..., reason=..., score=...) changes a run; status "absent" writes no run dir."""
    sweep = Path(root) / name
    configs = list(configs)
    overrides = overrides or {}
    score = score or (
        lambda c: known_score(
            c["algorithm"], c["env"], c["beta_ub"], c[PARAM_OF.get(c["algorithm"], "delta")], c["seed"]
        )
    )
    schema.write_json(
        sweep / schema.SWEEP_MANIFEST,
        {"name": name, "file": f"sweeps/{name}.toml", "runs": [{"run_id": run_id(c), "config": c} for c in configs]},
    )
    for c in configs:
        o = dict(overrides.get(run_id(c), {}))
        if o.get("status") == "absent":
            continue
        o.setdefault("score", score(c))
        write_run(sweep, c, histograms=histograms, **o)
    return sweep


def grid(
    algorithm: str, envs: Iterable[str], betas: Iterable[float], values: Iterable[float], seeds: Iterable[int], **kw
) -> list[dict]:
    return [make_config(algorithm, env, s, b, v, **kw) for env in envs for b in betas for v in values for s in seeds]


def small_results(root: Path) -> Path:
    """A results root like a small reproduction: an OAC and NGOAC delta grid and an
    OAC-RepTrick lambda grid on Cartpole and Ant, a benchmark sweep of all five strategies,
    and a prioritized-replay sweep. One OAC run failed, one is still running, one is absent."""
    root = Path(root)
    cfgs = (
        grid("oac", ["cartpole", "ant"], [0, 8], [0.1, 10], [0, 1])
        + grid("ngoac", ["cartpole", "ant"], [0, 8], [0.1, 10], [0, 1])
        + grid("oac_reptrick", ["cartpole", "ant"], [0, 8], [0.01, 10], [0, 1])
    )
    bad = {
        run_id(make_config("oac", "cartpole", 1, 8, 10)): dict(
            status="failed", reason="CUDA out of memory", epochs_done=12
        ),
        run_id(make_config("oac", "ant", 1, 0, 0.1)): dict(status="running", epochs_done=17),
        run_id(make_config("ngoac", "ant", 1, 8, 10)): dict(status="absent"),
    }
    make_sweep(root, "grid", cfgs, overrides=bad)
    bench = [
        make_config(a, "cartpole", s, 1.0, 1.0)
        for a in ("sac", "oac", "ngoac", "oac_reptrick", "sac_bangbang")
        for s in (0, 1, 2)
    ]
    make_sweep(root, "benchmark", bench, score=lambda c: {"sac_bangbang": 100.0}.get(c["algorithm"], 450.0) + c["seed"])
    replay = [make_config("oac", "cartpole", s, 1.0, 1.0, online_fraction=f) for f in (0.0, 0.5) for s in (0, 1)]
    make_sweep(root, "replay", replay, score=lambda c: 400.0 + 10 * c["online_fraction"] + c["seed"])
    return root


# ----------------------------------------------------------------------------- sensitivity and statistics
def grid_runs(
    score: Callable[[float, float, int], float],
    algorithm: str = "oac",
    env: str = "cartpole",
    betas: Iterable[float] = (0, 1, 2, 4, 8),
    values: Iterable[float] = (0.1, 1, 10, 100),
    seeds: Iterable[int] = (0, 1, 2),
):
    """A `runs` DataFrame (no files) of a finished (beta_ub x delta or lambda_) grid whose run
    scores are score(beta_ub, value, seed): for the importance and robustness tests."""
    import pandas as pd

    p = PARAM_OF.get(algorithm, "delta")
    rows = [
        dict(
            run=f"g/{algorithm}_{env}_{b:g}_{v:g}_{s}",
            status="finished",
            score=float(score(b, v, s)),
            seeds=1,
            algorithm=algorithm,
            env=env,
            seed=s,
            beta_ub=float(b),
            **{p: float(v)},
        )
        for b in betas
        for v in values
        for s in seeds
    ]
    return pd.DataFrame(rows)


def benchmark_results(
    root: Path,
    name: str = "bench",
    envs: Iterable[str] = ("cartpole", "ant"),
    algorithms: Iterable[str] = ("sac", "oac", "ngoac"),
    seeds: Iterable[int] = (0, 1, 2, 3),
    score: Callable[[dict], float] | None = None,
    epochs: int = 25,
    **kw,
) -> Path:
    """A benchmark sweep: every strategy at one setting on every environment, several seeds.
    Default scores: the environment's base, +10 per strategy in `algorithms` order, + seed."""
    algorithms = list(algorithms)
    score = score or (lambda c: ENV_BASE.get(c["env"], 100.0) + 10.0 * algorithms.index(c["algorithm"]) + c["seed"])
    cfgs = [make_config(a, e, s, 1.0, 1.0, epochs=epochs) for e in envs for a in algorithms for s in seeds]
    return make_sweep(root, name, cfgs, score=score, histograms=False, **kw)
