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
from hexdesign.validation import at_least, at_most, check_episode_steps, one_of, positive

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
        at_most(f"{prefix}.repeats", self.repeats, 1000, "trainings per design; the paper's is 8")
        at_most(f"{prefix}.measure_episodes", self.measure_episodes, 10_000_000, "episodes per policy and variation")
        one_of(f"{prefix}.batching", self.batching, BATCHINGS)
        for name in ("tasks", "variants"):
            if not getattr(self, name):
                raise ConfigError(f"{prefix}.{name}", "needs at least one entry")
        if self.optimized.xi is None and (self.optimized.study is None or self.optimized.storage is None):
            raise ConfigError(f"{prefix}.optimized", "give xi, or study and storage of an optimization study")
        if self.optimized.storage is not None:
            check_storage_url(self.optimized.storage, f"{prefix}.optimized.storage")
        self.check_names(prefix)
        self.check_choices(prefix)
        self.check_options(prefix)
        self.check_episodes(prefix)
        self.check_scaled_fields(prefix)

    def check_names(self, prefix: str) -> None:
        """The names the tables, figures and files are keyed by: one design per name, each a file name."""
        o = self.optimized
        if not str(o.name).strip() or "/" in str(o.name):
            raise ConfigError(f"{prefix}.optimized.name", f"must be a non-empty name without '/' (its figures are files), got {o.name!r}")
        if o.name in self.baselines:
            raise ConfigError(f"{prefix}.optimized.name", f"'{o.name}' is also a baseline's name {self.baselines}: one would replace "
                                                          "the other; name the optimized design otherwise")
        if not self.baselines:
            raise ConfigError(f"{prefix}.baselines", "needs at least one baseline to compare the optimized design with")
        for fld in ("baselines", "variants", "tasks"):
            names = getattr(self, fld)
            if len(set(names)) != len(names):
                raise ConfigError(f"{prefix}.{fld}", f"must not name one twice, got {list(names)}")

    def check_options(self, prefix: str) -> None:
        """The optimized design's encoding and xi, and every PPO variant with the overrides: refused before any work,
        with the compare field named (not the group's field the option composes to)."""
        from hexdesign.options import load_option, option_names

        o = self.optimized
        if o.encoding not in option_names("design"):
            raise ConfigError(f"{prefix}.optimized.encoding", f"'{o.encoding}' is not among the design options {option_names('design')}")
        enc = load_option("design", o.encoding)
        if not hasattr(enc, "dim"):
            raise ConfigError(f"{prefix}.optimized.encoding", f"'{o.encoding}' is a fixed design; the optimized design is a point of an "
                                                              "encoding (hex15, quad10)")
        if o.xi is not None and len(o.xi) != enc.dim:
            raise ConfigError(f"{prefix}.optimized.xi", f"encoding '{o.encoding}' has {enc.dim} coordinates, got {len(o.xi)}")
        for v in self.variants:
            name = v.removesuffix(RANDOMIZED_SUFFIX)
            try:
                load_option("ppo", name, self.ppo_overrides).validate("ppo")
            except ConfigError as e:
                raise ConfigError(f"{prefix}.ppo_overrides", f"{self.ppo_overrides} on variant '{name}': {e}") from None
            except Exception as e:  # noqa: BLE001 - Hydra's grammar or an unknown key: one line naming the setting
                first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                raise ConfigError(f"{prefix}.ppo_overrides", f"{self.ppo_overrides} on variant '{name}': {first}") from None

    def check_episodes(self, prefix: str) -> None:
        """Each compared task, and each task the sensitivity study scales, must be a valid task of at least one step."""
        from hexdesign.options import load_option

        tasks = {n: load_option("task", n) for n in self.tasks}
        variations = [(n, t, "", 1.0) for n, t in tasks.items()]
        s = self.sensitivity
        if s.enabled:
            from hexdesign.studies.compare import scaled_task

            variations += [(s.task, scaled_task(tasks[s.task], f, k), f, k) for f in s.fields for k in s.scales if k != 1.0]
        for name, task, fld, scale in variations:
            where = f"{prefix}.sensitivity.scales" if fld else f"{prefix}.tasks"
            what = f"task '{name}'" + (f" with {fld} x {scale:g}" if fld else "")
            try:
                task.validate("task")
                check_episode_steps(task, self.sim)
            except ConfigError as e:
                raise ConfigError(where, f"{what}: {e}") from None

    def check_scaled_fields(self, prefix: str) -> None:
        """Each task field the sensitivity study scales must change the task: a field that is 0 (jump_probability on the
        smoke task) stays 0 at every scale, and a jump's size changes no gate on a task without jumps. Their rows would
        repeat the unscaled task's under another name: refused, naming the fields to leave out (docs/conventions.md)."""
        from hexdesign.options import load_option

        s = self.sensitivity
        if not s.enabled or not s.fields or all(k == 1.0 for k in s.scales):
            return
        task = load_option("task", s.task)
        zero = [f for f in s.fields if all(x == 0 for x in (getattr(task, f) if isinstance(getattr(task, f), (list, tuple))
                                                            else [getattr(task, f)]))]
        no_jumps = [f for f in s.fields if f in ("jump_lateral_m", "jump_vertical_m") and task.jump_probability == 0 and f not in zero]
        if not zero and not no_jumps:
            return
        why = [f"{' and '.join(zero)} {'is' if len(zero) == 1 else 'are'} 0 there"] if zero else []
        why += [f"{' and '.join(no_jumps)} size{'s' if len(no_jumps) == 1 else ''} jumps it never makes (jump_probability 0)"] if no_jumps else []
        kept = [f for f in s.fields if f not in zero + no_jumps]
        fix = (f"compare.sensitivity.fields=[{','.join(kept)}]" if kept or s.airframe_fields else "compare.sensitivity.enabled=false")
        raise ConfigError(f"{prefix}.sensitivity.fields", f"on task '{s.task}' scaling {', '.join(zero + no_jumps)} measures nothing "
                                                          f"({'; '.join(why)}): leave {'it' if len(zero + no_jumps) == 1 else 'them'} "
                                                          f"out ({fix}) or choose a compare.sensitivity.task where "
                                                          f"{'it acts' if len(zero + no_jumps) == 1 else 'they act'}, got {list(s.fields)}")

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
