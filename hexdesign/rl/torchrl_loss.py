"""torchrl's ClipPPOLoss over S stacked runs (`ppo.loss_impl=torchrl`).

The policy and value networks are the trainer's stacked ones (input (S, B, obs) -> (S, B, out)), wrapped
as torchrl modules, so ClipPPOLoss sees a tensordict of batch size (S, B) and, with `reduction="none"`,
returns its terms per sample; the trainer averages them per run. Each run's gradient is then exactly
the one it gets from its own loss, as with the hand-written loss (`ppo.loss_impl=native`). The terms
ClipPPOLoss does not have (the action-mean bounds and CAPS smoothing) are added by the trainer, on the
action means this module's actor computed (kept in `last_loc`: no second forward pass).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss

from hexdesign.rl.config import PPOConfig
from hexdesign.rl.networks import ActorCritic


class _GaussianHead(nn.Module):
    """obs (S, B, obs) -> (loc, scale) of the stacked policy; keeps its last loc for the trainer's extra terms."""

    def __init__(self, model: ActorCritic):
        super().__init__()
        self.model = model
        self.last_loc: torch.Tensor | None = None

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc = self.model.actor(obs)
        self.last_loc = loc
        return loc, self.model.log_std.exp().expand_as(loc)


class _Value(nn.Module):
    def __init__(self, model: ActorCritic):
        super().__init__()
        self.model = model

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.model.critic(obs)


# ClipPPOLoss keeps its coefficients as buffers (on the networks' device by default) and branches on them in Python
# (`if self.clip_value:`): on a GPU each branch is a host sync, which invalidates a CUDA-graph capture. On the CPU
# they are read without one; CUDA kernels take such CPU scalars as arguments (captured as constants).
CONSTANTS_DEVICE = torch.device("cpu")


class _CapturableClipPPOLoss(ClipPPOLoss):
    """ClipPPOLoss with its clip bounds as numbers and its analytic entropy taken as it is. torchrl checks
    `entropy.isfinite().all()` before using it (0.13-0.14): a host sync, which invalidates a CUDA-graph capture (the
    captured update then fails and runs eagerly), and under torch.compile it draws a Monte-Carlo estimate beside it.
    The trainer's Gaussian has a finite entropy wherever its log-std is finite, and non-finite weights are caught per
    halving stage (`nonfinite_runs`)."""

    def _get_entropy(self, dist, adv_shape):
        return dist.entropy().unsqueeze(-1)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # torch's clamp takes no CPU tensor bounds for a CUDA input ("min is on cpu", H100 2026-12-17, H200 2026-12-25):
        # the two clamps' bounds (the ratio's, the value clip's) are numbers, read once here on the CPU (no host sync).
        self._bounds = tuple(float(b) for b in super()._clip_bounds)
        if self.clip_value is not None:
            clip_value = float(self.clip_value)
            del self._buffers["clip_value"]
            self.clip_value = clip_value

    @property
    def _clip_bounds(self):
        return self._bounds


class StackedClipPPOLoss:
    """ClipPPOLoss with the trainer's settings (clip, value clipping, squared error, entropy bonus, no
    advantage normalization: the trainer normalizes per run before the minibatches are drawn)."""

    def __init__(self, model: ActorCritic, cfg: PPOConfig):
        self.head = _GaussianHead(model)
        actor = ProbabilisticActor(TensorDictModule(self.head, ["observation"], ["loc", "scale"]), in_keys=["loc", "scale"],
                                   distribution_class=IndependentNormal, return_log_prob=True)
        critic = ValueOperator(_Value(model), in_keys=["observation"])
        self.entropy_bonus = cfg.entropy_coef > 0
        self.loss = _CapturableClipPPOLoss(actor, critic, clip_epsilon=cfg.clip, entropy_bonus=self.entropy_bonus,
                                entropy_coeff=cfg.entropy_coef, critic_coeff=1.0, loss_critic_type="l2", clip_value=cfg.value_clip,
                                normalize_advantage=False, functional=False, reduction="none", device=CONSTANTS_DEVICE)
        self.loss.set_keys(sample_log_prob="sample_log_prob")

    def __call__(self, mb: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """Per-run (S,) policy loss, value loss (squared error, unweighted), entropy term (or None), and the
        action means (S, B, M) of the minibatch."""
        S, B = mb["obs"].shape[:2]
        td = TensorDict({"observation": mb["obs"], "action": mb["actions"], "sample_log_prob": mb["log_prob"],
                         "advantage": mb["advantage"][..., None], "value_target": mb["returns"][..., None],
                         "state_value": mb["value"][..., None]}, batch_size=[S, B])
        out = self.loss(td)
        per_run = lambda k: out[k].reshape(S, B).mean(1)
        entropy = per_run("loss_entropy") if self.entropy_bonus else None
        return per_run("loss_objective"), per_run("loss_critic"), entropy, self.head.last_loc
