"""A finished run's agent, to use or inspect it: `load_policy(run)` reads its policy.pt
(agents.schema.POLICY) into the learner of agents.sac and acts with the deterministic
policy tanh(mu), the action the evaluations play.

    from agents.policy import load_policy
    policy = load_policy("results/train/RUN")     # a run directory, or its policy.pt
    action = policy.act(obs)                      # (N, obs_dim) or (obs_dim,) -> the env's bounds
    policy.sac.critics, policy.temperature        # the twin critics and alpha, to inspect

docs/commands.md ("Using a trained agent") plays one episode with it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from agents import schema
from agents.config import RunConfig, make_config
from agents.sac import SAC


class Policy:
    """A trained agent: `act(obs)` is tanh(mu) of its actor at `obs`, mapped from [-1, 1] to
    the env's action bounds as the env's step maps it ((high + low) / 2 + (high - low) / 2 a).
    `sac` is the learner with the run's normalizer, actor, critics and temperature (its target
    critics are copies of the critics; it has no optimizer state to learn on with)."""

    def __init__(self, state: dict, device: str | torch.device = "cpu"):
        self.config: RunConfig = make_config(state["config"])
        self.env: str = self.config.env
        self.obs_dim, self.act_dim = int(state["obs_dim"]), int(state["act_dim"])
        self.epoch, self.env_steps = state.get("epoch"), state.get("env_steps")
        self.device = torch.device(device)
        self.sac = SAC(self.obs_dim, self.act_dim, self.config)
        self.sac.load_policy_state(state["model"])
        self.sac.to(self.device).requires_grad_(False)
        low = torch.tensor(state["action_low"], dtype=torch.float64, device=self.device)
        high = torch.tensor(state["action_high"], dtype=torch.float64, device=self.device)
        self.action_low, self.action_high = low.cpu().numpy(), high.cpu().numpy()
        self._center, self._half = (high + low) / 2, (high - low) / 2

    @property
    def temperature(self) -> float:
        """alpha, the entropy temperature the run ended with."""
        return float(self.sac.alpha.item())

    @torch.no_grad()
    def act(self, obs: np.ndarray | Tensor) -> np.ndarray | Tensor:
        """The deterministic action at raw observations (N, obs_dim) or one (obs_dim,): float32,
        in the env's bounds; a numpy array for an array (or a list), a tensor for a tensor."""
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        mu, _ = self.sac.policy(x)
        action = (self._center + self._half * torch.tanh(mu).double()).float()
        return action if isinstance(obs, Tensor) else action.cpu().numpy()


def load_policy(path: str | Path, device: str | torch.device = "cpu") -> Policy:
    """The agent of a finished run: `path` is its run directory or its policy.pt."""
    path = Path(path)
    if path.is_dir():
        path = path / schema.POLICY
    if not path.is_file():
        raise schema.RunFileError(f"{path}: missing (a run writes it when it has finished)")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise schema.RunFileError(
            f"{path}: not a policy file ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"
        ) from None
    return Policy(state, device)
