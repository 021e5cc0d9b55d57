"""Live views of a run while it trains, opt-in: `tensorboard = true` in its config writes
each epoch's metrics row (agents.schema.METRICS_SCHEMA) as TensorBoard scalars, so that
`tensorboard --logdir results/<sweep>` shows every run's curves while the sweep runs
(the `tensorboard` extra); `wandb_project = "NAME"` logs the same rows to Weights & Biases
(the `wandb` extra; WANDB_MODE=offline works without an account). metrics.parquet stays
the record; these are for watching.

The events go to RUN_DIR/tensorboard/<label>/ (TensorBoard names a run by that path: the
sweep's launchers give the run's varying fields as its label, `sweep train` its run id),
one step per environment step. A run continued from its checkpoint purges the events it
wrote past the checkpoint, as metrics.parquet drops those rows. In W&B a run is one run
under its run id (wandb.init(id=run_id, resume="allow")), so a requeued run stays one; W&B
keeps the steps it had and skips the ones a continued run logs again up to them."""

from __future__ import annotations

import re
from pathlib import Path

from agents.config import run_id

TENSORBOARD = "tensorboard"  # in a run directory: the events, one folder per label
# metrics column -> TensorBoard tag (grouped as TensorBoard shows them: one panel per group); the
# per-dimension columns (obs_mean, obs_std) are not scalars and stay in metrics.parquet
TAGS = {
    "train_return": "return/train",
    "eval_return": "return/eval",
    "critic_loss": "loss/critic",
    "actor_loss": "loss/actor",
    "temperature": "sac/temperature",
    "q_mean": "sac/q_mean",
    "q_gap": "sac/q_gap",
    "td_abs": "sac/td_abs",
    "entropy": "sac/entropy",
    "sigma": "sac/sigma",
    "obs_clip_fraction": "sac/obs_clip_fraction",
    "terminal_fraction": "sac/terminal_fraction",
    "kl": "exploration/kl",
    "mean_shift": "exploration/mean_shift",
    "ls_step": "exploration/ls_step",
    "bound_fraction": "exploration/bound_fraction",
    "binding_fraction": "exploration/binding_fraction",
    "wall_seconds": "time/wall_seconds",
}


class TensorBoardWriter:
    """Each epoch's metrics row as scalars at its env_steps; `continued_from` the env_steps
    of the checkpoint a continued run starts from (its later events are purged)."""

    def __init__(self, run_dir: Path, label: str, continued_from: int = 0):
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError as e:
            raise ImportError(
                f"tensorboard = true needs the tensorboard extra: pip install -e '.[tensorboard]' ({e})"
            ) from None
        self.log_dir = Path(run_dir) / TENSORBOARD / safe_label(label)
        self._writer = SummaryWriter(str(self.log_dir), purge_step=continued_from + 1 if continued_from else None)

    def write(self, row: dict) -> None:
        for column, tag in TAGS.items():
            value = row.get(column)
            if value is not None:
                self._writer.add_scalar(tag, float(value), global_step=int(row["env_steps"]))
        self._writer.flush()  # visible at once: a sweep is watched while it runs

    def close(self) -> None:
        self._writer.close()


def safe_label(label: str) -> str:
    """A label as one folder name (TensorBoard shows it as the run's name)."""
    return re.sub(r"[^A-Za-z0-9._=,+-]+", "_", label).strip("._") or "run"


class WandbWriter:
    """Each epoch's metrics row logged to W&B at its env_steps, in the run named by its run id."""

    def __init__(self, run_dir: Path, label: str, run_id: str, project: str, config: dict):
        try:
            import wandb
        except ImportError as e:
            raise ImportError(f"wandb_project needs the wandb extra: pip install -e '.[wandb]' ({e})") from None
        self._run = wandb.init(project=project, id=run_id, resume="allow", name=label, dir=str(run_dir), config=config)

    def write(self, row: dict) -> None:
        values = {tag: float(row[column]) for column, tag in TAGS.items() if row.get(column) is not None}
        self._run.log(values, step=int(row["env_steps"]))

    def close(self) -> None:
        self._run.finish()


def open_writers(cfg, run_dir: Path, label: str | None, continued_from: int) -> list:
    """The live views `cfg` asks for (tensorboard, wandb_project), for one run's training."""
    label = label or Path(run_dir).name
    writers: list = []
    if cfg.tensorboard:
        writers.append(TensorBoardWriter(run_dir, label, continued_from))
    if cfg.wandb_project:
        wandb_id = re.sub(r"[^A-Za-z0-9_-]", "-", run_id(cfg))  # the characters a W&B run id may hold
        writers.append(WandbWriter(run_dir, label, wandb_id, cfg.wandb_project, cfg.to_dict()))
    return writers
