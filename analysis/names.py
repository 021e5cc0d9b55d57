"""How the thesis writes the names of algorithms, environments and hyperparameters."""

from __future__ import annotations

import math
import textwrap

# the strategies, in order, how the thesis names them, and the parameter each one's grid sweeps: views
# of agents.schema's registry, which also holds the plug-ins (analysis.load registers what their runs'
# config.json records of them)
from agents.schema import GRID_PARAM, STRATEGIES, STRATEGY_NAMES, parameter_description

# Which thesis table holds which grid and which best pairs: analysis.thesis's, kept importable here.
from .thesis import THESIS_BEST_PAIR_TABLES, THESIS_GRID_TABLES  # noqa: F401

# Fixed colours per strategy, so every benchmark figure uses the same ones.
ALGORITHM_COLORS = {
    "sac": "tab:blue",
    "oac": "tab:orange",
    "ngoac": "tab:green",
    "oac_reptrick": "tab:purple",
    "sac_bangbang": "tab:red",
}
ENV_NAMES = {"cartpole": "Cartpole", "ant": "Ant", "humanoid": "Humanoid"}
ENV_ORDER = tuple(ENV_NAMES)

# column -> (plain text, LaTeX, long description)
PARAMS = {
    "delta": ("δ", r"$\delta$", "KL bound δ"),
    "lambda_": ("λ", r"$\lambda$", "KL penalty λ"),
    "beta_ub": ("β_UB", r"$\beta_{UB}$", "level of optimism β_UB"),
    "online_fraction": ("α", r"$\alpha$", "online fraction α"),
    "algorithm": ("strategy", "strategy", "exploration strategy"),
}


def algorithm_name(a: str) -> str:
    return STRATEGY_NAMES.get(a, str(a))


def env_name(e: str) -> str:
    return ENV_NAMES.get(e, str(e))


def param_label(p: str, latex: bool = False) -> str:
    text, tex, _ = PARAMS.get(p, (p, p.replace("_", r"\_"), p))
    return tex if latex else text


def param_description(p: str) -> str:
    if p in PARAMS:
        return PARAMS[p][2]
    return parameter_description(p) or p  # a plug-in's parameter: as it describes itself


def default_param(algorithm: str) -> str:
    """The grid's second hyperparameter: lambda_ for OAC-RepTrick, delta otherwise."""
    return GRID_PARAM.get(algorithm, "delta")


def fmt_value(v) -> str:
    """A hyperparameter value as the thesis prints it in headers: 0.1, 1, 10, 1000, ∞."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "∞" if v > 0 else "−∞"
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def sort_key_env(e: str):
    return (ENV_ORDER.index(e) if e in ENV_ORDER else len(ENV_ORDER), str(e))


def sort_key_algorithm(a: str):
    return (STRATEGIES.index(a) if a in STRATEGIES else len(STRATEGIES), str(a))


def suptitle(fig, text: str, **kw) -> None:
    """A figure title wrapped to the figure's width."""
    width = max(40, int(fig.get_figwidth() * 12))
    lines = [textwrap.fill(line, width) for line in text.split("\n")]
    fig.suptitle("\n".join(lines), fontsize=kw.pop("fontsize", "medium"), **kw)
