"""SAC (Algorithm 1, Chapter 3.1) with OAC's lower-bound target (eq. 3.9/3.10): the
networks, the observation normalizer, the replay buffer and one gradient update.

Everything lives on one device as tensors; nothing here loops over environments or
samples in Python. The update computes its gradients by hand (backpropagation through
the activations its forward pass kept, `EnsembleMLP.backward`) instead of building an
autograd graph: the same numbers as autograd (tests/test_sac.py), 1.27x (one thread) to
1.48x (two) faster on a CPU, where an autograd step of these small networks is largely
per-op overhead (BENCHMARKS.md, section 6)."""

from __future__ import annotations

import ctypes
import math
import sys
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from agents.config import RunConfig
from agents.exploration import confidence_bound


def keep_freed_memory() -> None:
    """Tell glibc to keep freed blocks in the heap. By default it returns blocks over
    128 KiB to the OS, so every fresh (batch, 256) activation of an update page-faults
    anew: ~400-600 faults, ~1 ms of a ~7 ms update at batch 256 on a CPU. Process-wide
    (train() calls it); a no-op off Linux/glibc."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # musl or another libc
        return
    m_trim_threshold, m_mmap_threshold = -1, -3  # <malloc.h>
    libc.mallopt(m_mmap_threshold, 64 << 20)  # blocks up to 64 MiB from the heap, not from mmap
    libc.mallopt(m_trim_threshold, 256 << 20)  # and the heap not trimmed below 256 MiB free


class EnsembleMLP(nn.Module):
    """`ensemble` ReLU MLPs of one shape evaluated as one: layer l's weights of all members
    are one (E, in, out) tensor, so each layer is one batched matmul for all of them. All weights
    and biases are views into one flat parameter, so Adam and the Polyak average are one op
    each, and the gradient by hand is written into views of one flat `.grad`.
    Initialized like `nn.Linear` (uniform in +-1/sqrt(fan_in))."""

    def __init__(self, sizes: list[int], ensemble: int = 1):
        super().__init__()
        self.ensemble = ensemble
        self.shapes = [((ensemble, i, o), (ensemble, 1, o)) for i, o in zip(sizes[:-1], sizes[1:])]
        self.flat = nn.Parameter(torch.empty(sum(math.prod(w) + math.prod(b) for w, b in self.shapes)))
        self._views: list[list[tuple[Tensor, Tensor]]] = []
        with torch.no_grad():
            for (w, b), fan_in in zip(self._split(self.flat), sizes[:-1]):
                bound = 1.0 / math.sqrt(fan_in)  # nn.Linear's default (kaiming_uniform with a = sqrt(5))
                w.uniform_(-bound, bound)
                b.uniform_(-bound, bound)

    def layers(self, flat: Tensor) -> list[tuple[Tensor, Tensor]]:
        """(weight (E, in, out), bias (E, 1, out)) of each layer as views into `flat` (the
        parameter or its gradient). Outside autograd the views are made once per storage
        and kept: an update would otherwise spend ~0.1 ms making them."""
        if flat.requires_grad and torch.is_grad_enabled():
            return self._split(flat)
        if torch.compiler.is_compiling():  # storage addresses do not trace; views cost nothing there
            return self._split(flat.detach())
        storage = flat.untyped_storage().data_ptr()
        for views in self._views:  # each entry keeps its storage alive, so an address names one storage
            if views[0][0].untyped_storage().data_ptr() == storage and views[0][0].dtype == flat.dtype:
                return views
        self._views = [*self._views[-1:], self._split(flat.detach())]  # the parameter's and the gradient's
        return self._views[-1]

    def _split(self, flat: Tensor) -> list[tuple[Tensor, Tensor]]:
        views, at = [], 0
        for w, b in self.shapes:
            nw, nb = math.prod(w), math.prod(b)
            views.append((flat[at : at + nw].view(w), flat[at + nw : at + nw + nb].view(b)))
            at += nw + nb
        return views

    def forward(self, x: Tensor) -> Tensor:
        """x (M, in), the same input for every member, or (E, M, in) -> (E, M, out)."""
        return self.forward_cached(x)[0]

    def forward_cached(self, x: Tensor) -> tuple[Tensor, list[Tensor]]:
        """The output and the input of every layer (what the gradient by hand needs)."""
        h = x.expand(self.ensemble, *x.shape) if x.dim() == 2 else x
        layers, inputs = self.layers(self.flat), []
        for i, (w, b) in enumerate(layers):
            inputs.append(h)
            h = torch.bmm(h, w).add_(b)  # (a little faster than baddbmm here)
            if i < len(layers) - 1:
                h = h.relu_()  # in place: the backward needs each layer's input, not its pre-activation
        return h, inputs

    def backward(
        self, inputs: list[Tensor], d_out: Tensor, weights: bool = True, input_grad: bool = False
    ) -> Tensor | None:
        """Backpropagation by hand of d loss / d output (E, M, out) through `forward_cached`:
        d loss / d flat into `self.flat.grad` (overwritten) when `weights`; returns
        d loss / d input (E, M, in) when `input_grad`."""
        layers = self.layers(self.flat)
        if weights and self.flat.grad is None:
            self.flat.grad = torch.empty_like(self.flat)
        grads = self.layers(self.flat.grad) if weights else None
        d = d_out
        for i in reversed(range(len(layers))):
            h = inputs[i]
            if grads is not None:
                torch.bmm(h.transpose(1, 2), d, out=grads[i][0])  # dW = h^T d
                torch.sum(d, dim=1, keepdim=True, out=grads[i][1])  # db = sum over rows
            if i == 0 and not input_grad:
                return None
            d = torch.bmm(d, layers[i][0].transpose(1, 2))  # dh = d W^T
            if i > 0:  # ReLU: no gradient where its output is 0 (in place into d)
                torch.ops.aten.threshold_backward.grad_input(d, h, 0.0, grad_input=d)
        return d


class Adam:
    """Adam on one tensor (a network's flat parameter, or the log-temperature):
    torch.optim.Adam's fused kernel called directly, with the same arithmetic and defaults
    (tests/test_sac.py). torch.optim's per-step bookkeeping costs about as much as the
    kernel for networks this small (~65 us of a ~70 us step on a CPU, 3 steps an update).
    Under torch.compile (`RunConfig.compile`) the same formula is written out, for the
    compiler to fuse (the fused kernel does not trace)."""

    def __init__(self, param: nn.Parameter, lr: float, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8):
        self.param, self.lr, self.betas, self.eps = param, lr, betas, eps
        self.state: dict[str, Tensor] = {}

    def prepare(self) -> None:
        """The moments, the step count (shape (1,): see SAC.log_alpha) and the gradient buffer,
        made once, on the parameter's device."""
        if not self.state:
            self.state = {
                "step": torch.zeros(1, device=self.param.device),
                "exp_avg": torch.zeros_like(self.param),
                "exp_avg_sq": torch.zeros_like(self.param),
            }
        if self.param.grad is None:
            self.param.grad = torch.zeros_like(self.param)

    def step(self) -> None:
        self.prepare()
        st, grad, (b1, b2) = self.state, self.param.grad, self.betas
        st["step"].add_(1)  # the kernel reads the step count; torch.optim increments it first, too
        if torch.compiler.is_compiling():
            st["exp_avg"].lerp_(grad, 1 - b1)
            st["exp_avg_sq"].mul_(b2).addcmul_(grad, grad, value=1 - b2)
            t = st["step"].to(grad.dtype)
            denom = (st["exp_avg_sq"].sqrt() / (1 - b2**t).sqrt()).add_(self.eps)
            self.param.detach().addcdiv_(st["exp_avg"], denom * (1 - b1**t), value=-self.lr)
            return
        torch._fused_adam_(
            [self.param.detach()],
            [grad],
            [st["exp_avg"]],
            [st["exp_avg_sq"]],
            [],
            [st["step"]],
            lr=self.lr,
            beta1=b1,
            beta2=b2,
            weight_decay=0.0,
            eps=self.eps,
            amsgrad=False,
            maximize=False,
        )

    def state_dict(self) -> dict[str, Tensor]:
        return dict(self.state)

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        state = {k: v.to(self.param.device) for k, v in state.items()}
        if self.state:  # in place: a compiled update holds these tensors
            for k, v in state.items():
                self.state[k].copy_(v)
        else:
            self.state = state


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
        # in place (a compiled update holds these tensors)
        self.var.copy_((self.var * self.count + var * n + delta**2 * self.count * n / total) / total)
        self.mean += delta * n / total
        self.count.copy_(total)

    def forward(self, x: Tensor) -> Tensor:
        if not self.enabled:
            return x
        return ((x - self.mean) / torch.sqrt(self.var + 1e-5)).clamp(-self.clip, self.clip)


class Actor(nn.Module):
    """Tanh-Gaussian policy: pre-tanh mean and std, the log-std squashed into [min, max]."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], log_std_min: float, log_std_max: float):
        super().__init__()
        self.net = EnsembleMLP([obs_dim, *hidden, 2 * act_dim])
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        out = self.net(obs.reshape(-1, obs.shape[-1]))[0]
        return self.heads(out.reshape(*obs.shape[:-1], -1))

    def heads(self, out: Tensor) -> tuple[Tensor, Tensor]:
        """The network's output (..., 2d) -> pre-tanh mean and std."""
        mu, raw = out.chunk(2, dim=-1)
        return mu, self.log_std(raw).exp()

    def log_std(self, raw: Tensor) -> Tensor:
        return self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (torch.tanh(raw) + 1)


def tanh_gaussian(mu: Tensor, std: Tensor, eps: Tensor, log_std: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """The reparameterized action tanh(u), u = mu + std eps, in [-1, 1] and its log-probability
    sum(-eps^2/2 - log std - log(2 pi)/2 - log(1 - tanh(u)^2)), with the stable form
    log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))."""
    u = torch.addcmul(mu, std, eps)
    log_std = std.log() if log_std is None else log_std
    log_1m_tanh2 = 2 * (math.log(2) - u - nn.functional.softplus(-2 * u))
    log_prob = -(torch.addcmul(log_std, eps, eps, value=0.5) + log_1m_tanh2).sum(-1)
    return torch.tanh(u), log_prob - 0.5 * math.log(2 * math.pi) * eps.shape[-1]


class Critics(nn.Module):
    """The twin critics Q1, Q2 of (observation, action in [-1, 1]): one EnsembleMLP of two
    members, so each layer of both is one kernel call."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.net = EnsembleMLP([obs_dim + act_dim, *hidden, 1], ensemble=2)

    def forward(self, obs: Tensor, action: Tensor) -> tuple[Tensor, Tensor]:
        x = torch.cat([obs, action], -1)
        q = self.net(x.reshape(-1, x.shape[-1])).reshape(2, *x.shape[:-1])
        return q[0], q[1]


class ReplayBuffer:
    """A ring buffer of transitions on the training device, with the online/offline mix of
    Chapter 5.3: a fraction `online_fraction` of each batch comes from the newest
    `online_size` transitions (eq. 5.4), the rest uniformly from the whole buffer (eq. 5.5).
    One row per transition (obs, action, reward, next_obs, terminated side by side), so a
    batch is one gather."""

    FIELDS = ("obs", "action", "reward", "next_obs", "terminated")

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, device: torch.device):
        self.capacity, self.device, self.ptr, self.size = capacity, device, 0, 0
        self.widths = (obs_dim, act_dim, 1, obs_dim, 1)
        self.data = torch.zeros(capacity, sum(self.widths), device=device)

    def add(self, obs: Tensor, action: Tensor, reward: Tensor, next_obs: Tensor, terminated: Tensor) -> None:
        n = obs.shape[0]
        idx = (self.ptr + torch.arange(n, device=self.device)) % self.capacity
        self.data[idx] = torch.cat(
            [v.to(self.device, torch.float32).reshape(n, -1) for v in (obs, action, reward, next_obs, terminated)], 1
        )
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(
        self, batch_size: int, generator: torch.Generator, online_fraction: float = 0.0, online_size: int = 0
    ) -> tuple[Tensor, ...]:
        """(obs, action, reward, next_obs, terminated) of `batch_size` transitions."""
        n_online = int(round(batch_size * online_fraction)) if online_fraction > 0 else 0
        uniform = torch.randint(0, self.size, (batch_size - n_online,), generator=generator, device=self.device)
        if n_online:
            newest = min(online_size, self.size)
            back = torch.randint(0, newest, (n_online,), generator=generator, device=self.device)
            online = (self.ptr - 1 - back) % self.capacity
            idx = torch.cat([online, uniform])
        else:
            idx = uniform
        obs, action, reward, next_obs, terminated = self.data[idx].split(self.widths, dim=1)
        return obs, action, reward.squeeze(1), next_obs, terminated.squeeze(1)

    def state_dict(self) -> dict:
        # the filled part in its physical layout, so a restored buffer samples the same transitions
        return {"ptr": self.ptr, "size": self.size, "data": self.data[: self.size].cpu().clone()}

    def load_state_dict(self, state: dict) -> None:
        self.size, self.ptr = state["size"], state["ptr"]
        self.data[: self.size] = state["data"].to(self.device)


# What an update measures of itself besides its losses (Losses.stats, in this order): the
# metrics columns of the same names (agents.schema.METRICS_SCHEMA; the training loop averages
# them over an epoch's updates). Reductions of tensors the update computes anyway: recording
# them draws no random number and changes no value the update computes.
UPDATE_STATS = ("q_mean", "q_gap", "td_abs", "entropy", "sigma", "obs_clip_fraction", "terminal_fraction")


@dataclass
class Losses:
    critic: Tensor
    actor: Tensor
    alpha: Tensor
    stats: Tensor  # (len(UPDATE_STATS),): this update's diagnostics, on the learner's device


class SAC(nn.Module):
    """The learner: actor, twin critics with targets, temperature, and their optimizers."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: RunConfig):
        super().__init__()
        self.cfg, self.act_dim = cfg, act_dim
        self.normalizer = Normalizer(obs_dim, cfg.normalize_obs)
        self.actor = Actor(obs_dim, act_dim, cfg.hidden, cfg.log_std_min, cfg.log_std_max)
        self.critics = Critics(obs_dim, act_dim, cfg.hidden)
        self.target_critics = Critics(obs_dim, act_dim, cfg.hidden)
        self.target_critics.load_state_dict(self.critics.state_dict())
        self.target_critics.requires_grad_(False)
        # shape (1,), not (): torch.compile drops in-place updates of 0-d tensors (torch 2.13)
        self.log_alpha = nn.Parameter(torch.tensor([math.log(cfg.init_alpha)]))
        self.target_entropy = -float(act_dim)
        self.register_buffer("_plus_minus", torch.tensor([1.0, -1.0]).view(2, 1, 1), persistent=False)
        self.actor_opt = Adam(self.actor.net.flat, cfg.lr_actor)
        self.critic_opt = Adam(self.critics.net.flat, cfg.lr_critic)
        self.alpha_opt = Adam(self.log_alpha, cfg.lr_alpha)
        # torch.compile(self.update_with_noise) and torch.compile(self.update_stats), made at the first
        # update when cfg.compile (None until then, and always without it: what tests/test_sac.py checks)
        self.compiled_update = None
        self.compiled_stats = None

    @property
    def alpha(self) -> Tensor:
        return self.log_alpha.exp()

    def policy(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """pi_T at raw observations: pre-tanh mean and std."""
        return self.actor(self.normalizer(obs))

    def q_fn(self, obs: Tensor):
        """The critics as the exploration strategies want them: pre-tanh actions (S, N, d)
        at the N observations -> (Q1, Q2), each (S, N), evaluated at tanh(a). It also offers
        `ucb_and_grad(pre_tanh, beta_ub)`: Q_UCB and its gradient w.r.t. the pre-tanh action,
        by hand (agents.exploration uses it instead of autograd; tests/test_sac.py)."""
        x = self.normalizer(obs)

        def q(pre_tanh: Tensor) -> tuple[Tensor, Tensor]:
            return self.critics(x.expand(pre_tanh.shape[0], *x.shape), torch.tanh(pre_tanh))

        @torch.no_grad()
        def ucb_and_grad(pre_tanh: Tensor, beta_ub: float) -> tuple[Tensor, Tensor]:
            a = torch.tanh(pre_tanh)
            inp = torch.cat([x.expand(a.shape[0], *x.shape), a], -1)
            qv, inputs = self.critics.net.forward_cached(inp.reshape(-1, inp.shape[-1]))
            ucb = confidence_bound(qv[0, :, 0], qv[1, :, 0], beta_ub)  # eq. 3.6
            d_a = self._action_grad(inputs, self._bound_grad(qv, beta_ub, 1.0))
            return ucb.reshape(a.shape[:-1]), (d_a * (1 - a.reshape(d_a.shape) ** 2)).reshape(a.shape)

        q.ucb_and_grad = ucb_and_grad
        return q

    def _bound_grad(self, q: Tensor, beta: float, scale: float) -> Tensor:
        """d (scale * sum of mu_Q + beta sigma_Q) / d(Q1, Q2) at q (2, M, 1):
        scale (1/2 +- beta/2 sign(Q1 - Q2)), as autograd gives it (sign(0) = 0)."""
        return torch.sign(q[:1] - q[1:]).mul_(0.5 * beta * scale) * self._plus_minus + 0.5 * scale

    def _action_grad(self, inputs: list[Tensor], d_q: Tensor) -> Tensor:
        """d / d action (M, d) of a loss with d loss / d(Q1, Q2) = d_q (2, M, 1), through both
        critics (whose input is [observation, action])."""
        return self.critics.net.backward(inputs, d_q, weights=False, input_grad=True)[..., -self.act_dim :].sum(0)

    def td_target(
        self,
        reward: Tensor,
        next_obs: Tensor,
        next_action: Tensor,
        next_log_prob: Tensor,
        terminated: Tensor,
        alpha: Tensor,
    ) -> Tensor:
        """eq. 3.10 at normalized next observations: r + gamma (1 - terminated)
        (Q_LCB(s', a') - alpha log pi(a'|s')) from the target critics; no bootstrap past a
        termination, a bootstrap past a truncation."""
        q_lcb = confidence_bound(*self.target_critics(next_obs, next_action), self.cfg.beta_lb)
        return reward + self.cfg.gamma * (1.0 - terminated) * (q_lcb - alpha * next_log_prob)

    def update(self, batch: tuple[Tensor, ...], generator: torch.Generator) -> Losses:
        """One gradient step of the critics, the actor and the temperature (Alg. 1, lines 11-13).
        With `cfg.compile` the same code runs through torch.compile (compiled at the first
        call); the one random draw stays outside it, since generators do not trace."""
        obs = batch[0]
        eps = torch.randn((2 * obs.shape[0], self.act_dim), generator=generator, device=obs.device, dtype=obs.dtype)
        for opt in (self.critic_opt, self.actor_opt, self.alpha_opt):
            opt.prepare()
        step, stats = self.update_with_noise, self.update_stats
        if self.cfg.compile:
            if self.compiled_update is None:
                self.compiled_update = torch.compile(self.update_with_noise)
                self.compiled_stats = torch.compile(self.update_stats)
            step, stats = self.compiled_update, self.compiled_stats
        with torch.no_grad():
            critic, actor, alpha, parts = step(batch, eps)
            # the stats apart from the step (compiled apart): inside it they would change how the
            # compiler fuses the update's kernels, and so the last bits of what it learns
            return Losses(critic, actor, alpha, stats(*parts, batch[4]))

    def update_with_noise(
        self, batch: tuple[Tensor, ...], eps: Tensor
    ) -> tuple[Tensor, Tensor, Tensor, tuple[Tensor, ...]]:
        """`update` with its noise eps (2B, d) given: the first B rows are the actor's, the rest the target's.
        Returns the critic, actor and temperature losses and the tensors `update_stats` reads (but the
        terminations). What torch.compile compiles (cfg.compile); public, with `update_stats`, because
        the tests replace the two to show that the stats change no bit of what an update learns."""
        cfg, n = self.cfg, batch[0].shape[0]
        obs, action, reward, next_obs, terminated = batch
        alpha = self.log_alpha.exp()

        # pi at s (the actor's step) and at s' (the target) in one pass of the actor
        x = self.normalizer(torch.cat([obs, next_obs]))
        out, actor_inputs = self.actor.net.forward_cached(x)
        mu, raw = out[0].chunk(2, dim=-1)
        log_std = self.actor.log_std(raw)
        std = log_std.exp()
        a, log_prob = tanh_gaussian(mu, std, eps, log_std)
        s = x[:n]

        # critics: eq. 3.3, the squared error of both to the target of eq. 3.10
        target = self.td_target(reward, x[n:], a[n:], log_prob[n:], terminated, alpha)
        q, inputs = self.critics.net.forward_cached(torch.cat([s, action], -1))
        err = q - target.unsqueeze(-1)  # (2, B, 1)
        critic_loss = err.pow(2).sum() / n
        q_data = q  # the critics at the batch's (s, a), for the stats (with err, which the next line scales)
        self.critics.net.backward(inputs, err.mul_(2.0 / n))
        self._step(self.critic_opt, self.critics.net.flat)

        # actor: eq. 3.4, E[alpha log pi(a|s) - Q_LCB(s, a)] with the updated critics
        a, log_prob, eps, std = a[:n], log_prob[:n], eps[:n], std[:n]
        q, inputs = self.critics.net.forward_cached(torch.cat([s, a], -1))
        q1, q2 = q[0, :, 0], q[1, :, 0]
        actor_loss = (alpha * log_prob - confidence_bound(q1, q2, cfg.beta_lb)).mean()
        d_a = self._action_grad(inputs, self._bound_grad(q, cfg.beta_lb, -1.0 / n))
        # through a = tanh(u), u = mu + std eps, and log pi, whose d/du = 2 tanh(u) and d/d log std = -1
        alpha_n = alpha / n
        d_u = torch.addcmul(d_a * (1 - a * a), a, alpha_n, value=2.0)
        d_log_std = d_u * eps * std - alpha_n
        t = torch.tanh(raw[:n])
        d_raw = d_log_std.mul_(0.5 * (cfg.log_std_max - cfg.log_std_min)) * (1 - t * t)
        self.actor.net.backward([h[:, :n] for h in actor_inputs], torch.cat([d_u, d_raw], -1).unsqueeze(0))
        self._step(self.actor_opt, self.actor.net.flat)

        # the temperature's loss -(log_alpha (log pi + H)).mean() has the gradient -(log pi + H).mean()
        entropy_gap = (log_prob + self.target_entropy).mean()
        alpha_loss = -(self.log_alpha * entropy_gap)
        self.log_alpha.grad.copy_(-entropy_gap)
        self.alpha_opt.step()

        # Polyak averaging of the target critics: one op on the flat parameters
        self.target_critics.net.flat.lerp_(self.critics.net.flat, cfg.tau)

        return critic_loss, actor_loss, alpha_loss, (q_data, err, log_prob, std, x)

    def update_stats(
        self, q: Tensor, d_q: Tensor, log_prob: Tensor, std: Tensor, x: Tensor, terminated: Tensor
    ) -> Tensor:
        """UPDATE_STATS of one update, from its tensors (read, never written): the critics (2, B, 1) at the
        batch's (s, a) before their step and the critic loss's gradient d_q = (2 / B) (Q_i - y) (2, B, 1); the
        actor's sampled log pi (B,) and std (B, d) at s; the normalized observations (2B, obs_dim) of s and s';
        the terminations (B,). Without normalization the clip fraction has no meaning: 0 here, null in the metrics.
        (The TD error is read from d_q, not from the target y: a compiled update that gives y out fuses its
        kernels otherwise, and learns other last bits.)"""
        clip = (x.abs() >= self.normalizer.clip).to(x.dtype).mean() if self.normalizer.enabled else x.new_zeros(())
        td = d_q.abs().mean() * (q.shape[1] / 2)
        return torch.stack(
            [q.mean(), (q[0] - q[1]).abs().mean(), td, -log_prob.mean(), std.mean(), clip, terminated.mean()]
        )

    def _step(self, opt: Adam, flat: Tensor) -> None:
        if self.cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(flat, self.cfg.grad_clip)
        opt.step()

    def checkpoint(self) -> dict:
        return {
            "model": self.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict(),
        }

    def restore(self, state: dict) -> None:
        self.load_state_dict(state["model"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])

    # What a finished run keeps of the learner (schema.POLICY): acting needs the normalizer and
    # the actor, inspecting it the critics and the temperature; the target critics and the
    # optimizers serve only further learning.
    POLICY_PARTS = ("normalizer", "actor", "critics", "log_alpha")

    def policy_state(self) -> dict[str, Tensor]:
        """The state dict of POLICY_PARTS (SAC's keys), on the CPU."""
        return {k: v.detach().cpu() for k, v in self.state_dict().items() if k.split(".")[0] in self.POLICY_PARTS}

    def load_policy_state(self, state: dict[str, Tensor]) -> None:
        """policy_state()'s tensors into this learner; the target critics become copies of the critics."""
        missing, unexpected = self.load_state_dict(state, strict=False)
        missing = [k for k in missing if k.split(".")[0] in self.POLICY_PARTS]
        if missing or unexpected:
            raise KeyError(
                f"not a policy state of this learner: {', '.join(missing)} missing"
                + (f", {', '.join(unexpected)} unexpected" if unexpected else "")
            )
        self.target_critics.load_state_dict(self.critics.state_dict())
