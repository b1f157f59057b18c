"""Hydra sweeper for design studies: `hexdesign-optimize -m hydra/sweeper=hexdesign hydra/launcher=<any>`.

The sweeper process runs the study (stages, storage, MLflow) exactly as a single-process run does;
each batch of q suggestions becomes q jobs of the configured Hydra launcher (joblib, submitit local,
submitit on Slurm), each job evaluating one design (`role=evaluate design.xi=[...]`) and returning
its outcome. A job that ended without a result because it was cut off (cancelled, preempted, its node
lost) is an interrupted outcome, which the study retries; a job whose evaluation raised is a FAIL.
"""


import json
import logging
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore
from hydra.core.plugins import Plugins
from hydra.core.utils import JobStatus
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf, open_dict

log = logging.getLogger(__name__)


@dataclass
class HexdesignSweeperConf:
    _target_: str = "hydra_plugins.hexdesign_sweeper.sweeper.HexdesignSweeper"
    max_batch: Optional[int] = None  # jobs per launch (default: optimizer.batch_size)
    devices: Optional[List[str]] = None  # pin job i of a batch to a device (sim.device), e.g. [cuda:0, cuda:1]
    jobs_per_device: int = 1  # several jobs per device when one evaluation cannot fill it


ConfigStore.instance().store(group="hydra/sweeper", name="hexdesign", node=HexdesignSweeperConf, provider="hexdesign")


# Job states that mean the job was cut off, not that its evaluation went wrong: Slurm's (as sacct
# writes them, "CANCELLED by 0" included) and "INTERRUPTED", submitit's local executor's word for a
# process killed by a signal.
INTERRUPTED_STATES = frozenset({"CANCELLED", "NODE_FAIL", "PREEMPTED", "BOOT_FAIL", "INTERRUPTED"})


@dataclass
class LostJob:
    """A launcher job that ended without a result (submitit raised from its `results()`)."""

    job_id: str
    state: str  # the scheduler's last word on it, e.g. "CANCELLED by 0"
    raised: bool  # the job ran and its own code raised (submitit's FailedJobError)
    message: str

    @property
    def interrupted(self) -> bool:
        words = self.state.split()
        return not self.raised and bool(words) and words[0].upper() in INTERRUPTED_STATES


@contextmanager
def lost_jobs_returned():
    """Within it, a submitit job that left no result returns `[LostJob]` from `results()` instead of raising.

    hydra-submitit-launcher's `launch()` ends with `[j.results()[0] for j in jobs]`: the first job of a
    batch that was cancelled or preempted raises submitit's UncompletedJobError there, and the results of
    every other job of the batch would be lost with it. The sweeper calls `launch()` within this context
    (one thread), so each job gets its own outcome."""
    try:
        from submitit.core import core, utils
    except ImportError:  # no submitit: no submitit launcher either
        yield
        return
    original = core.Job.results

    def results(job):
        try:
            return original(job)
        except utils.UncompletedJobError as e:
            return [LostJob(str(job.job_id), str(job.state), isinstance(e, utils.FailedJobError), str(e))]

    core.Job.results = results
    try:
        yield
    finally:
        core.Job.results = original


def next_job_index(sweep_dir: Optional[Path]) -> int:
    """The first job number whose folder (<sweep dir>/<n>, Hydra's job subdir) is not there yet: 0 in a new sweep."""
    if sweep_dir is None or not Path(sweep_dir).is_dir():
        return 0
    return 1 + max((int(p.name) for p in Path(sweep_dir).iterdir() if p.is_dir() and p.name.isdigit()), default=-1)


class LauncherObjective:
    """Evaluates a batch of design vectors as jobs of a Hydra launcher."""

    def __init__(self, sweeper, base_overrides: List[str], dim: int, devices: Optional[List[str]] = None, jobs_per_device: int = 1,
                 sweep_dir: Optional[Path] = None):
        self.sweeper, self.base, self.dim = sweeper, base_overrides, dim
        self.devices, self.jobs_per_device = devices, jobs_per_device
        self.job_idx = next_job_index(sweep_dir)  # a study resumed in the same sweep folder keeps its earlier jobs' folders

    def evaluate(self, xs, names=None):  # names: each job has its own numbered run directory already
        from hexdesign.optimize.devices import assign_devices
        from hexdesign.optimize.objective import Outcome

        batch = [[*self.base, "role=evaluate", "design.xi=[" + ",".join(f"{float(v):.12g}" for v in x) + "]"] for x in xs]
        if self.devices:
            for job, device in zip(batch, assign_devices(len(batch), list(self.devices), self.jobs_per_device)):
                job.append(f"sim.device={device}")
        self.sweeper.validate_batch_is_legal(batch)
        with lost_jobs_returned():
            returns = self.sweeper.launcher.launch(batch, initial_job_idx=self.job_idx)
        self.job_idx += len(batch)
        outcomes = []
        for r in returns:
            if isinstance(r, LostJob):
                what = "interrupted, to be retried" if r.interrupted else "failed"
                log.warning("launcher job %s ended %s without a result: %s", r.job_id, r.state, what)
                outcomes.append(Outcome(None, interrupted=r.interrupted, error=f"launcher job {r.job_id} ended {r.state}: {r.message}"[:2000]))
                continue
            if r.status != JobStatus.COMPLETED:
                outcomes.append(Outcome(None, error=f"job failed: {r._return_value!r}"[:2000]))
                continue
            outcomes.append(Outcome.from_dict(r.return_value))
        return outcomes


class HexdesignSweeper(Sweeper):
    def __init__(self, max_batch: Optional[int] = None, devices: Optional[List[str]] = None, jobs_per_device: int = 1):
        self.max_batch, self.devices, self.jobs_per_device = max_batch, devices, jobs_per_device
        self.config: Optional[DictConfig] = None
        self.launcher = None
        self.hydra_context: Optional[HydraContext] = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config, self.hydra_context = config, hydra_context
        self.launcher = Plugins.instance().instantiate_launcher(hydra_context=hydra_context, task_function=task_function, config=config)

    def sweep(self, arguments: List[str]) -> Any:
        from hexdesign.errors import ConfigError

        try:
            return self._sweep(arguments)
        except ConfigError as e:  # one line naming the field, as the apps do
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)

    # launchers whose jobs run on this machine: their devices can be checked here, before a trial is claimed
    LOCAL_LAUNCHERS = (".BasicLauncher", ".JoblibLauncher", ".LocalLauncher")

    def _check_devices_here(self, cfg) -> None:
        """A job refused for its device would leave its trial claimed and its worker processes started for nothing:
        with a local launcher every device the jobs will use is checked first (on Slurm, the nodes check theirs)."""
        from hexdesign.sim.devices import check_device

        target = str(OmegaConf.select(self.config, "hydra.launcher._target_") or "")
        if not target.endswith(self.LOCAL_LAUNCHERS):
            return
        for device in self.devices or [cfg.sim.device]:
            check_device("hydra.sweeper.devices" if self.devices else "sim.device", str(device))

    def _sweep(self, arguments: List[str]) -> Any:
        from hexdesign.files import print_written
        from hexdesign.optimize.run import run_study

        assert self.config is not None
        job_cfg = self.config.copy()
        with open_dict(job_cfg):
            del job_cfg["hydra"]  # the hydra node holds per-job interpolations; the study needs the rest
        cfg = OmegaConf.to_object(job_cfg)
        if self.max_batch:
            cfg.optimizer.batch_size = self.max_batch
        if self.devices:
            from hexdesign.optimize.devices import assign_devices

            assign_devices(cfg.optimizer.batch_size, list(self.devices), self.jobs_per_device)  # refuse a bad layout before any job
        self._check_devices_here(cfg)
        out = Path(self.config.hydra.sweep.dir)
        objective = LauncherObjective(self, list(arguments), cfg.design.dim, self.devices, self.jobs_per_device, sweep_dir=out)
        result = run_study(cfg, out, objective, job_cfg)
        print(result.line)
        print_written(out, result.elsewhere)
        summary = result.summary
        log.info("study %s: %s", cfg.optimizer.study_name, json.dumps({k: summary[k] for k in ("best_task_performance", "n_evaluations", "paused")}))
        return summary
