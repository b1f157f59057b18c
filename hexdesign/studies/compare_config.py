"""`hexdesign-compare`'s settings (conf/compare/): what is compared, how often, on which tasks."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import List, Optional

from hexdesign.config import PhysicsSetup
from hexdesign.errors import ConfigError
from hexdesign.evaluation.config import EvaluationConfig
from hexdesign.optimize.storage import check_storage_url
from hexdesign.sim.config import TaskConfig
from hexdesign.tracking.config import TrackingConfig
from hexdesign.validation import at_least, one_of, positive

AIRFRAME_FIELDS = ("mass", "inertia", "k_f", "c_q")  # what the sensitivity study may scale of an airframe
BATCHINGS = ("together", "per_design")  # compare.batching: how the trainings of one (variant, task) are grouped
RANDOMIZED_SUFFIX = "+dr"  # a variant <ppo>+dr trains with sim.randomization; the others train the nominal airframe


@dataclass
class SensitivityConfig:
    """Re-evaluate the policies trained on `task` with each field scaled by every factor: task fields, and
    airframe fields (mass, inertia, k_f, c_q: the same scaled airframes for every variant, e.g. trained
    with and without domain randomization; rows named airframe.<field>)."""

    enabled: bool = True
    task: str = "task_b"
    fields: List[str] = field(default_factory=lambda: ["jump_probability", "jump_lateral_m", "jump_vertical_m"])
    scales: List[float] = field(default_factory=lambda: [1.0, 1.05, 1.10, 1.15, 1.20, 1.25])
    airframe_fields: List[str] = field(default_factory=list)


@dataclass
class OptimizedDesign:
    """The design to compare: a point of an encoding, or the best trial of a stored study."""

    encoding: str = "hex15"
    xi: Optional[List[float]] = None
    study: Optional[str] = None
    storage: Optional[str] = None
    name: str = "optimized"


@dataclass
class CompareConfig(PhysicsSetup):
    name: str = "compare"
    optimized: OptimizedDesign = field(default_factory=OptimizedDesign)
    baselines: List[str] = field(default_factory=lambda: ["planar", "franchi", "shen", "rajappa"])
    match_arm_length: bool = True  # baselines at the optimized design's mean arm length (the paper's matching)
    tasks: List[str] = field(default_factory=lambda: ["task_b"])
    variants: List[str] = field(default_factory=lambda: ["default"])  # ppo configs, e.g. [default, smooth]; <ppo>+dr trains with sim.randomization
    ppo_overrides: List[str] = field(default_factory=list)  # applied to every variant, e.g. [envs_per_seed=512]
    repeats: int = 8
    # together: every design's repeats in one batch per (variant, task), fastest on a GPU; per_design: one batch per
    # design, so each halving stage of a large comparison fits a job of bounded length (e.g. the paper protocol
    # with 4 repeats: 32 runs a batch), each design scores as it does compared alone, each batch resumes on its own
    batching: str = "together"
    cross_task: bool = True
    measure_episodes: int = 4096  # episodes per policy for cross-task and sensitivity evaluations
    sensitivity: SensitivityConfig = field(default_factory=SensitivityConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)

    def validate(self, prefix: str = "compare") -> None:
        for name in ("repeats", "measure_episodes"):
            at_least(f"{prefix}.{name}", getattr(self, name), 1)
        one_of(f"{prefix}.batching", self.batching, BATCHINGS)
        for name in ("tasks", "variants"):
            if not getattr(self, name):
                raise ConfigError(f"{prefix}.{name}", "needs at least one entry")
        if self.optimized.xi is None and (self.optimized.study is None or self.optimized.storage is None):
            raise ConfigError(f"{prefix}.optimized", "give xi, or study and storage of an optimization study")
        if self.optimized.storage is not None:
            check_storage_url(self.optimized.storage, f"{prefix}.optimized.storage")
        self.check_choices(prefix)

    def check_choices(self, prefix: str) -> None:
        """Names and fields that would fail only after the first trainings: refused before any work."""
        from hexdesign.options import option_names

        for group, fld, names in (("design", "baselines", self.baselines), ("task", "tasks", self.tasks),
                                  ("ppo", "variants", [v.removesuffix(RANDOMIZED_SUFFIX) for v in self.variants])):
            known = option_names(group)
            unknown = [n for n in names if n not in known]
            if unknown:
                raise ConfigError(f"{prefix}.{fld}", f"{unknown} {'is' if len(unknown) == 1 else 'are'} not among the {group} "
                                                     f"options {known}")
        if any(n.endswith(RANDOMIZED_SUFFIX) for n in self.variants) and not self.sim.randomization.enabled:
            raise ConfigError(f"{prefix}.variants", f"{self.variants} asks for training with domain randomization "
                                                    f"({RANDOMIZED_SUFFIX}) but sim.randomization is off")
        s = self.sensitivity
        bad = [f for f in s.airframe_fields if f not in AIRFRAME_FIELDS]
        if bad:
            raise ConfigError(f"{prefix}.sensitivity.airframe_fields", f"{bad} are not among {list(AIRFRAME_FIELDS)}")
        if not s.enabled:
            return
        if s.task not in self.tasks:
            raise ConfigError(f"{prefix}.sensitivity.task", f"'{s.task}' is not one of the compared tasks {self.tasks}")
        nominal = TaskConfig()
        task_fields = [f.name for f in dataclasses.fields(TaskConfig)  # the numbers a scale can multiply
                       if isinstance(getattr(nominal, f.name), (int, float, list)) and not isinstance(getattr(nominal, f.name), bool)]
        bad = [f for f in s.fields if f not in task_fields]
        if bad:
            raise ConfigError(f"{prefix}.sensitivity.fields", f"{bad} are not fields of a task ({', '.join(task_fields)})")
        if not s.scales:
            raise ConfigError(f"{prefix}.sensitivity.scales", "needs at least one scale (or sensitivity.enabled=false)")
        for i, v in enumerate(s.scales):
            positive(f"{prefix}.sensitivity.scales[{i}]", v)
