"""PPO settings (hexdesign/conf/ppo/). Defaults follow the authors' rl_games setup (DESIGN.md §9), except the
curriculum and the value normalizer's memory (hexdesign/conf/ppo/design.yaml has DESIGN.md's literal values)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

from hexdesign.errors import ConfigError
from hexdesign.validation import at_least, at_most, finite, in_range, non_negative, positive

COMPILE_MODES = ("default", "max-autotune-no-cudagraphs")  # torch.compile modes that leave CUDA graphs to the trainer
MATMUL_PRECISIONS = ("highest", "high", "medium")  # torch.set_float32_matmul_precision's values


@dataclass
class PPOConfig:
    envs_per_seed: int = 8192
    horizon: int = 16  # rollout steps per epoch
    minibatch_size: int = 16384  # transitions per minibatch, per seed
    update_epochs: int = 4  # passes over each rollout
    hidden: List[int] = field(default_factory=lambda: [64, 64, 64])  # tanh MLPs for policy and value
    lr: float = 3e-4
    kl_target: float = 0.008  # KL-adaptive learning rate (rl_games): /1.5 above 2x, *1.5 below 0.5x
    kl_schedule: str = "minibatch"  # adapt after every minibatch (rl_games 'legacy') or once per pass ('epoch')
    lr_min: float = 1e-6
    lr_max: float = 1e-2
    gamma: float = 0.995
    gae_lambda: float = 0.95
    clip: float = 0.2
    value_clip: float = 0.2
    value_coef: float = 2.0
    entropy_coef: float = 0.0
    bounds_coef: float = 1e-4  # penalty on action means beyond +-1.1
    max_grad_norm: float = 1.0
    obs_clip: float = 5.0  # after normalization
    init_log_std: float = 0.0
    normalize_value: bool = True
    # weight of each epoch's returns in the value normalizer at least this (0: all-time statistics, as
    # rl_games); > 0 lets the value scale follow the current policy once the early crash returns are gone
    value_norm_ema: float = 0.05
    value_norm_preserve: bool = False  # PopArt: rescale the critic's last layer so its predictions survive a normalizer update
    # curriculum c = clip((epoch - start) / length, 0, 1) (paper §III-E). DESIGN.md §8's 100 and 400 end the
    # curriculum before the policy has stopped crashing, and PPO then hovers (BENCHMARKS.md): 300 and 1,200
    curriculum_start: int = 300
    curriculum_length: int = 1200
    # CAPS action smoothing (Mysore et al. 2021); 0 disables a term
    smooth_temporal_coef: float = 0.0
    smooth_spatial_coef: float = 0.0
    smooth_spatial_sigma: float = 0.05  # std of the observation perturbation (normalized units)
    # start each training simulation's episodes at random steps (out of phase; legged_gym's habit). Off:
    # the measured defaults ran in phase (BENCHMARKS.md); not yet compared on a GPU
    stagger_episodes: bool = False
    cuda_graph: bool = True  # on CUDA, replay each minibatch update (loss, backward, clip, Adam) as a CUDA graph
    fused_adam: bool = True  # torch's fused Adam: one kernel per step instead of ~15 (faster at every run count on an H100, BENCHMARKS.md)
    # the clipped surrogate, value and entropy terms: torchrl's ClipPPOLoss over the stacked runs ("torchrl") or
    # the same terms written out ("native": fewer kernels per minibatch step; BENCHMARKS.md compares them)
    loss_impl: str = "native"
    # torch.compile the minibatch loss (inductor fuses its elementwise work and reductions, forward and backward);
    # compiled once per trainer on its first minibatch, then captured in the update's CUDA graph like the rest
    compile_loss: bool = False
    # torch.compile's mode for it: "default", or "max-autotune-no-cudagraphs" (inductor times Triton GEMM templates
    # with the bias and tanh fused into their epilogues; slower to compile). Modes with CUDA graphs of their own are
    # not offered: the whole update is already one captured graph
    compile_mode: str = "default"
    # precision of float32 matrix products while training (torch.set_float32_matmul_precision, set for each epoch and
    # restored after): "highest" is IEEE fp32; "high" lets CUDA use TF32 tensor cores (1.1-1.2x faster updates on an
    # H100, BENCHMARKS.md); "medium" also allows bf16. Results then differ from "highest" in the last bits
    matmul_precision: str = "highest"
    rollout_cuda_graph: bool = True  # on CUDA, replay each rollout's control steps (policy and simulation) as one CUDA graph

    def validate(self, prefix: str = "ppo") -> None:
        batch = self.envs_per_seed * self.horizon
        at_least(f"{prefix}.envs_per_seed", self.envs_per_seed, 1)
        at_most(f"{prefix}.envs_per_seed", self.envs_per_seed, 1 << 20, "environments per run; the paper's is 8,192")
        at_least(f"{prefix}.horizon", self.horizon, 1)
        at_most(f"{prefix}.horizon", self.horizon, 4096, "rollout steps per environment and epoch; the paper's is 16")
        if batch > 1 << 24:
            raise ConfigError(f"{prefix}.horizon", f"envs_per_seed * horizon = {batch:,} samples per run and epoch, each held in memory, "
                                                   f"must be at most {1 << 24:,} (the paper's is 131,072)")
        if self.minibatch_size <= 0 or batch % self.minibatch_size:
            raise ConfigError(f"{prefix}.minibatch_size", f"must divide envs_per_seed * horizon = {batch}, got {self.minibatch_size}")
        if self.kl_schedule not in ("minibatch", "epoch"):
            raise ConfigError(f"{prefix}.kl_schedule", f"must be 'minibatch' or 'epoch', got '{self.kl_schedule}'")
        if self.loss_impl not in ("native", "torchrl"):
            raise ConfigError(f"{prefix}.loss_impl", f"must be 'native' or 'torchrl', got '{self.loss_impl}'")
        if self.compile_mode not in COMPILE_MODES:
            raise ConfigError(f"{prefix}.compile_mode", f"must be one of {', '.join(COMPILE_MODES)}, got '{self.compile_mode}'")
        if self.compile_mode != "default" and not self.compile_loss:
            raise ConfigError(f"{prefix}.compile_mode", f"'{self.compile_mode}' needs ppo.compile_loss=true")
        if self.matmul_precision not in MATMUL_PRECISIONS:
            raise ConfigError(f"{prefix}.matmul_precision", f"must be one of {', '.join(MATMUL_PRECISIONS)}, got '{self.matmul_precision}'")
        if not self.hidden:
            raise ConfigError(f"{prefix}.hidden", "needs at least one hidden layer")
        for i, h in enumerate(self.hidden):
            at_least(f"{prefix}.hidden[{i}]", h, 1)
        at_least(f"{prefix}.update_epochs", self.update_epochs, 1)
        for name in ("lr_min", "lr_max", "kl_target", "clip", "value_clip", "max_grad_norm", "obs_clip"):
            positive(f"{prefix}.{name}", getattr(self, name))
        at_most(f"{prefix}.lr_max", self.lr_max, 1.0, "Adam's step size; beyond it every run diverges")
        if self.lr_min > self.lr_max:
            raise ConfigError(f"{prefix}.lr_min", f"must be at most ppo.lr_max = {self.lr_max:g}, got {self.lr_min:g}")
        in_range(f"{prefix}.lr", self.lr, self.lr_min, self.lr_max)
        in_range(f"{prefix}.gamma", self.gamma, 0.0, 1.0, low_open=True)
        in_range(f"{prefix}.gae_lambda", self.gae_lambda, 0.0, 1.0)
        in_range(f"{prefix}.value_norm_ema", self.value_norm_ema, 0.0, 1.0)
        for name in ("value_coef", "entropy_coef", "bounds_coef", "smooth_temporal_coef", "smooth_spatial_coef", "smooth_spatial_sigma"):
            non_negative(f"{prefix}.{name}", getattr(self, name))
        finite(f"{prefix}.init_log_std", self.init_log_std)
        at_least(f"{prefix}.curriculum_start", self.curriculum_start, 0)
        at_least(f"{prefix}.curriculum_length", self.curriculum_length, 0)

    def curriculum(self, epoch: int) -> float:
        return min(max((epoch - self.curriculum_start) / max(self.curriculum_length, 1), 0.0), 1.0)
