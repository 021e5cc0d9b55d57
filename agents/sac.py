"""SAC (Algorithm 1, Chapter 3.1) with OAC's lower-bound target (eq. 3.9/3.10): the
networks, the observation normalizer, the replay buffer and one gradient update.

Everything lives on one device as tensors; nothing here loops over environments or
samples in Python."""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from agents.config import RunConfig


def mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU(inplace=True))  # in place: Linear's backward needs its input, not its output
    return nn.Sequential(*layers)


class Normalizer(nn.Module):
    """Running mean and variance of the observations (rl_games' RunningMeanStd)."""

    def __init__(self, dim: int, enabled: bool = True, clip: float = 5.0):
        super().__init__()
        self.enabled, self.clip = enabled, clip
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.tensor(1e-4))

    @torch.no_grad()
    def update(self, x: Tensor) -> None:
        if not self.enabled:
            return
        n = x.shape[0]
        mean, var = x.mean(0), x.var(0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.var = (self.var * self.count + var * n + delta ** 2 * self.count * n / total) / total
        self.count = total

    def forward(self, x: Tensor) -> Tensor:
        if not self.enabled:
            return x
        return ((x - self.mean) / torch.sqrt(self.var + 1e-5)).clamp(-self.clip, self.clip)


class Actor(nn.Module):
    """Tanh-Gaussian policy: pre-tanh mean and std, the log-std squashed into [min, max]."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], log_std_min: float, log_std_max: float):
        super().__init__()
        self.net = mlp([obs_dim, *hidden, 2 * act_dim])
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        mu, raw = self.net(obs).chunk(2, dim=-1)
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (torch.tanh(raw) + 1)
        return mu, log_std.exp()


def tanh_gaussian_sample(mu: Tensor, std: Tensor, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
    """A reparameterized action in [-1, 1] and its log-probability (tanh change of variables)."""
    u = mu + std * torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
    log_prob = (-0.5 * ((u - mu) / std) ** 2 - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
    log_prob = log_prob - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1)  # log(1 - tanh(u)^2)
    return torch.tanh(u), log_prob


class Critics(nn.Module):
    """The twin critics Q1, Q2 of (observation, action in [-1, 1]), evaluated as one batched
    ensemble: layer l's weights of both critics stacked into one (2, in, out) tensor, so each
    layer is one `baddbmm` for both (half the kernel calls of two `nn.Sequential`s, and one
    Adam/Polyak tensor per layer instead of two). Initialized like `nn.Linear`."""

    ENSEMBLE = 2

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        sizes = [obs_dim + act_dim, *hidden, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            bound = 1.0 / math.sqrt(fan_in)  # nn.Linear's default (kaiming_uniform with a = sqrt(5))
            self.weights.append(nn.Parameter(torch.empty(self.ENSEMBLE, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(self.ENSEMBLE, 1, fan_out).uniform_(-bound, bound)))

    def forward(self, obs: Tensor, action: Tensor) -> tuple[Tensor, Tensor]:
        x = torch.cat([obs, action], -1)
        lead = x.shape[:-1]
        h = x.reshape(1, -1, x.shape[-1]).expand(self.ENSEMBLE, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = h.relu_()  # in place: baddbmm's backward needs its inputs, not its output
        q = h.reshape(self.ENSEMBLE, *lead)
        return q[0], q[1]


def confidence_bound(q1: Tensor, q2: Tensor, beta: float) -> Tensor:
    """mu_Q + beta sigma_Q (eq. 3.6 with beta_UB, eq. 3.9 with beta_LB)."""
    return 0.5 * (q1 + q2) + beta * 0.5 * (q1 - q2).abs()


class ReplayBuffer:
    """A ring buffer of transitions on the training device, with the online/offline mix of
    Chapter 5.3: a fraction `online_fraction` of each batch comes from the newest
    `online_size` transitions (eq. 5.4), the rest uniformly from the whole buffer (eq. 5.5)."""

    FIELDS = ("obs", "action", "reward", "next_obs", "terminated")

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, device: torch.device):
        self.capacity, self.device, self.ptr, self.size = capacity, device, 0, 0
        self.obs = torch.zeros(capacity, obs_dim, device=device)
        self.action = torch.zeros(capacity, act_dim, device=device)
        self.reward = torch.zeros(capacity, device=device)
        self.next_obs = torch.zeros(capacity, obs_dim, device=device)
        self.terminated = torch.zeros(capacity, device=device)

    def add(self, obs: Tensor, action: Tensor, reward: Tensor, next_obs: Tensor, terminated: Tensor) -> None:
        n = obs.shape[0]
        idx = (self.ptr + torch.arange(n, device=self.device)) % self.capacity
        for name, value in zip(self.FIELDS, (obs, action, reward, next_obs, terminated)):
            getattr(self, name)[idx] = value.to(self.device, torch.float32)
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, generator: torch.Generator, online_fraction: float = 0.0,
               online_size: int = 0) -> tuple[Tensor, ...]:
        n_online = int(round(batch_size * online_fraction)) if online_fraction > 0 else 0
        uniform = torch.randint(0, self.size, (batch_size - n_online,), generator=generator, device=self.device)
        if n_online:
            newest = min(online_size, self.size)
            back = torch.randint(0, newest, (n_online,), generator=generator, device=self.device)
            online = (self.ptr - 1 - back) % self.capacity
            idx = torch.cat([online, uniform])
        else:
            idx = uniform
        return tuple(getattr(self, name)[idx] for name in self.FIELDS)

    def state_dict(self) -> dict:
        # the filled part in its physical layout, so a restored buffer samples the same transitions
        return {"ptr": self.ptr, "size": self.size, **{k: getattr(self, k)[: self.size].cpu() for k in self.FIELDS}}

    def load_state_dict(self, state: dict) -> None:
        self.size, self.ptr = state["size"], state["ptr"]
        for name in self.FIELDS:
            getattr(self, name)[: self.size] = state[name].to(self.device)


@dataclass
class Losses:
    critic: Tensor
    actor: Tensor
    alpha: Tensor


class SAC(nn.Module):
    """The learner: actor, twin critics with targets, temperature, and their optimizers."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: RunConfig):
        super().__init__()
        self.cfg = cfg
        self.normalizer = Normalizer(obs_dim, cfg.normalize_obs)
        self.actor = Actor(obs_dim, act_dim, cfg.hidden, cfg.log_std_min, cfg.log_std_max)
        self.critics = Critics(obs_dim, act_dim, cfg.hidden)
        self.target_critics = Critics(obs_dim, act_dim, cfg.hidden)
        self.target_critics.load_state_dict(self.critics.state_dict())
        self.target_critics.requires_grad_(False)
        self._params, self._target_params = list(self.critics.parameters()), list(self.target_critics.parameters())
        self.log_alpha = nn.Parameter(torch.tensor(math.log(cfg.init_alpha)))
        self.target_entropy = -float(act_dim)
        # fused Adam: one kernel for all of an optimizer's tensors instead of ~10 ops per tensor
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor, fused=True)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=cfg.lr_critic, fused=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.lr_alpha, fused=True)

    @property
    def alpha(self) -> Tensor:
        return self.log_alpha.exp()

    def policy(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """pi_T at raw observations: pre-tanh mean and std."""
        return self.actor(self.normalizer(obs))

    def q_fn(self, obs: Tensor):
        """The critics as the exploration strategies want them: pre-tanh actions (S, N, d)
        at the N observations -> (Q1, Q2), each (S, N), evaluated at tanh(a)."""
        x = self.normalizer(obs)

        def q(pre_tanh: Tensor) -> tuple[Tensor, Tensor]:
            return self.critics(x.expand(pre_tanh.shape[0], *x.shape), torch.tanh(pre_tanh))
        return q

    def update(self, batch: tuple[Tensor, ...], generator: torch.Generator) -> Losses:
        """One gradient step of the critics, the actor and the temperature (Alg. 1, lines 11-13)."""
        cfg = self.cfg
        obs, action, reward, next_obs, terminated = batch
        obs, next_obs = self.normalizer(obs), self.normalizer(next_obs)
        alpha = self.alpha.detach()

        with torch.no_grad():  # eq. 3.10: bootstrap unless the transition terminated
            mu, std = self.actor(next_obs)
            next_action, next_log_prob = tanh_gaussian_sample(mu, std, generator)
            q_lcb = confidence_bound(*self.target_critics(next_obs, next_action), cfg.beta_lb)
            target = reward + cfg.gamma * (1.0 - terminated) * (q_lcb - alpha * next_log_prob)
        q1, q2 = self.critics(obs, action)
        critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)  # eq. 3.3
        self._step(self.critic_opt, critic_loss, self.critics)

        self.critics.requires_grad_(False)
        mu, std = self.actor(obs)
        new_action, log_prob = tanh_gaussian_sample(mu, std, generator)
        actor_loss = (alpha * log_prob - confidence_bound(*self.critics(obs, new_action), cfg.beta_lb)).mean()  # eq. 3.4
        self._step(self.actor_opt, actor_loss, self.actor)
        self.critics.requires_grad_(True)

        # the temperature's loss -(log_alpha (log pi + H)).mean() has the gradient -(log pi + H).mean():
        # set it directly (no autograd pass for one scalar)
        entropy_gap = (log_prob.detach() + self.target_entropy).mean()
        alpha_loss = -(self.log_alpha.detach() * entropy_gap)
        self.log_alpha.grad = -entropy_gap.reshape(self.log_alpha.shape)
        self.alpha_opt.step()

        with torch.no_grad():  # Polyak averaging of the target critics
            torch._foreach_lerp_(self._target_params, self._params, cfg.tau)
        return Losses(critic_loss.detach(), actor_loss.detach(), alpha_loss.detach())

    def _step(self, opt: torch.optim.Optimizer, loss: Tensor, module: nn.Module | None) -> None:
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if module is not None and self.cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(module.parameters(), self.cfg.grad_clip)
        opt.step()

    def checkpoint(self) -> dict:
        return {"model": self.state_dict(), "actor_opt": self.actor_opt.state_dict(),
                "critic_opt": self.critic_opt.state_dict(), "alpha_opt": self.alpha_opt.state_dict()}

    def restore(self, state: dict) -> None:
        self.load_state_dict(state["model"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
