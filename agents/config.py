"""One typed config for one training run, the exploration strategies' part of it, and the presets.

Every hyperparameter of the thesis (Tables B.1 to B.5) is a named field of RunConfig; a sweep
file's axes and `sweep train`'s flags set these fields by name. ExplorationConfig, what the
strategies (agents.exploration) read, is built from RunConfig's exploration fields, so each of
them is declared and checked once (check_exploration). A plug-in strategy's own parameters
(agents.schema.Strategy.parameters) are fields of its runs' config too: config_type(algorithm) is
RunConfig with them added (exploration_type the same for ExplorationConfig), so they are typed,
checked, written to config.json and named in the run id as RunConfig's own fields are; the five
built-ins' runs are plain RunConfigs. resolve_config is the one place that
layers a preset under a run's values. Import-light (no torch): the launcher validates sweep
files against it without loading the training code.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from agents import schema
from agents.schema import PLUGIN_KEY, Strategy, StrategyError


class ConfigError(ValueError):
    """A config value that is unknown, of the wrong type or out of range."""


@dataclass(frozen=True)
class RunConfig:
    # ---- task
    env: str = "cartpole"  # cartpole | ant | humanoid | any Gymnasium id with a Box action space
    algorithm: str = "sac"  # the exploration strategy: a built-in (agents.schema.STRATEGIES) or a plug-in
    seed: int = 0
    preset: str = "thesis"  # the preset the other defaults came from (recorded, not re-applied)
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    compile: bool = False  # torch.compile the SAC update (same numbers up to float rounding; CPU: needs a C++ compiler)

    # ---- exploration (Tables B.3 to B.5)
    beta_ub: float = 0.0  # level of optimism beta_UB (eq. 3.6)
    delta: float = 1.0  # KL bound delta (eq. 3.5, 4.1); OAC, NGOAC; inf: no bound (not OAC; NGOAC then
    # stops at half the PD limit, exploration.PD_SHARE_WITHOUT_BOUND)
    lambda_: float = 1.0  # KL penalty lambda (eq. 5.2); OAC-RepTrick
    n_mc: int = 100  # Monte-Carlo samples (NGOAC, OAC-RepTrick)
    n_bs: int = 1000  # max bracketing-search iterations (NGOAC)
    beta_max: float = 1.0  # NGOAC's largest natural-gradient step (Alg. 3 line 3: beta <- 1); inf: no cap
    lr_explore: float = 0.05  # OAC-RepTrick's learning rate alpha_expl
    reptrick_steps: int = 1  # OAC-RepTrick's gradient steps (Alg. 4 takes one; erratum 5)

    # ---- SAC (Table B.2) and rl_games' network for these tasks
    epochs: int = 1000  # epochs_max
    num_envs: int = 512  # Table B.1 (cartpole 512; ant, humanoid 4096)
    n_steps: int = 8  # vectorized env steps per epoch
    updates_per_step: int = 12  # gradient updates after each vectorized step (erratum 8)
    batch_size: int = 4096
    gamma: float = 0.99
    tau: float = 0.005  # Polyak factor of the target critics
    lr_actor: float = 5e-4
    lr_critic: float = 5e-4
    lr_alpha: float = 5e-3  # learning rate of the temperature (entropy); 0: fixed at init_alpha
    init_alpha: float = 1.0
    beta_lb: float = -1.0  # Q_LCB = mu_Q + beta_LB * sigma_Q (eq. 3.9); -1 is min(Q1, Q2)
    warmup_epochs: int = 5  # epochs of uniform random actions before learning starts
    buffer_size: int = 1_000_000
    hidden: tuple[int, ...] = (512, 256)
    normalize_obs: bool = True  # running mean/std input normalization (rl_games)
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    grad_clip: float = 0.0  # max gradient norm; 0 disables

    # ---- replay (Chapter 5.3, eq. 5.4/5.5)
    online_fraction: float = 0.0  # fraction of each batch from the newest online_size transitions
    online_size: int = 65536

    # ---- evaluation and checkpoints
    eval_interval: int = 10  # epochs between evaluations
    eval_episodes: int = 10  # deterministic episodes per evaluation
    checkpoint_interval: int = 50  # epochs between checkpoints (0: only on signals and at the end)
    histograms: bool = True  # write action histograms at every evaluation
    keep_checkpoint: bool = False  # a finished run keeps checkpoint.pt (replay buffer, optimizers) beside policy.pt
    tensorboard: bool = False  # live TensorBoard scalars of every epoch (agents.live; the tensorboard extra)
    wandb_project: str = ""  # "": off; else every epoch logged to this W&B project too (agents.live; the wandb extra)

    # A plug-in's config type (config_type) sets this to its Strategy; a built-in's run has none.
    plugin: ClassVar[Strategy | None] = None

    def exploration_fields(self) -> dict[str, Any]:
        """The values of EXPLORATION_FIELDS, and a plug-in's own parameters."""
        names = (
            EXPLORATION_FIELDS + tuple(p.name for p in self.plugin.parameters) if self.plugin else EXPLORATION_FIELDS
        )
        return {k: getattr(self, k) for k in names}

    def exploration(self) -> ExplorationConfig:
        """What the exploration strategy of this run reads: its algorithm and exploration fields."""
        return exploration_type(self.algorithm)(self.algorithm, **self.exploration_fields())

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        if self.plugin is not None:  # its declaration travels with the run (schema.PLUGIN_KEY)
            d[PLUGIN_KEY] = self.plugin.describe()
        return d

    def __reduce_ex__(self, protocol):
        # a plug-in's config type is made at run time, so pickle (a worker process, spawned) rebuilds
        # the config from its dict, whose PLUGIN_KEY names where to find the plug-in again
        if self.plugin is None:
            return super().__reduce_ex__(protocol)
        return (make_config, (self.to_dict(),))


FIELD_TYPES = {f.name: f.type for f in fields(RunConfig)}

# The fields the exploration strategies read (RunConfig's exploration section, Tables B.3 to B.5).
EXPLORATION_FIELDS = ("beta_ub", "delta", "lambda_", "n_mc", "n_bs", "beta_max", "lr_explore", "reptrick_steps")
# The float fields for which inf is a value: NGOAC's KL bound and its step cap.
INFINITE_ALLOWED = ("delta", "beta_max")


def _check_exploration_config(cfg: ExplorationConfig) -> None:
    prefix = "exploration: "
    types = field_types(config_type(cfg.strategy)) if isinstance(cfg.strategy, str) else FIELD_TYPES
    for name in EXPLORATION_FIELDS + _parameter_names(cfg):  # RunConfig's types (ints stay ints, floats floats)
        object.__setattr__(cfg, name, coerce(name, getattr(cfg, name), prefix, types))
    check_exploration(cfg, "strategy", prefix)


def _parameter_names(cfg: Any) -> tuple[str, ...]:
    return tuple(p.name for p in cfg.plugin.parameters) if cfg.plugin else ()


# The exploration policy's settings: a strategy (one of STRATEGIES) and RunConfig's exploration
# fields, with their names, types and defaults taken from RunConfig (so they are declared once);
# checked on construction by check_exploration, as RunConfig's are by validate.
# ExplorationConfig("ngoac", delta=5.0, n_mc=16), or RunConfig.exploration().
ExplorationConfig = dataclasses.make_dataclass(
    "ExplorationConfig",
    [("strategy", "str", dataclasses.field(default="sac"))]
    + [
        (f.name, f.type, dataclasses.field(default=f.default))
        for f in fields(RunConfig)
        if f.name in EXPLORATION_FIELDS
    ],
    frozen=True,
    namespace={
        "__module__": __name__,
        "__post_init__": _check_exploration_config,
        "__doc__": "The exploration strategy and its settings (RunConfig's exploration fields).",
        "plugin": None,  # as RunConfig.plugin
    },
)


# ----------------------------------------------------------------------------- plug-ins' configs
def strategy(name: str, prefix: str = "") -> Strategy:
    """The registered or installed strategy called `name` (agents.schema.find_strategy); an unknown
    one is a ConfigError that suggests the closest name, a plug-in that fails to load one naming it."""
    try:
        found = schema.find_strategy(name)
    except StrategyError as e:
        raise ConfigError(f"{prefix}field 'algorithm' = {name!r}: {e}") from None
    if found is None:
        names = schema.strategy_names()
        raise ConfigError(
            f"{prefix}field 'algorithm' = {name!r}: unknown algorithm; choose one of {', '.join(names)}"
            f"{suggest(str(name), names)}"
        )
    return found


_TYPES: dict[tuple[str, Strategy], type] = {}  # (base class, plug-in) -> its config type, made once


def _with_parameters(base: type, plugin: Strategy, strategy_field: str) -> type:
    key = (base.__name__, plugin)
    if key not in _TYPES:
        for p in plugin.parameters:
            if p.name in FIELD_TYPES or p.name in ("strategy", PLUGIN_KEY):
                raise ConfigError(f"strategy {plugin.name!r}: its parameter {p.name!r} is a field of every run already")
        _TYPES[key] = dataclasses.make_dataclass(
            f"{base.__name__}_{plugin.name}",
            [(strategy_field, "str", dataclasses.field(default=plugin.name))]
            + [(p.name, p.kind, dataclasses.field(default=p.default)) for p in plugin.parameters],
            bases=(base,),
            frozen=True,
            namespace={"__module__": __name__, "plugin": plugin},
        )
    return _TYPES[key]


def config_type(algorithm: str) -> type[RunConfig]:
    """The config type of a run of `algorithm`: RunConfig for a built-in strategy (or an unknown
    name, which validate then refuses), else RunConfig with the plug-in's parameters as fields."""
    found = None if algorithm in schema.STRATEGIES else _find(algorithm)
    if found is None:
        return RunConfig
    return _with_parameters(RunConfig, found, "algorithm")


def exploration_type(strategy_name: str) -> type:
    """ExplorationConfig, or for a plug-in ExplorationConfig with its parameters as fields."""
    found = None if strategy_name in schema.STRATEGIES else _find(strategy_name)
    if found is None:
        return ExplorationConfig
    return _with_parameters(ExplorationConfig, found, "strategy")


def _find(name: Any) -> Strategy | None:
    try:
        return schema.find_strategy(name) if isinstance(name, str) else None
    except StrategyError:
        return None  # validate's call of `strategy` names the error


def field_types(kind: type[RunConfig]) -> dict[str, str]:
    """The fields of a config type and their types (FIELD_TYPES, plus a plug-in's parameters)."""
    return {f.name: f.type for f in fields(kind)}


def _plugin_of(values: dict[str, Any], prefix: str) -> None:
    """A stored config (config.json, sweep.json, a pickled worker's) of a plug-in's run: find the
    plug-in again where its record says it is declared; where that cannot be imported (the
    analysis's machine), register what it recorded, enough to read and label the run."""
    record, name = values.get(PLUGIN_KEY), values.get("algorithm")
    if not isinstance(record, dict) or not isinstance(name, str) or _find(name) is not None:
        return
    try:
        if record.get("source"):
            schema.load_strategy(record["source"])
            return
    except StrategyError:
        pass
    try:
        schema.register(Strategy.described(name, record))
    except (KeyError, TypeError, AttributeError, StrategyError) as e:
        raise ConfigError(f"{prefix}{PLUGIN_KEY}: not a strategy's record ({e})") from None


# ----------------------------------------------------------------------------- presets
# `thesis`: exactly the thesis's settings (a GPU cluster's job). `laptop`: the same
# algorithm scaled for a 2-core CPU. `grid`: `laptop` cut to under a minute of one core per
# Cartpole run, for grids with seeds on CPUs (BENCHMARKS.md section 7): MLP 64-64 instead of
# 256-256 and batch 256 instead of 512 (the update's cost; a 4-dim observation needs no
# wider net), the thesis's 1000 epochs, and lr 1e-3 for actor and critics (with the smaller
# batch, 3e-4 and 5e-4 had not left the ~150 return plateau by 200k steps). Every strategy
# gets the same cut, n_mc included, so the comparison stays like for like. Per-environment
# entries override the preset's.
PRESETS: dict[str, dict[str, Any]] = {
    "thesis": {},
    "laptop": dict(
        epochs=1500,
        num_envs=32,
        n_steps=8,
        updates_per_step=2,
        batch_size=512,
        hidden=(256, 256),
        buffer_size=200_000,
        warmup_epochs=4,
        lr_actor=3e-4,
        lr_critic=3e-4,
        lr_alpha=5e-3,
        init_alpha=0.1,
        eval_interval=20,
        eval_episodes=4,
        checkpoint_interval=100,
        online_size=8192,
        n_mc=32,  # Monte-Carlo samples per state: NGOAC's and RepTrick's cost scales with it on a CPU
    ),
}
PRESETS["grid"] = dict(
    PRESETS["laptop"],
    epochs=1000,
    hidden=(64, 64),
    batch_size=256,
    lr_actor=1e-3,
    lr_critic=1e-3,
    checkpoint_interval=200,
)
# `study`: the reproduction study's preset, `grid` with an MLP of 128-128. The calibration
# (REPRODUCTION.md, "The baseline's calibration"; sweeps/reproduction/calibration.toml) ran plain
# SAC on Cartpole at candidates that each change one knob of `grid`, ten seeds each, and this is
# the cheapest at which SAC solves (score >= 450) in at least 9 of 10 seeds; at `grid` it solved
# in 7. `grid` stays as it is: the first study's committed runs were made with it.
PRESETS["study"] = dict(PRESETS["grid"], hidden=(128, 128))
# `study2`: `study` with a slower target update, tau 0.02 (REPRODUCTION.md, "Why plain SAC falls
# back after solving" and "A baseline that holds on seeds it was not chosen on"). At `study`, plain
# SAC solves and then falls back; the
# candidates (sweeps/reproduction/baseline-candidates.toml, seeds 200-209) chose tau 0.02 by a rule
# fixed before they ran, and it solved in 20 of 20 fresh seeds (baseline-confirmation.toml, seeds
# 300-319) at `study`'s cost. A new name, so that `study`'s committed runs keep their ids; a test
# holds it equal to the confirmation's runs, field by field. On MuJoCo it is `study`'s entries.
PRESETS["study2"] = dict(PRESETS["study"], tau=0.02)
# `study3`: `study2`, with the MuJoCo entries Ant's second calibration chose (REPRODUCTION.md, "Ant
# where SAC walks: a second calibration"; sweeps/reproduction/ant-walk-calibration.toml). On Cartpole
# it is study2's. A new name, so that the first corners (ant-corners, at `study`) keep their ids.
PRESETS["study3"] = dict(PRESETS["study2"])
# `study` on the MuJoCo tasks: the candidate Ant's calibration chose (REPRODUCTION.md, "Ant's
# preset"; sweeps/reproduction/ant-calibration.toml), the cheapest at which plain SAC stands
# (score >= 1000) in 2 of 3 seeds within ~45 minutes of one core a run; none walked. It is SB3's
# settings (batch 256, lr 3e-4, initial temperature 1, no observation normalization, 10k random
# steps; BENCHMARKS.md section 11) with an MLP of 128-128 and 4 environments stepped together,
# with 2 updates after each vectorized step: one update per two environment steps, half SB3's.
# Humanoid runs at Ant's (its geometry runs are short: sweeps/reproduction/humanoid-geometry.toml).
# A test holds these equal to the chosen candidate's committed runs, field by field.
MUJOCO_STUDY = dict(
    num_envs=4,
    n_steps=250,  # an epoch: 1000 environment steps
    updates_per_step=2,
    epochs=250,
    warmup_epochs=10,
    batch_size=256,
    hidden=(128, 128),
    lr_actor=3e-4,
    lr_critic=3e-4,
    lr_alpha=3e-4,
    init_alpha=1.0,
    tau=0.005,  # SB3's (and the default): study2's slower Cartpole target update is not for MuJoCo
    buffer_size=300_000,  # a whole run: nothing is evicted
    normalize_obs=False,
    eval_interval=10,
    eval_episodes=5,
    checkpoint_interval=10,
)
# `study3` on the MuJoCo tasks: the preset where plain SAC walks (issue 33), the cheapest (temperature,
# steps) of Ant's second calibration (sweeps/reproduction/ant-walk-calibration.toml) at which it scores
# >= 2000 in 2 of 3 seeds within ~60 minutes of one core a run: the first calibration's best candidate
# (learning rate 1e-3 for actor and critics, one update per environment step, 4 updates after each
# vectorized step of 4 environments) with the learned temperature (SB3's: init 1, lr 3e-4), to 400k
# environment steps: 2195, 3235 and 1916 on seeds 500-502, ~32 minutes a run here. The fixed
# temperature 0.2 walks there too (1267, 2210, 2220): at one step count the higher mean score is taken.
# Humanoid runs at Ant's. A test holds these equal to the chosen runs, field by field.
MUJOCO_WALK = dict(
    MUJOCO_STUDY,
    updates_per_step=4,  # one update per environment step
    lr_actor=1e-3,
    lr_critic=1e-3,
    epochs=400,
    lr_alpha=3e-4,
    init_alpha=1.0,
    buffer_size=500_000,  # the calibration's: the whole of its runs, nothing is evicted
)
ENV_PRESETS: dict[tuple[str, str], dict[str, Any]] = {
    ("thesis", "ant"): dict(num_envs=4096),
    ("thesis", "humanoid"): dict(num_envs=4096),
    ("study", "ant"): MUJOCO_STUDY,
    ("study", "humanoid"): MUJOCO_STUDY,
    ("study2", "ant"): MUJOCO_STUDY,
    ("study2", "humanoid"): MUJOCO_STUDY,
    ("study3", "ant"): MUJOCO_WALK,
    ("study3", "humanoid"): MUJOCO_WALK,
}


def preset(name: str, env: str = "cartpole", **overrides: Any) -> RunConfig:
    """The config of preset `name` for `env`, with `overrides` applied and validated."""
    if name not in PRESETS:
        raise ConfigError(f"preset: unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    return resolve_config({"preset": name, "env": env, **overrides})


def resolve_config(values: dict[str, Any], where: str = "") -> RunConfig:
    """The run config of `values` (RunConfig fields): the preset's values (`values["preset"]`,
    default "thesis"), then its entries for the run's env (ENV_PRESETS), then `values` themselves,
    each overriding the one before; validated by make_config (errors name `where`). The one place
    presets are layered: `preset`, `sweep train`'s flags and every sweep file's runs come here. An
    unknown preset adds nothing, and make_config then names it."""
    name = values.get("preset", "thesis")
    env = values.get("env", "cartpole")
    layered: dict[str, Any] = {"preset": name, "env": env}
    if isinstance(name, str) and name in PRESETS:
        layered.update(PRESETS[name])
        if isinstance(env, str):
            layered.update(ENV_PRESETS.get((name, env), {}))
    layered.update(values)
    return make_config(layered, where=where)


def make_config(values: dict[str, Any], where: str = "") -> RunConfig:
    """Build and validate a RunConfig from a dict; errors name `where`, the field and the value."""
    prefix = f"{where}: " if where else ""
    _plugin_of(values, prefix)
    algorithm = values.get("algorithm", "sac")
    if isinstance(algorithm, str) and algorithm not in schema.STRATEGIES:
        strategy(algorithm, prefix)  # an unknown or broken plug-in: named before its fields are
    kind = config_type(algorithm) if isinstance(algorithm, str) else RunConfig
    types = field_types(kind)
    coerced = {}
    for name, value in values.items():
        if name == PLUGIN_KEY:  # the record of the plug-in (found again above), not a field
            continue
        if name not in types:
            raise ConfigError(f"{prefix}unknown field {name!r}{suggest(name, types)}{_whose(name, algorithm)}")
        coerced[name] = coerce(name, value, prefix, types)
    cfg = kind(**coerced)
    validate(cfg, prefix)
    return cfg


def _whose(name: str, algorithm: Any) -> str:
    """A parameter of another (registered) strategy than the run's: say whose it is."""
    owners = [s.name for s in schema.REGISTRY.values() if any(p.name == name for p in s.parameters)]
    return (
        f" ({name!r} is a parameter of {' and '.join(owners)}, and the run's algorithm is {algorithm!r})"
        if owners
        else ""
    )


def suggest(name: str, valid) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def coerce(name: str, value: Any, prefix: str = "", types: dict[str, str] | None = None) -> Any:
    """Check `value` against the type of field `name` in `types` (default FIELD_TYPES: RunConfig's;
    field_types gives a plug-in's config type's), ints accepted for floats."""
    kind = (types or FIELD_TYPES)[name]
    bad = ConfigError(f"{prefix}field {name!r}: expected {kind}, got {value!r} ({type(value).__name__})")
    if kind == "bool":
        if not isinstance(value, bool):
            raise bad
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        return float(value)
    if kind == "str":
        if not isinstance(value, str):
            raise bad
        return value
    if kind == "tuple[int, ...]":
        # the one such field is a network's layer widths: say what is wrong with them, not that a
        # list is (a TOML or JSON list is how they are written)
        whole = (
            [isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value]
            if isinstance(value, (list, tuple))
            else []
        )
        if not whole or not all(whole):
            wrong = [v for v, ok in zip(value, whole) if not ok] if whole else []
            why = f" ({', '.join(repr(v) for v in wrong)} {'is' if len(wrong) == 1 else 'are'} not)" if wrong else ""
            raise ConfigError(
                f"{prefix}field {name!r}: expected a list of layer widths, each a whole number >= 1, such as "
                f"[256, 256]; got {value!r}{why}"
            )
        return tuple(value)
    raise AssertionError(f"unhandled field type {kind}")  # pragma: no cover


def _failing(cfg: Any, prefix: str):
    def fail(name: str, why: str) -> None:
        raise ConfigError(f"{prefix}field {name!r} = {getattr(cfg, name)!r}: {why}")

    return fail


def check_exploration(cfg: Any, strategy_field: str = "algorithm", prefix: str = "") -> None:
    """The rules of the strategy and the exploration fields, for a RunConfig (whose strategy is
    its `algorithm`) or an ExplorationConfig (`strategy_field="strategy"`). ConfigError names
    the field and the value."""
    fail = _failing(cfg, prefix)
    strategy = getattr(cfg, strategy_field)
    if not isinstance(strategy, str) or _find(strategy) is None:
        names = schema.strategy_names()
        fail(
            strategy_field, f"unknown {strategy_field}; choose one of {', '.join(names)}{suggest(str(strategy), names)}"
        )
    for name in EXPLORATION_FIELDS:
        if FIELD_TYPES[name] == "float" and name not in INFINITE_ALLOWED and not math.isfinite(getattr(cfg, name)):
            fail(name, "must be a finite number")
    for p in cfg.plugin.parameters if cfg.plugin else ():  # a plug-in checks its own ranges (its first call)
        if p.kind == "float" and not math.isfinite(getattr(cfg, p.name)):
            fail(p.name, "must be a finite number")
    if not cfg.delta > 0 or math.isnan(cfg.delta):
        fail("delta", "the KL bound must be > 0")
    if math.isinf(cfg.delta) and strategy == "oac":
        fail("delta", "OAC needs a finite KL bound (its shift is sqrt(2 delta)); inf is for NGOAC")
    if not cfg.lambda_ >= 0:
        fail("lambda_", "must be >= 0")
    if not cfg.beta_ub >= 0:
        fail("beta_ub", "must be a finite number >= 0")
    for name in ("n_mc", "n_bs", "reptrick_steps"):
        if getattr(cfg, name) < 1:
            fail(name, "must be >= 1")
    for name in ("lr_explore", "beta_max"):
        if not getattr(cfg, name) > 0:  # also rejects NaN; beta_max inf: the KL bound alone limits NGOAC's step
            fail(name, "must be > 0")
    if math.isinf(cfg.beta_max) and math.isinf(cfg.delta):
        fail("beta_max", "NGOAC needs a finite KL bound delta or a finite beta_max (else its step is unbounded)")


def validate(cfg: RunConfig, prefix: str = "") -> None:
    fail = _failing(cfg, prefix)
    check_exploration(cfg, "algorithm", prefix)
    if not cfg.env:
        fail("env", "must name an environment")
    if cfg.preset not in PRESETS:
        fail("preset", f"unknown preset; choose one of {sorted(PRESETS)}")
    if not (cfg.device in ("auto", "cpu", "cuda") or cfg.device.startswith("cuda:")):
        fail("device", "must be auto, cpu, cuda or cuda:N")
    for name, kind in FIELD_TYPES.items():
        if kind == "float" and name not in EXPLORATION_FIELDS and not math.isfinite(getattr(cfg, name)):
            fail(name, "must be a finite number")
    if not 0.0 <= cfg.online_fraction <= 1.0:
        fail("online_fraction", "must lie in [0, 1]")
    for name in (
        "epochs",
        "num_envs",
        "n_steps",
        "batch_size",
        "buffer_size",
        "eval_interval",
        "eval_episodes",
        "online_size",
    ):
        if getattr(cfg, name) < 1:
            fail(name, "must be >= 1")
    for name in ("updates_per_step", "warmup_epochs", "checkpoint_interval", "seed"):
        if getattr(cfg, name) < 0:
            fail(name, "must be >= 0")
    for name in ("lr_actor", "lr_critic", "init_alpha"):
        if not getattr(cfg, name) > 0:
            fail(name, "must be > 0")
    if not cfg.lr_alpha >= 0:  # 0: a fixed temperature, as Tianshou's SAC's default alpha = 0.2
        fail("lr_alpha", "must be >= 0 (0 keeps the temperature at init_alpha)")
    if not 0 < cfg.tau <= 1:
        fail("tau", "must lie in (0, 1]")
    if not 0 <= cfg.gamma < 1:
        fail("gamma", "must lie in [0, 1)")
    if cfg.grad_clip < 0:
        fail("grad_clip", "must be >= 0")
    if cfg.log_std_min >= cfg.log_std_max:
        fail("log_std_min", f"must be below log_std_max = {cfg.log_std_max}")
    if cfg.batch_size > cfg.buffer_size:
        fail("batch_size", f"larger than the replay buffer (buffer_size = {cfg.buffer_size})")
    if cfg.online_fraction > 0 and cfg.online_size > cfg.buffer_size:
        fail("online_size", f"larger than the replay buffer (buffer_size = {cfg.buffer_size})")


# ----------------------------------------------------------------------------- identity
# Fields that do not change what a run computes, left out of its identity: where it runs, and
# what its folder keeps once it is finished.
# A plug-in's record (schema.PLUGIN_KEY) describes its strategy and where it is declared: not
# what the run computes (its parameters are fields, and named like any field added since version 1).
NOT_IDENTITY = ("device", "compile", "keep_checkpoint", "tensorboard", "wandb_project", PLUGIN_KEY)

# A run's id hashes its identity: exactly these fields (every field of version 1, minus
# NOT_IDENTITY; frozen: never edit this list), plus each field added since then whose value
# differs from its default. So a new field at its default gives no run a new id, and a folder
# of finished runs stays finished. IDENTITY_VERSION changes only on purpose (it renames every
# run); from version 2 on it enters the hash.
IDENTITY_VERSION = 1
IDENTITY_FIELDS_V1 = (
    "env",
    "algorithm",
    "seed",
    "preset",
    "beta_ub",
    "delta",
    "lambda_",
    "n_mc",
    "n_bs",
    "beta_max",
    "lr_explore",
    "reptrick_steps",
    "epochs",
    "num_envs",
    "n_steps",
    "updates_per_step",
    "batch_size",
    "gamma",
    "tau",
    "lr_actor",
    "lr_critic",
    "lr_alpha",
    "init_alpha",
    "beta_lb",
    "warmup_epochs",
    "buffer_size",
    "hidden",
    "normalize_obs",
    "log_std_min",
    "log_std_max",
    "grad_clip",
    "online_fraction",
    "online_size",
    "eval_interval",
    "eval_episodes",
    "checkpoint_interval",
    "histograms",
)


def identity(values: dict[str, Any], kind: type[RunConfig] = RunConfig) -> dict[str, Any]:
    """What names a run, from a config dict (RunConfig.to_dict(), or a stored config.json's
    "config"): the IDENTITY_FIELDS_V1 present, and every other field but NOT_IDENTITY whose
    value is not `kind`'s default (a field missing from `values` counts as at its default)."""
    defaults = _defaults(kind)
    ident = {k: values[k] for k in IDENTITY_FIELDS_V1 if k in values}
    ident.update(
        {
            k: v
            for k, v in values.items()
            if k not in IDENTITY_FIELDS_V1 and k not in NOT_IDENTITY and (k not in defaults or v != defaults[k])
        }
    )
    if IDENTITY_VERSION != 1:
        ident["identity_version"] = IDENTITY_VERSION
    return ident


def _defaults(kind: type[RunConfig]) -> dict[str, Any]:
    return kind().to_dict()


def run_id(cfg: RunConfig) -> str:
    """A stable name for a run, derived from its identity: the same config always gets the
    same id (so a sweep run twice finds its finished runs), a different one never."""
    import hashlib
    import json

    ident = identity(cfg.to_dict(), type(cfg))
    digest = hashlib.sha1(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:10]
    return f"{cfg.algorithm}-{cfg.env.replace('/', '_')}-s{cfg.seed}-{digest}"
