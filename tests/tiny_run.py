"""The tiny run the tests train (seconds on a CPU): one set of values, in the three forms
the tests write it, a RunConfig, a sweep file's [base] lines and `sweep train` flags."""

from agents.config import RunConfig, preset

# on top of the laptop preset, on cartpole
FIELDS = dict(
    num_envs=4,
    n_steps=4,
    batch_size=32,
    hidden=(32, 32),
    warmup_epochs=2,
    eval_episodes=2,
    buffer_size=2000,
    n_mc=8,
    updates_per_step=1,
    checkpoint_interval=0,
)


def config(env: str = "cartpole", **overrides) -> RunConfig:
    return preset("laptop", env, **{**FIELDS, "epochs": 8, "eval_interval": 2, **overrides})


def base_toml(**overrides) -> str:
    """The [base] table's lines (epochs and eval_interval among the overrides)."""
    values = {"preset": "laptop", "env": "cartpole", **FIELDS, **overrides}
    return "".join(f"{key} = {_toml(value)}\n" for key, value in values.items())


def flags(**overrides) -> list[str]:
    """`sweep train` flags (epochs and eval_interval among the overrides)."""
    out = []
    for key, value in {"preset": "laptop", **FIELDS, **overrides}.items():
        out.append("--" + key.rstrip("_").replace("_", "-"))
        out.extend(str(v) for v in value) if isinstance(value, (list, tuple)) else out.append(str(value))
    return out


def _toml(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return str(value)
