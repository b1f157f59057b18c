"""Evaluation protocols (conf/evaluation/): sequential halving and the final measurement."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

from hexdesign.errors import ConfigError


@dataclass
class EvaluationConfig:
    """Sequential halving (paper §III-E): start `seeds` runs; after each stage keep the best
    `keep[i]` by task performance and train them `epochs[i+1]` more epochs; report the best."""

    name: str = "paper"
    seeds: int = 8
    epochs: List[int] = field(default_factory=lambda: [800, 800, 3200])  # epochs added at each stage
    keep: List[int] = field(default_factory=lambda: [6, 4, 1])  # runs kept after each stage
    ranking_episodes: int = 4096  # episodes per run for the ranking between stages
    final_episodes: int = 40000  # episodes for the reported task performance of the kept policy
    first_seed: int = 0
    log_every: int = 10  # epochs between training-curve points

    def validate(self, prefix: str = "evaluation") -> None:
        if len(self.epochs) != len(self.keep) or not self.epochs:
            raise ConfigError(f"{prefix}.keep", f"needs one entry per stage in epochs ({len(self.epochs)}), got {len(self.keep)}")
        if self.seeds < 1:
            raise ConfigError(f"{prefix}.seeds", f"must be at least 1, got {self.seeds}")
        alive = self.seeds
        for i, k in enumerate(self.keep):
            if not 1 <= k <= alive:
                raise ConfigError(f"{prefix}.keep", f"keep[{i}] = {k} must be between 1 and the {alive} runs alive")
            alive = k
        if self.keep[-1] != 1:
            raise ConfigError(f"{prefix}.keep", f"the last stage must keep one policy, got {self.keep[-1]}")
        if any(e < 0 for e in self.epochs) or self.final_episodes <= 0 or self.ranking_episodes <= 0:
            raise ConfigError(f"{prefix}.epochs", "epochs must be >= 0 and episode counts positive")
