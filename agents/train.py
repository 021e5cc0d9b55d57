"""Train one agent into a run directory: one job of a sweep.

rl_games' loop: per epoch, `n_steps` vectorized environment steps, each followed by
`updates_per_step` gradient updates (none during the `warmup_epochs` of uniform random
actions). The action of every training step comes from the exploration strategy, computed
from the current actor and critics. Every `eval_interval` epochs the deterministic policy
tanh(mu) plays `eval_episodes` full episodes on separate evaluation environments.

The run directory follows agents.schema (its lock, status and config.json: agents.rundir).
A run stopped by SIGTERM, SIGUSR2 (SLURM's timeout and preemption signals) or Ctrl-C saves
a checkpoint at the end of the current epoch and continues from it when started again on
the same directory; a finished run is never overwritten; a diverged run is recorded as
failed with the reason.

A search that prunes (launcher.tune) hands train a `prune` judge: it sees every evaluated
epoch's metrics row, and where it answers with a reason the run stops at the end of that
epoch for good, recorded "pruned" with the reason: like a finished run it keeps policy.pt
(the agent it had), drops its checkpoint and is never trained again, but it has no score.

A finished run keeps its agent in policy.pt (networks, normalizer, temperature:
agents.policy.load_policy) and drops its checkpoint, whose replay buffer is most of a
run's disk use (RunConfig.keep_checkpoint keeps it). In this order: policy.pt, then status
finished, then the checkpoint removed; a crash before "finished" leaves a run that continues
from its last checkpoint, a crash after it a finished run whose checkpoint the next train
on it removes.
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import time
import traceback
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from agents import schema
from agents.config import RunConfig
from agents.envs import check_env, make_env
from agents.exploration import explore
from agents.live import open_writers
from agents.rundir import (
    NoSpaceLeft,
    RunDirError,
    check_same_config,
    checkpoint_epoch,
    drop_checkpoint,
    existing_status,
    finished_status,
    now,
    run_lock,
    save_torch,
    write_config,
)
from agents.rundir import LOCK_WAIT_S, RunBusy, machine, out_dir  # noqa: F401 (re-exported for old imports)
from agents.sac import SAC, UPDATE_STATS, ReplayBuffer, keep_freed_memory
from agents.stops import StopRequests


class Diverged(FloatingPointError):
    """A loss became NaN or inf."""


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


# ----------------------------------------------------------------------------- the run
Judge = Callable[[dict], "str | None"]  # an evaluated metrics row -> why to prune the run, or None


def train(
    cfg: RunConfig,
    run_dir: Path,
    progress: bool = True,
    stop: StopRequests | None = None,
    label: str | None = None,
    prune: Judge | None = None,
    wait: bool = False,
) -> dict:
    """Train `cfg` into `run_dir` (continuing from its checkpoint if there is one) and
    return the final status (schema.STATUS). Raises after recording a failure.

    The loop stops at the end of an epoch once `stop.requested` is true; without `stop`,
    train counts SIGTERM, SIGUSR2 and Ctrl-C itself (agents.stops.StopRequests; a second
    Ctrl-C stops the epoch at once). `label`: the run's name in its live views (agents.live;
    default the run directory's name). `prune`: called with each evaluated epoch's metrics
    row, in epoch order (a continued run's rows up to its checkpoint first, then each new
    one); a reason it returns ends the run at that epoch, recorded "pruned" with the reason.
    `wait`: where another process trains the run (a search's other trial with the same
    params), wait for it to end instead of being refused (RunDirError), then go on from
    what it left; a stop request while waiting raises RunBusy (nothing written)."""
    run_dir = Path(run_dir)
    check_env(cfg.env)
    if existing_status(run_dir).get("status") in schema.FINAL:  # read (and tidied) without the lock
        return _train(cfg, run_dir, progress, stop, label, prune)
    try:
        with run_lock(run_dir, (stop or StopRequests()) if wait else None):
            status = _train(cfg, run_dir, progress, stop, label, prune)
            if status["status"] in schema.FINAL:  # nobody trains it again, so the lock file can go
                (run_dir / schema.RUN_LOCK).unlink(missing_ok=True)
            return status
    except NoSpaceLeft:
        raise
    except OSError as e:
        if schema.no_space(e):  # before the run started (its config, its lock): nothing to record
            raise NoSpaceLeft(run_dir, checkpoint_epoch(run_dir)) from e
        raise


def record_pruned(cfg: RunConfig, run_dir: Path, reason: str) -> dict:
    """Record a run that its search pruned before it started (a later seed of a pruned
    trial): config.json and status pruned at epoch 0, so that it is final like a run pruned
    while it trained. A run that another process already started keeps its own status."""
    run_dir = Path(run_dir)
    with run_lock(run_dir):
        status = existing_status(run_dir)
        if status.get("status"):
            return status
        write_config(run_dir, cfg, resolve_device(cfg.device))
        status = {"status": "pruned", "reason": reason, "traceback": None, "epoch": 0, "score": None, "updated": now()}
        schema.write_json(run_dir / schema.STATUS, status)
    (run_dir / schema.RUN_LOCK).unlink(missing_ok=True)
    return status


def _train(
    cfg: RunConfig, run_dir: Path, progress: bool, stop: StopRequests | None, label: str | None, prune: Judge | None
) -> dict:
    status = existing_status(run_dir)
    if status.get("status") in schema.FINAL:
        check_same_config(run_dir, cfg)
        drop_checkpoint(run_dir, cfg)  # left by a finish cut short after its status was written
        return status
    check_same_config(run_dir, cfg)
    if not status and (run_dir / schema.POLICY).exists():  # finished, then its status.json was lost
        restored = finished_status(run_dir, cfg)
        if restored is not None:
            return restored
    device = resolve_device(cfg.device)
    write_config(run_dir, cfg, device)
    keep_freed_memory()
    state = None
    try:
        with StopRequests(interrupt=True) if stop is None else contextlib.nullcontext(stop) as stop:
            state = Training(cfg, run_dir, device, label)
            state.write_status("running")
            pruned = state.loop(stop, progress, prune)
        if pruned is not None:
            status = state.finish("pruned", pruned)
        elif state.epoch < cfg.epochs:
            return state.write_status("interrupted")
        else:
            status = state.finish()
    except BaseException as e:
        if isinstance(e, KeyboardInterrupt) and state is not None:  # a second Ctrl-C: the last checkpoint stays
            state.write_status("interrupted", reason="KeyboardInterrupt (resumes from the last checkpoint)")
            raise
        if schema.no_space(e) and state is not None:
            raise state.out_of_space() from e
        (run_dir / schema.TRACEBACK).write_text(traceback.format_exc())
        reason = f"{type(e).__name__}: {e}".splitlines()[0]
        failed = {
            "status": "failed",
            "reason": reason,
            "traceback": str(run_dir / schema.TRACEBACK),
            "epoch": state.epoch if state else 0,
            "score": None,
            "updated": now(),
        }
        if state is not None:
            state.flush()
        schema.write_json(run_dir / schema.STATUS, failed)
        raise
    drop_checkpoint(run_dir, cfg)  # after the try: the run is final whatever happens here
    return status


class Training:
    """The state of one run, and the loop. Continues from run_dir's checkpoint if any.

    train() drives it: Training(cfg, run_dir, device, label), write_status("running"),
    loop(stop, progress, prune), then finish() (or write_status("interrupted") where a stop
    came first). Tests and benchmarks drive it the same way, or an epoch at a time as loop()
    does: train_epoch() (the epoch's steps and updates; its metrics row, without eval_return),
    then evaluate() (the evaluation return; records the histograms); save() writes a
    checkpoint with the metrics so far, finish() the final files and status. To change or time
    a phase they patch its methods (evaluate, save, write_status, ...)."""

    def __init__(self, cfg: RunConfig, run_dir: Path, device: torch.device, label: str | None = None):
        self.cfg, self.run_dir, self.device = cfg, run_dir, device
        torch.manual_seed(cfg.seed)
        self.env = make_env(cfg.env, cfg.num_envs, seed=cfg.seed)
        self.eval_env = make_env(cfg.env, cfg.eval_episodes, seed=cfg.seed + 1_000_003)
        self.obs_dim, self.act_dim = self.env.obs_dim, self.env.act_dim
        self.sac = SAC(self.obs_dim, self.act_dim, cfg).to(device)
        self.buffer = ReplayBuffer(cfg.buffer_size, self.obs_dim, self.act_dim, device)
        self.explore_cfg = cfg.exploration()
        self.gen = torch.Generator(device=device).manual_seed(cfg.seed)
        self.epoch, self.env_steps, self.wall = 0, 0, 0.0
        self.checkpointed = 0  # the epoch of the last checkpoint
        self.metrics: list[dict] = []
        self.histograms: list[dict] = []
        self.explore_counts = np.zeros((self.act_dim, schema.HIST_BINS), np.int64)
        self.episode_return = np.zeros(cfg.num_envs)
        self.obs = self.env.reset()
        path = run_dir / schema.CHECKPOINT
        if path.exists():
            try:  # on the CPU: RNG states must stay CPU byte tensors; load_state_dict moves the rest to the device
                self._restore(torch.load(path, map_location="cpu", weights_only=False))
            except Exception as e:
                raise RunDirError(
                    f"{path}: cannot continue from this checkpoint ({type(e).__name__}: "
                    f"{str(e).splitlines()[0] if str(e) else ''}); it is damaged or was written by an "
                    "older version of agents/sac.py: move it away to start the run over"
                ) from e
        self.live = open_writers(cfg, run_dir, label, self.env_steps)

    # -------------------------------------------------------------- the loop
    def loop(self, stop: StopRequests, progress: bool, prune: Judge | None = None) -> str | None:
        """Train until the last epoch, a stop request (a checkpoint is saved) or a prune
        verdict before the last epoch; returns the verdict's reason, or None."""
        cfg = self.cfg
        pruned = None
        for row in self.metrics if prune is not None else []:  # restored: judged as they were evaluated
            if row["eval_return"] is not None and pruned is None:
                pruned = prune(row)
        bar = _progress_bar(cfg, self.epoch, self.run_dir.name, progress)
        while self.epoch < cfg.epochs and not stop.requested and pruned is None:
            start = time.perf_counter()
            row = self.train_epoch()
            evaluated = self.epoch % cfg.eval_interval == 0 or self.epoch == cfg.epochs
            if evaluated:
                row["eval_return"] = self.evaluate()
            self.wall += time.perf_counter() - start
            row["wall_seconds"] = self.wall
            self.metrics.append(row)
            for writer in self.live:
                writer.write(row)
            if evaluated and prune is not None:
                verdict = prune(row)  # also at the last epoch (the judge keeps count); too late to save anything there
                pruned = verdict if self.epoch < cfg.epochs else None
            if pruned is None and cfg.checkpoint_interval and self.epoch % cfg.checkpoint_interval == 0:
                self.save()
            elif pruned is None and evaluated:  # visible at once; a restart drops rows past its checkpoint
                self.flush()  # (a pruned run's files: finish())
            if bar is not None:
                bar.update(1)
                bar.set_postfix(_postfix(row, cfg, time.perf_counter() - start, self.metrics), refresh=False)
        if bar is not None:
            bar.close()
        for writer in self.live:
            writer.close()
        if stop.requested and self.epoch < cfg.epochs and pruned is None:
            self.save()
        return pruned

    def train_epoch(self) -> dict:
        cfg, sac = self.cfg, self.sac
        self.epoch += 1
        warmup = self.epoch <= cfg.warmup_epochs
        returns, diag, losses, stats = [], [], [], []
        for _ in range(cfg.n_steps):
            obs = torch.as_tensor(self.obs, device=self.device)
            if warmup:  # uniform random actions
                action = torch.rand((cfg.num_envs, self.act_dim), generator=self.gen, device=self.device) * 2 - 1
            else:
                with torch.no_grad():
                    mu_t, sigma_t = sac.policy(obs)
                try:
                    e = explore(mu_t, sigma_t, sac.q_fn(obs), self.explore_cfg, self.gen)
                except (ValueError, FloatingPointError) as err:  # a NaN policy or critic: it diverged
                    self._mean_losses(losses)  # names a NaN or inf loss
                    if isinstance(err, FloatingPointError) or not (mu_t.isfinite().all() and sigma_t.isfinite().all()):
                        raise Diverged(f"diverged at epoch {self.epoch}: {err}") from err
                    raise
                action = e.sample(self.gen)
                diag.append(
                    torch.stack(
                        [
                            e.kl.mean(),
                            (e.mu - mu_t).abs().mean(),
                            e.step.mean(),
                            (action.abs() > schema.BOUND_THRESHOLD).float().mean(),
                            e.binds.float().mean(),
                        ]
                    )
                )
            action_np = action.cpu().numpy()
            step = self.env.step(action_np)
            self.buffer.add(
                obs,
                action,
                torch.as_tensor(step.reward),
                torch.as_tensor(step.final_obs),
                torch.as_tensor(step.terminated, dtype=torch.float32),
            )
            sac.normalizer.update(obs)
            self._count_actions(self.explore_counts, action_np)
            self.episode_return += step.reward
            done = step.terminated | step.truncated
            returns.extend(self.episode_return[done].tolist())
            self.episode_return[done] = 0.0
            self.obs = step.obs
            self.env_steps += cfg.num_envs
            if not warmup:
                for _ in range(cfg.updates_per_step):
                    batch = self.buffer.sample(cfg.batch_size, self.gen, cfg.online_fraction, cfg.online_size)
                    loss = sac.update(batch, self.gen)
                    losses.append(torch.stack([loss.critic, loss.actor]))
                    stats.append(loss.stats)
        row = {name: None for name in schema.METRICS_SCHEMA.names}
        row.update(
            epoch=self.epoch,
            env_steps=self.env_steps,
            temperature=sac.alpha.item(),
            train_return=float(np.mean(returns)) if returns else None,
        )
        if losses:
            critic_loss, actor_loss = self._mean_losses(losses)
            row.update(critic_loss=critic_loss, actor_loss=actor_loss)
            row.update(zip(UPDATE_STATS, torch.stack(stats).mean(0).tolist()))  # one transfer an epoch
            if not sac.normalizer.enabled:
                row["obs_clip_fraction"] = None
        if sac.normalizer.enabled:  # its running statistics at the end of the epoch, per observation dimension
            norm = sac.normalizer
            row["obs_mean"], row["obs_std"] = torch.stack([norm.mean, norm.var.sqrt()]).cpu().tolist()
        if diag:
            row.update(
                zip(
                    ("kl", "mean_shift", "ls_step", "bound_fraction", "binding_fraction"),
                    torch.stack(diag).mean(0).tolist(),
                )
            )
        return row

    def _mean_losses(self, losses: list[torch.Tensor]) -> list[float]:
        """The mean (critic, actor) loss of the updates so far this epoch; Diverged names a NaN or inf one."""
        means = torch.stack(losses).mean(0).tolist() if losses else []
        bad = [
            f"{name} loss is {'NaN' if math.isnan(v) else v}"
            for name, v in zip(("critic", "actor"), means)
            if not math.isfinite(v)
        ]
        if bad:
            raise Diverged(f"diverged at epoch {self.epoch}: {', '.join(bad)}")
        return means

    @torch.no_grad()
    def evaluate(self) -> float:
        """Mean return of eval_episodes deterministic episodes, tanh(mu); records the histograms."""
        env = self.eval_env
        obs = env.reset()
        total, active = np.zeros(env.num_envs), np.ones(env.num_envs, bool)
        counts = np.zeros_like(self.explore_counts)
        for _ in range(env.max_episode_steps):
            mu, _ = self.sac.policy(torch.as_tensor(obs, device=self.device))
            action = torch.tanh(mu).cpu().numpy()
            step = env.step(action)
            total += step.reward * active
            self._count_actions(counts, action[active])
            active &= ~(step.terminated | step.truncated)
            if not active.any():
                break
            obs = step.obs
        if self.cfg.histograms:
            for source, c in (("exploration", self.explore_counts), ("evaluation", counts)):
                dims, bins = np.nonzero(c)
                self.histograms.extend(
                    dict(epoch=self.epoch, source=source, dim=int(d), bin=int(b), count=int(c[d, b]))
                    for d, b in zip(dims, bins)
                )
        self.explore_counts[:] = 0
        return float(total.mean())

    @staticmethod
    def _count_actions(counts: np.ndarray, action: np.ndarray) -> None:
        bins = np.clip(((action + 1.0) * 0.5 * schema.HIST_BINS).astype(np.int64), 0, schema.HIST_BINS - 1)
        dims = np.broadcast_to(np.arange(action.shape[1]), bins.shape)
        counts += np.bincount((dims * schema.HIST_BINS + bins).ravel(), minlength=counts.size).reshape(counts.shape)

    # -------------------------------------------------------------- files
    def flush(self) -> None:
        schema.write_table(self.run_dir / schema.METRICS, self.metrics, schema.METRICS_SCHEMA)
        schema.write_table(self.run_dir / schema.HISTOGRAMS, self.histograms, schema.HISTOGRAM_SCHEMA)

    def save(self) -> None:
        """Checkpoint and metrics together, so a restart never repeats or skips an epoch."""
        self.flush()
        state = {
            "epoch": self.epoch,
            "env_steps": self.env_steps,
            "wall": self.wall,
            "sac": self.sac.checkpoint(),
            "buffer": self.buffer.state_dict(),
            "env": self.env.state_dict(),
            "eval_env": self.eval_env.state_dict(),
            "obs": self.obs,
            "episode_return": self.episode_return,
            "explore_counts": self.explore_counts,
            "gen": self.gen.get_state(),
            "torch_rng": torch.get_rng_state(),
        }
        schema.atomic_write(self.run_dir / schema.CHECKPOINT, lambda f: save_torch(state, f))
        self.checkpointed = self.epoch
        self.write_status("running")  # after the checkpoint: its epoch is the one a restart continues from

    def finish(self, status: str = "finished", reason: str | None = None) -> dict:
        """The last epoch's files: metrics, policy.pt (and with keep_checkpoint the checkpoint),
        then the final status (finished, or pruned with its reason). Without keep_checkpoint
        no last checkpoint is written: the one of an earlier epoch, if any, stays until the
        run is final (train removes it)."""
        if self.cfg.keep_checkpoint:
            self.save()
        else:
            self.flush()
        self.write_policy()
        return self.write_status(status, reason)

    def write_policy(self) -> None:
        """policy.pt (schema.POLICY): what using or inspecting the agent needs."""
        ones = np.ones(self.act_dim)  # the cart-pole acts in [-1, 1] itself; the others' step scales to their bounds
        low, high = getattr(self.env, "action_low", -ones), getattr(self.env, "action_high", ones)
        policy = {
            "config": self.cfg.to_dict(),
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "action_low": [float(v) for v in low],
            "action_high": [float(v) for v in high],
            "epoch": self.epoch,
            "env_steps": self.env_steps,
            "model": self.sac.policy_state(),
        }
        schema.atomic_write(self.run_dir / schema.POLICY, lambda f: torch.save(policy, f))

    def _restore(self, state: dict) -> None:
        self.epoch, self.env_steps, self.wall = state["epoch"], state["env_steps"], state["wall"]
        self.checkpointed = self.epoch
        self.sac.restore(state["sac"])
        self.buffer.load_state_dict(state["buffer"])
        self.env.load_state_dict(state["env"])
        self.eval_env.load_state_dict(state["eval_env"])
        self.obs, self.episode_return = state["obs"], state["episode_return"]
        self.explore_counts = state["explore_counts"]
        self.gen.set_state(state["gen"])
        torch.set_rng_state(state["torch_rng"])
        # the files may hold epochs after the checkpoint (written by a failed attempt): drop them
        if (self.run_dir / schema.METRICS).exists():
            rows = schema.read_table(self.run_dir / schema.METRICS, schema.METRICS_SCHEMA).to_pylist()
            self.metrics = [r for r in rows if r["epoch"] <= self.epoch]
        if (self.run_dir / schema.HISTOGRAMS).exists():
            rows = schema.read_table(self.run_dir / schema.HISTOGRAMS, schema.HISTOGRAM_SCHEMA).to_pylist()
            self.histograms = [r for r in rows if r["epoch"] <= self.epoch]

    def out_of_space(self) -> NoSpaceLeft:
        """The disk is full: record the run interrupted at its last checkpoint if the disk
        still takes a status.json (otherwise `sweep status` reads a "running" run with no
        process as interrupted all the same); the files past the checkpoint are dropped
        when it continues."""
        error = NoSpaceLeft(self.run_dir, self.checkpointed)
        try:
            self.write_status("interrupted", reason=f"no space left on {error.device}", epoch=self.checkpointed)
        except OSError:
            pass
        return error

    def write_status(self, status: str, reason: str | None = None, epoch: int | None = None) -> dict:
        evals = [r["eval_return"] for r in self.metrics]
        out = {
            "status": status,
            "reason": reason,
            "traceback": None,
            "epoch": self.epoch if epoch is None else epoch,
            "score": None if status == "pruned" else schema.score(evals),
            "updated": now(),
            "pid": os.getpid(),
            "host": socket.gethostname(),
        }
        schema.write_json(self.run_dir / schema.STATUS, out)
        return out


# ----------------------------------------------------------------------------- helpers
def _progress_bar(cfg: RunConfig, start: int, name: str, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=cfg.epochs, initial=start, desc=name, unit="epoch", dynamic_ncols=True, leave=True)


def _postfix(row: dict, cfg: RunConfig, seconds: float, metrics: list[dict]) -> dict:
    last_eval = next((r["eval_return"] for r in reversed(metrics) if r["eval_return"] is not None), None)
    return {
        "steps/s": f"{cfg.n_steps * cfg.num_envs / max(seconds, 1e-9):.0f}",
        "eval": "-" if last_eval is None else f"{last_eval:.1f}",
    }
