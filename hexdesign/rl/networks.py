"""Networks for S seeds at once: stacked weights and batched matmuls, so one kernel serves every seed.

Seed s only ever touches slice s of each parameter, so its gradients, Adam moments and updates are
exactly those it would have alone.
"""

from __future__ import annotations

import math

import torch
from torch import nn


class _StackedLinear(torch.autograd.Function):
    """y = b + x W for S stacked layers, with the weight gradient split over row chunks.

    The weight gradient x^T g reduces over all B rows into a tiny (in, out) matrix per run; as one
    batched GEMM that leaves most of a GPU idle (64 % of an H100 update step, profiled). Splitting
    the rows into chunks turns it into S*C independent GEMMs that are summed afterwards.
    """

    @staticmethod
    def forward(ctx, x, w, b, chunk: int):
        ctx.save_for_backward(x, w)
        ctx.chunk = chunk
        return torch.baddbmm(b, x, w)

    @staticmethod
    def backward(ctx, g):
        x, w = ctx.saved_tensors
        s, rows, fan_in = x.shape
        gx = torch.bmm(g, w.transpose(1, 2)) if ctx.needs_input_grad[0] else None
        c = ctx.chunk
        if c and rows % c == 0 and rows > c:
            xc = x.reshape(s * (rows // c), c, fan_in)
            gc = g.reshape(s * (rows // c), c, g.shape[-1])
            gw = torch.bmm(xc.transpose(1, 2), gc).reshape(s, rows // c, fan_in, -1).sum(1)
        else:
            gw = torch.bmm(x.transpose(1, 2), g)
        return gx, gw, g.sum(1, keepdim=True), None


class StackedMLP(nn.Module):
    """S independent tanh MLPs: input (S, B, in) -> (S, B, out)."""

    def __init__(self, seeds: int, sizes: list[int], generator: torch.Generator | None = None, grad_chunk: int = 1024):
        super().__init__()
        self.grad_chunk = grad_chunk  # rows per chunk of the weight-gradient GEMM (0: one GEMM)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            bound = 1.0 / math.sqrt(fan_in)  # torch.nn.Linear's default initialisation, per seed
            self.weights.append(nn.Parameter(torch.empty(seeds, fan_in, fan_out).uniform_(-bound, bound, generator=generator)))
            self.biases.append(nn.Parameter(torch.empty(seeds, 1, fan_out).uniform_(-bound, bound, generator=generator)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = _StackedLinear.apply(x, w, b, self.grad_chunk)
            if i < last:
                x = torch.tanh(x)
        return x


class RunningNorm(nn.Module):
    """Per-seed running mean and variance (parallel Welford update), as rl_games' RunningMeanStd."""

    def __init__(self, seeds: int, dim: int, eps: float = 1e-5):
        super().__init__()
        self.register_buffer("mean", torch.zeros(seeds, 1, dim))
        self.register_buffer("var", torch.ones(seeds, 1, dim))
        self.register_buffer("count", torch.full((seeds, 1, 1), 1e-4))
        self.eps = eps

    @torch.no_grad()
    def update(self, x: torch.Tensor, min_weight: float = 0.0) -> None:
        """x: (S, B, dim). The batch gets weight B / (count + B) (exact all-time statistics), or at least
        min_weight, which makes old batches fade (an exponential moving average)."""
        b = x.shape[1]
        mean, var = x.mean(1, keepdim=True), x.var(1, unbiased=False, keepdim=True)
        delta = mean - self.mean
        w = (b / (self.count + b)).clamp(min=min_weight)
        self.mean += w * delta
        self.var.copy_((1 - w) * self.var + w * var + w * (1 - w) * delta.square())
        self.count += b

    def std(self) -> torch.Tensor:
        return torch.sqrt(self.var + self.eps)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std()

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.std() + self.mean


class ActorCritic(nn.Module):
    """Gaussian policy (state-independent log-std, as rl_games' fixed sigma) and value network, per seed."""

    def __init__(self, seeds: int, obs_dim: int, act_dim: int, hidden: list[int], init_log_std: float = 0.0, seed: int = 0):
        super().__init__()
        g = torch.Generator().manual_seed(seed)
        self.actor = StackedMLP(seeds, [obs_dim, *hidden, act_dim], g)
        self.critic = StackedMLP(seeds, [obs_dim, *hidden, 1], g)
        self.log_std = nn.Parameter(torch.full((seeds, 1, act_dim), float(init_log_std)))
        self.obs_norm = RunningNorm(seeds, obs_dim)
        self.value_norm = RunningNorm(seeds, 1)

    @property
    def seeds(self) -> int:
        return self.log_std.shape[0]

    @torch.no_grad()
    def update_value_norm(self, returns: torch.Tensor, min_weight: float = 0.0, preserve_outputs: bool = False) -> None:
        """Update the return statistics with returns (S, B, 1). preserve_outputs rescales the critic's last
        layer so that its denormalized predictions stay what they were (PopArt, van Hasselt et al. 2016):
        a value scale that moves fast then no longer turns yesterday's critic into nonsense."""
        vn = self.value_norm
        if not preserve_outputs:
            vn.update(returns, min_weight)
            return
        old_std, old_mean = vn.std(), vn.mean.clone()
        vn.update(returns, min_weight)
        std = vn.std()
        w, b = self.critic.weights[-1], self.critic.biases[-1]  # (S, H, 1), (S, 1, 1)
        w.mul_(old_std / std)
        b.copy_((old_std * b + old_mean - vn.mean) / std)

    def normalized_obs(self, obs: torch.Tensor, clip: float) -> torch.Tensor:
        return self.obs_norm.normalize(obs).clamp(-clip, clip)

    @staticmethod
    def from_states(states: list[dict]) -> ActorCritic:
        """Stack saved one-run policies (hexdesign.evaluation.halving.policy_state) into one model."""
        n = len([k for k in states[0] if k.startswith("actor.weights.")])
        hidden = [states[0][f"actor.weights.{i}"].shape[1] for i in range(n - 1)]
        obs_dim, act_dim = states[0]["actor.weights.0"].shape[0], states[0][f"actor.weights.{n - 1}"].shape[1]
        model = ActorCritic(len(states), obs_dim, act_dim, hidden)
        keys = model.state_dict().keys()
        model.load_state_dict({k: torch.stack([st[k] for st in states]) for k in keys})
        return model

    def select(self, idx: torch.Tensor) -> ActorCritic:
        """A new ActorCritic holding only the seeds idx (parameters and statistics copied)."""
        new = ActorCritic.__new__(ActorCritic)
        nn.Module.__init__(new)
        for name, mod in self.named_children():
            setattr(new, name, _select_module(mod, idx))
        new.log_std = nn.Parameter(self.log_std.detach()[idx].clone())
        return new


def _select_module(mod: nn.Module, idx: torch.Tensor) -> nn.Module:
    import copy

    new = copy.deepcopy(mod)
    with torch.no_grad():
        for p_new, p_old in zip(new.parameters(), mod.parameters()):
            p_new.data = p_old.data[idx].clone()
        for name, b in mod.named_buffers():
            parent, _, leaf = name.rpartition(".")
            target = new.get_submodule(parent) if parent else new
            setattr(target, leaf, b[idx].clone())
    return new
