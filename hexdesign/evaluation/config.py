"""Evaluation protocols (hexdesign/conf/evaluation/): sequential halving and the final measurement."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

from hexdesign.errors import ConfigError
from hexdesign.validation import at_least, at_most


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
        if not self.epochs:
            raise ConfigError(f"{prefix}.epochs", "needs at least one halving stage (epochs per stage, e.g. [800, 800, 3200]), got []")
        if len(self.epochs) != len(self.keep):
            raise ConfigError(f"{prefix}.keep", f"needs one entry per stage in epochs ({len(self.epochs)}), got {len(self.keep)}")
        at_least(f"{prefix}.seeds", self.seeds, 1)
        at_most(f"{prefix}.seeds", self.seeds, 1024, "runs per design trained together")
        at_least(f"{prefix}.log_every", self.log_every, 1)
        at_least(f"{prefix}.first_seed", self.first_seed, 0)
        at_most(f"{prefix}.first_seed", self.first_seed, (1 << 31) - self.seeds, "the seeds first_seed .. first_seed + seeds - 1 are 32-bit")
        at_least(f"{prefix}.ranking_episodes", self.ranking_episodes, 1)
        at_least(f"{prefix}.final_episodes", self.final_episodes, 1)
        for i, e in enumerate(self.epochs):
            at_least(f"{prefix}.epochs[{i}]", e, 1)  # a stage that trains nothing ranks untrained policies
            at_most(f"{prefix}.epochs[{i}]", e, 100_000, "epochs in one halving stage; the paper's longest is 3,200")
        alive = self.seeds
        for i, k in enumerate(self.keep):
            if not 1 <= k <= alive:
                raise ConfigError(f"{prefix}.keep", f"keep[{i}] = {k} must be between 1 and the {alive} runs alive")
            alive = k
        if self.keep[-1] != 1:
            raise ConfigError(f"{prefix}.keep", f"the last stage must keep one policy, got {self.keep[-1]}")


# what an evaluation measures but its preset's name does not say when changed: every field but the name and
# log_every (the curves' resolution; a study's fingerprint leaves it out too)
NOT_PROTOCOL = ("name", "log_every")


def changed_from_preset(p: EvaluationConfig, app: str = "evaluate") -> dict:
    """The fields of protocol `p` that differ from the preset its name names, field -> the value run: `smoke` with
    `evaluation.epochs=[5,5]` is not the smoke protocol, and a summary saying only "smoke" would claim it was. {} for the
    preset as it is, or a name that is no preset (a protocol the user named)."""
    from dataclasses import asdict

    from hexdesign.options import app_option

    preset = app_option(app, "evaluation", p.name)
    if preset is None:
        return {}
    ours, theirs = asdict(p), asdict(preset)
    return {k: v for k, v in ours.items() if k not in NOT_PROTOCOL and v != theirs.get(k)}


def protocol_label(p: EvaluationConfig, changed: dict) -> str:
    """The protocol's name as a summary gives it: `smoke`, or `smoke (modified: epochs=[5, 5], seeds=1)`."""
    return f"{p.name} (modified: {', '.join(f'{k}={v}' for k, v in changed.items())})" if changed else p.name
