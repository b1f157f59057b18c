"""Structured-config schemas: the library's own dataclasses, registered in Hydra's ConfigStore.

Each YAML file in hexdesign/conf/<group>/ extends one of these schemas (`defaults: [/schema/<group>/<name>@_here_]`; the
schemas sit in their own group `schema/`, so no group offers one as an option), so
Hydra type-checks every override and `OmegaConf.to_object` hands the library plain dataclasses.
A plugin adds a design encoding, task or motor model by registering its dataclass here (or in its
own module via `register`) and dropping a YAML file into the group.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from hexdesign.design.airframe import AirframeConstants
from hexdesign.design.baselines import BaselineDesign
from hexdesign.design.build import check_design
from hexdesign.design.encoding import MirroredEncoding
from hexdesign.errors import ConfigError
from hexdesign.evaluation.config import EvaluationConfig
from hexdesign.files import check_policy_file
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.objectives import OBJECTIVES
from hexdesign.rl.config import PPOConfig
from hexdesign.sim.config import MotorConfig, SimConfig, TaskConfig
from hexdesign.sim.devices import check_device
from hexdesign.tracking.config import TrackingConfig
from hexdesign.validation import at_least, at_most, check_episode_steps, finite, join, non_negative, one_of, positive


@dataclass
class InspectConfig:
    """`hexdesign-inspect`: build one airframe and report its geometry and capabilities."""

    design: Any = MISSING
    airframe: AirframeConstants = field(default_factory=AirframeConstants)
    repair_seed: int = 0  # seeds differential evolution in the repair
    envelope_directions: int = 72  # directions per plane in envelope.png

    def validate(self, prefix: str = "") -> None:
        at_least(join(prefix, "repair_seed"), self.repair_seed, 0)
        at_least(join(prefix, "envelope_directions"), self.envelope_directions, 4)
        at_most(join(prefix, "envelope_directions"), self.envelope_directions, 4096, "directions per plane of the plot, one LP each")
        check_design(self.design, self.airframe)


@dataclass
class PhysicsSetup:
    """What every simulating app shares: airframe constants, motor model, simulator settings."""

    airframe: AirframeConstants = field(default_factory=AirframeConstants)
    motor: MotorConfig = field(default_factory=MotorConfig)
    sim: SimConfig = field(default_factory=SimConfig)


@dataclass
class BenchConfig(PhysicsSetup):
    """`hexdesign-bench`: throughput tables with a reference measured in the same run."""

    target: str = "sim"  # a name in hexdesign.bench.run.BENCH_TARGETS: sim | repair | train | policy | samplers | batch | chaos | gain
    device: str = "cpu"
    sizes: List[int] = field(default_factory=lambda: [4096, 65536, 1048576])
    steps: int = 200
    eager_max_n: int = 1048576
    designs: List[str] = field(default_factory=lambda: ["planar", "franchi", "shen", "rajappa"])
    repair_designs: int = 50
    train_runs: List[int] = field(default_factory=lambda: [1, 8, 32])  # target=train: runs trained together
    train_epochs: int = 10  # target=train: timed epochs per row
    train_reference: bool = True  # target=train on CUDA: also time each row without CUDA graphs (the same-run reference)
    batch_q: int = 8  # target=batch: designs evaluated together vs one after another
    chaos_storage: str = "sqlite"  # target=chaos: sqlite (a new file) | postgresql (a throwaway local server) | a database URL
    chaos_workers: int = 4  # target=chaos: concurrent workers of the study
    chaos_evaluations: int = 200  # target=chaos: the study's budget (sobol 40 %, gp 20 %, cmaes 40 %)
    chaos_kills: int = 20  # target=chaos: kill -9 of a worker (half at random instants, half inside named phases)
    chaos_signal: str = "kill"  # target=chaos: kill (SIGKILL), int (SIGINT: each worker must end by itself, exit code 130) or mixed (alternating)
    chaos_variant: str = "stages"  # target=chaos: stages (sobol -> gp -> cmaes) | multifidelity (batches of 3, pruners, feasible_only rejections)
    chaos_delay_s: float = 0.3  # target=chaos: seconds per analytic evaluation
    chaos_heartbeat_s: int = 1  # target=chaos: the workers' heartbeat_s
    gain_repeats: int = 10  # target=gain: studies per configuration (feasible_only x multi-fidelity)
    gain_budget_epochs: int = 16000  # target=gain: each study's GPU-epoch budget (run-epochs)
    gain_dim: int = 6  # target=gain: dimension of the analytic objective
    gain_sampler: str = "gp"  # target=gain: the stage kind after the Sobol start (gp: the paper's BO stage | tpe)
    gain_configs: List[str] = field(default_factory=lambda: ["baseline", "feasible_only", "multi_fidelity", "both"])  # target=gain
    seed: int = 0
    task: TaskConfig = field(default_factory=TaskConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)

    def validate(self, prefix: str = "") -> None:
        from hexdesign.bench.run import BENCH_TARGETS

        BENCH_TARGETS.check(join(prefix, "target"), self.target)
        check_device(join(prefix, "device"), self.device, usable=False)
        check_episode_steps(self.task, self.sim)
        for name in ("sizes", "train_runs"):
            if not getattr(self, name):
                raise ConfigError(join(prefix, name), "needs at least one entry (a row of the table)")
            for i, n in enumerate(getattr(self, name)):
                at_least(join(prefix, f"{name}[{i}]"), n, 1)
        for name in ("steps", "train_epochs", "batch_q", "repair_designs", "gain_repeats", "gain_budget_epochs", "gain_dim"):
            at_least(join(prefix, name), getattr(self, name), 1)
        at_least(join(prefix, "eager_max_n"), self.eager_max_n, 0)
        at_least(join(prefix, "seed"), self.seed, 0)
        if not self.designs:
            raise ConfigError(join(prefix, "designs"), "needs at least one design")
        from hexdesign.options import load_option, option_names

        known = option_names("design")
        for i, name in enumerate(self.designs):
            if name not in known:
                raise ConfigError(join(prefix, f"designs[{i}]"), f"'{name}' is not among the design options {known}")
            if hasattr(load_option("design", name), "dim"):
                raise ConfigError(join(prefix, f"designs[{i}]"), f"'{name}' is an encoding; the benchmarks fly fixed designs "
                                                                  "(planar, franchi, shen, rajappa, planar_quad)")
        if self.gain_sampler not in ("tpe", "gp"):
            raise ConfigError(join(prefix, "gain_sampler"), f"must be 'tpe' or 'gp', got '{self.gain_sampler}'")
        from hexdesign.bench.gain import CONFIGS

        known = [c[0] for c in CONFIGS]
        for i, name in enumerate(self.gain_configs):
            if name not in known:
                raise ConfigError(join(prefix, f"gain_configs[{i}]"), f"must be one of {known}, got '{name}'")
        if len(set(self.gain_configs)) != len(self.gain_configs):
            raise ConfigError(join(prefix, "gain_configs"), f"must not name one twice, got {list(self.gain_configs)}")
        if "baseline" not in self.gain_configs:
            raise ConfigError(join(prefix, "gain_configs"), f"must include 'baseline' (the reference of the gain), got {list(self.gain_configs)}")


@dataclass
class TrainingSetup(PhysicsSetup):
    """What trains and measures one airframe: shared by hexdesign-evaluate and hexdesign-optimize."""

    design: Any = MISSING
    task: TaskConfig = field(default_factory=TaskConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    repair_seed: int = 0

    def validate(self, prefix: str = "") -> None:
        at_least(join(prefix, "repair_seed"), self.repair_seed, 0)
        check_episode_steps(self.task, self.sim)


@dataclass
class EvaluateConfig(TrainingSetup):
    """`hexdesign-evaluate`: closed-loop task performance of one airframe."""

    baseline_episodes: int = 1024  # episodes of the untrained policy, measured in the same run
    tracking: TrackingConfig = field(default_factory=TrackingConfig)

    def validate(self, prefix: str = "") -> None:
        super().validate(prefix)
        at_least(join(prefix, "baseline_episodes"), self.baseline_episodes, 1)
        check_design(self.design, self.airframe)


PLAY_ANIMATIONS = ("auto", "mp4", "gif", "none")


@dataclass
class PlayConfig(PhysicsSetup):
    """`hexdesign-play`: a kept policy flown on a task (design and task: the command line's, else the ones its file says
    it was trained on, else the config's defaults: hexdesign/apps/play.py)."""

    policy: str = MISSING  # a policy.pt file or the MLflow run id of an evaluated airframe
    tracking_uri: Optional[str] = "sqlite:///outputs/mlflow.db"  # where a run id is looked up
    design: Any = MISSING
    task: TaskConfig = field(default_factory=TaskConfig)
    episodes: int = 4  # flown side by side, each from its own random start
    seed: int = 0
    animate_episode: int = 0  # which of them is animated
    animation: str = "auto"  # auto: MP4 through ffmpeg when installed, else GIF; mp4 | gif | none
    fps: int = 20
    playback_speed: float = 1.0  # x real time
    max_frames: int = 200  # a longer episode plays faster
    repair_seed: int = 0

    def validate(self, prefix: str = "") -> None:
        at_least(join(prefix, "episodes"), self.episodes, 1)
        at_most(join(prefix, "episodes"), self.episodes, 4096, "episodes flown side by side, each drawn")
        check_episode_steps(self.task, self.sim)
        at_least(join(prefix, "seed"), self.seed, 0)
        at_least(join(prefix, "repair_seed"), self.repair_seed, 0)
        at_least(join(prefix, "fps"), self.fps, 1)
        at_least(join(prefix, "max_frames"), self.max_frames, 2)
        at_least(join(prefix, "animate_episode"), self.animate_episode, 0)
        if self.animate_episode >= self.episodes:
            raise ConfigError(join(prefix, "animate_episode"), f"must be below episodes ({self.episodes}), got {self.animate_episode}")
        one_of(join(prefix, "animation"), self.animation, PLAY_ANIMATIONS)
        positive(join(prefix, "playback_speed"), self.playback_speed)
        if not str(self.policy).strip():
            raise ConfigError(join(prefix, "policy"), "give a policy.pt file or an MLflow run id")
        check_policy_file(str(self.policy), join(prefix, "policy"))
        check_design(self.design, self.airframe)


@dataclass
class ObjectiveConfig:
    """What the study maximises: `airframe` (train and measure), `analytic` (tests of the optimizer) or `fidelity`
    (the analytic objective trained through halving boundaries: tests of multi-fidelity across designs)."""

    kind: str = "airframe"  # a name in hexdesign.optimize.objectives.OBJECTIVES
    optimum: float = 0.7  # analytic, fidelity: location of the maximum (every coordinate)
    infeasible_below: float = 0.05  # analytic, fidelity: xi[0] below this is 'infeasible'
    nan_above: float = 2.0  # analytic, fidelity: xi[0] above this returns NaN (a broken evaluation)
    raise_above: float = 2.0  # analytic, fidelity: xi[0] above this raises
    delay_s: float = 0.0  # analytic, fidelity: seconds per evaluation (fault tests)
    epochs: List[int] = field(default_factory=lambda: [100, 100, 200])  # fidelity: epochs per halving stage (boundaries between)
    seeds: int = 2  # fidelity: runs per design (run-epochs = seeds x epochs)
    noise: float = 0.5  # fidelity: evaluation noise (its sd at the end; more when read early)
    bias: float = 2.0  # fidelity: how far below its true value a design reads at the start
    noise_seed: int = 0  # fidelity: the noise's seed (a value is a function of design, fidelity and this seed)

    def validate(self, prefix: str = "objective") -> None:
        OBJECTIVES.check(f"{prefix}.kind", self.kind)
        non_negative(f"{prefix}.delay_s", self.delay_s)
        at_most(f"{prefix}.delay_s", self.delay_s, 3600, "an hour per stand-in evaluation")
        for name in ("optimum", "infeasible_below", "nan_above", "raise_above"):
            finite(f"{prefix}.{name}", getattr(self, name))
        if not self.epochs or any(int(e) < 1 for e in self.epochs):
            raise ConfigError(f"{prefix}.epochs", f"must be a non-empty list of epochs >= 1, got {list(self.epochs)}")
        at_least(f"{prefix}.seeds", self.seeds, 1)
        non_negative(f"{prefix}.noise", self.noise)
        non_negative(f"{prefix}.bias", self.bias)


@dataclass
class OptimizeConfig(TrainingSetup):
    """`hexdesign-optimize`: a BO -> CMA-ES study over a design encoding."""

    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    reference_design: Optional[str] = "planar"  # evaluated once with the same protocol, drawn on the plot
    heartbeat_s: int = 60  # slot lease refresh every heartbeat_s / 2; another host's worker silent for 2x this is taken as dead
    # this worker's time budget in seconds from its process's start (0: none): it starts no batch once past it, nor one
    # that at the per-design pace of its slowest batch would end past it, and pauses (exit 0, summary `paused`); the same
    # command resumes. For a Slurm --time limit or a GPU lease: a batch cut off loses the work since its last halving boundary
    stop_after_s: float = 0.0
    role: str = "study"  # study: run the optimizer; evaluate: one design (design.xi), as a sweeper's launcher job

    def validate(self, prefix: str = "") -> None:
        super().validate(prefix)
        one_of(join(prefix, "role"), self.role, ("study", "evaluate"))
        at_least(join(prefix, "heartbeat_s"), self.heartbeat_s, 1)
        at_most(join(prefix, "heartbeat_s"), self.heartbeat_s, 86400, "a day: a dead worker's slots wait 2 x this")
        at_most(join(prefix, "stop_after_s"), self.stop_after_s, 366 * 86400, "a year; 0 means no time budget")
        non_negative(join(prefix, "stop_after_s"), self.stop_after_s)
        if not hasattr(self.design, "dim"):
            raise ConfigError("design", f"the optimizer needs an encoding (hex15, quad10), got the fixed design '{self.design.name}'")
        check_design(self.design, self.airframe, needs_xi=self.role == "evaluate")
        if self.reference_design is not None and self.role == "study":
            from hexdesign.options import option_names

            known = option_names("design")
            if self.reference_design not in known:
                raise ConfigError(join(prefix, "reference_design"), f"'{self.reference_design}' is not among the design options {known} "
                                                                    "(or null: no reference)")
            from hexdesign.options import load_option

            if hasattr(load_option("design", self.reference_design), "dim"):
                raise ConfigError(join(prefix, "reference_design"), f"'{self.reference_design}' is an encoding; the reference is a fixed "
                                                                    "design (planar, franchi, shen, rajappa, planar_quad) or null")


def register(group: str | None, name: str, node) -> None:
    """Store a schema in Hydra's ConfigStore; a name taken by another class is refused (ValueError), as the registries
    refuse theirs: ConfigStore alone replaces it silently, so a lab's `register("schema/task", "task", ...)` changed
    every shipped task's schema."""
    from hexdesign.registry import _definition

    store, name = ConfigStore.instance(), name.removesuffix(".yaml")  # ConfigStore stores `task` and `task.yaml` alike
    try:
        taken = store.load(f"{group}/{name}.yaml" if group else f"{name}.yaml").node._metadata.object_type
    except Exception:  # noqa: BLE001 - ConfigLoadError: the name is free
        taken = None
    if taken is not None and (_definition(taken) != _definition(node) or not isinstance(node, type)):  # an instance: other defaults
        raise ValueError(f"schema '{f'{group}/' if group else ''}{name}' is registered already ({_definition(taken)}); "
                         "register yours under a name of its own")
    store.store(group=group, name=name, node=node)


def register_schemas() -> None:
    """Every schema, in one place: the groups' (schema/<group>/<name>, extended by the option files) and the apps'."""
    from hexdesign.sim2real.config import ExportConfig, FitMotorConfig
    from hexdesign.studies.compare_config import CompareConfig
    from hexdesign.studies.report_run import ReportConfig

    register("schema/design", "encoding", MirroredEncoding)
    register("schema/design", "baseline", BaselineDesign)
    register("schema/airframe", "airframe", AirframeConstants)
    register("schema/task", "task", TaskConfig)
    register("schema/motor", "motor", MotorConfig)
    register("schema/sim", "sim", SimConfig)
    register("schema/ppo", "ppo", PPOConfig)
    register("schema/evaluation", "evaluation", EvaluationConfig)
    register("schema/optimizer", "optimizer", OptimizerConfig)
    register("optimizer/stage", "stage_schema", StageConfig)
    register("schema/objective", "objective", ObjectiveConfig)
    register("schema/tracking", "tracking", TrackingConfig)
    register(None, "optimize_schema", OptimizeConfig)
    register(None, "inspect_schema", InspectConfig)
    register(None, "evaluate_schema", EvaluateConfig)
    register(None, "play_schema", PlayConfig)
    register(None, "bench_schema", BenchConfig)
    register(None, "compare_schema", CompareConfig)
    register(None, "export_schema", ExportConfig)
    register(None, "fit_motor_schema", FitMotorConfig)
    register(None, "report_schema", ReportConfig)
