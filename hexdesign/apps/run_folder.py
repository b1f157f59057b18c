"""Which run a run folder holds: a folder of a resuming app (evaluate, compare, optimize) given to the same app for
another run is refused before anything is written (`refuse_another_run`, from `RefuseBadInput`).

A folder holds a run as soon as Hydra recorded it: `.hydra/config.yaml`, written before the app starts, so a run
killed at any instant (before its first checkpoint too) is known by it. That record is compared with the config
the command composed, in the fields that make a run what it is:

- `hexdesign-evaluate`, `hexdesign-compare`: every field but how the run executes (any `device` and `cpu_threads`,
  which the evaluation checkpoint's fingerprint leaves out too: a retry on another GPU resumes) and where it is
  tracked (`tracking.*`: the MLflow store, not the folder's files);
- `hexdesign-optimize`: the study, `optimizer.study_name` in `optimizer.storage` (the study's own fingerprint
  refuses a resume of it under another objective; `stop_after_s`, `heartbeat_s`, a budget are its business).

A relative SQLite path is read against the working directory of its run (Hydra records it). Fields only one side
has (added to or removed from hexdesign since the folder's run) are not compared. Reading the record needs neither
torch nor the airframes (a repair search can take half a minute), so the refusal costs milliseconds.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from hexdesign.errors import ConfigError

RESUMING = ("evaluate", "compare", "optimize")  # the apps whose folder holds a run to resume (common.RESUMING_APPS)
RUN_ONLY_LEAVES = ("device", "cpu_threads")  # how a run executes (hexdesign.evaluation.checkpoint.RUN_ONLY)
RUN_ONLY_NODES = ("tracking",)  # where a run is tracked
STUDY_FIELDS = ("role", "optimizer.study_name", "optimizer.storage")


def _flatten(value, prefix: str, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    else:
        out[prefix] = value


def _run_only(key: str) -> bool:
    parts = key.split(".")
    return parts[-1] in RUN_ONLY_LEAVES or any(p in RUN_ONLY_NODES for p in parts)


def _absolute_sqlite(value, cwd: str | None):
    """sqlite:///outputs/x.db (relative to the run's working directory) as sqlite:////abs/outputs/x.db."""
    if isinstance(value, str) and value.startswith("sqlite:///") and not value.startswith("sqlite:////") and cwd:
        return "sqlite:///" + os.path.normpath(os.path.join(cwd, value.removeprefix("sqlite:///")))
    if isinstance(value, list):
        return [_absolute_sqlite(v, cwd) for v in value]
    return value


def identity(app: str, task: dict, cwd: str | None) -> dict:
    """The fields that make a run of `app` the run it is (dotted name -> value), of its task config `task`."""
    flat: dict = {}
    _flatten(task, "", flat)
    if app == "optimize":
        flat = {k: flat.get(k, "study" if k == "role" else None) for k in STUDY_FIELDS}
    else:
        flat = {k: v for k, v in flat.items() if not _run_only(k)}
    return {k: _absolute_sqlite(v, cwd) for k, v in flat.items()}


def differences(theirs: dict, ours: dict) -> list[str]:
    """The fields both identities have whose values differ, in our order."""
    return [k for k, v in ours.items() if k in theirs and theirs[k] != v]


def describe(app: str, task: dict, short: bool = False) -> str:
    """`the hexdesign-evaluate run of design planar on task smoke` (short: `design planar on task smoke`)."""
    get = lambda key: OmegaConf.select(OmegaConf.create(task), key, default=None)
    if app == "evaluate":
        what = f"design {get('design.name')} on task {get('task.name')}"
    elif app == "optimize":
        what = f"study {get('optimizer.study_name')} in {get('optimizer.storage')}"
    elif app == "compare":
        designs = [get("compare.optimized.name"), *(get("compare.baselines") or [])]
        what = f"comparison {get('compare.name')} of {', '.join(map(str, designs))} on {', '.join(map(str, get('compare.tasks') or []))}"
    else:
        what = "run"
    return what if short else f"the hexdesign-{app} run of {what}"


def _shown(value) -> str:
    text = json.dumps(value) if not isinstance(value, str) else value
    return text if len(text) <= 40 else ""


def _fields(names: list[str], theirs: dict, ours: dict) -> str:
    shown = []
    for k in names[:3]:
        a, b = _shown(theirs[k]), _shown(ours[k])
        shown.append(f"{k}: {a} there, {b} here" if a and b else k)
    more = f", and {len(names) - 3} more" if len(names) > 3 else ""
    return "; ".join(shown) + more


def task_config(config: DictConfig) -> dict:
    """The config as Hydra records it in .hydra/config.yaml (no hydra node; through YAML, as Hydra writes it)."""
    cfg = OmegaConf.create(OmegaConf.to_container(config, resolve=False))
    cfg.pop("hydra", None)
    return OmegaConf.to_container(OmegaConf.create(OmegaConf.to_yaml(cfg)), resolve=False)


def recorded_run(folder: Path) -> tuple[str, dict, str | None] | None:
    """(app config name, task config, working directory) of the run Hydra recorded in `folder`; None when there is
    none, or a record cut short (which run it was cannot be told)."""
    try:
        if not (folder / ".hydra" / "config.yaml").is_file():
            return None
        hydra = OmegaConf.load(folder / ".hydra" / "hydra.yaml")
        task = OmegaConf.to_container(OmegaConf.load(folder / ".hydra" / "config.yaml"), resolve=False)
    except Exception:  # noqa: BLE001 - unreadable: nothing known to protect (as refuse_other_apps_folder)
        return None
    name = OmegaConf.select(hydra, "hydra.job.config_name")
    if not name or not isinstance(task, dict):
        return None
    return str(name), task, OmegaConf.select(hydra, "hydra.runtime.cwd")


def another_run(config: DictConfig, folder: Path, this: str = "this command") -> str | None:
    """What `folder` holds when it is a run of this app other than the one `config` would run (the message's
    middle), else None: no record, another app's (refuse_other_apps_folder's), or the same run (a resume)."""
    app = OmegaConf.select(config, "hydra.job.config_name")
    if app not in RESUMING:
        return None
    earlier = recorded_run(folder)
    if earlier is None or earlier[0] != app:
        return None
    ours_task = task_config(config)
    if app == "optimize" and ours_task.get("role", "study") != "study":
        return None  # a sweeper's launcher job: its folder is the sweeper's (a new number per job)
    _, theirs_task, their_cwd = earlier
    cwd = OmegaConf.select(config, "hydra.runtime.cwd") or os.getcwd()
    theirs, ours = identity(app, theirs_task, their_cwd), identity(app, ours_task, cwd)
    differ = differences(theirs, ours)
    if not differ:
        return None
    return (f"{folder} holds {describe(app, theirs_task)}; {this} is another ({describe(app, ours_task, short=True)}; "
            f"{_fields(differ, theirs, ours)}) and would replace its files")


def refuse_another_run(config: DictConfig, folder: Path, field: str, this: str = "this command") -> None:
    """ConfigError when `folder` holds another run of this app (`another_run`)."""
    found = another_run(config, folder, this)
    if found is not None:
        raise ConfigError(field, f"{found}: choose another {field} or remove it")


def refuse_another_study_sweep(config: DictConfig, sweep: Path) -> None:
    """hexdesign's sweeper runs a study in the sweep folder (summary.json, history.csv; its launcher jobs in numbered
    subfolders): a sweep folder whose jobs' records name another study (`optimizer.study_name`, `optimizer.storage`)
    is refused. Only the study matters there: the jobs' own settings are the study's (role=evaluate, design.xi)."""
    target = str(OmegaConf.select(config, "hydra.sweeper._target_") or "")
    if OmegaConf.select(config, "hydra.job.config_name") != "optimize" or not target.endswith("HexdesignSweeper") or not sweep.is_dir():
        return
    jobs = sorted((p for p in sweep.iterdir() if p.is_dir() and p.name.isdigit()), key=lambda p: int(p.name))
    earlier = next((r for r in map(recorded_run, jobs) if r is not None and r[0] == "optimize"), None)
    if earlier is None:
        return
    _, theirs_task, their_cwd = earlier
    ours_task = task_config(config)
    keys = STUDY_FIELDS[1:]
    theirs = {k: v for k, v in identity("optimize", theirs_task, their_cwd).items() if k in keys}
    ours = {k: v for k, v in identity("optimize", ours_task, OmegaConf.select(config, "hydra.runtime.cwd") or os.getcwd()).items() if k in keys}
    differ = differences(theirs, ours)
    if differ:
        raise ConfigError("hydra.sweep.dir", f"{sweep} holds {describe('optimize', theirs_task)}; this sweep is another "
                                             f"({describe('optimize', ours_task, short=True)}; {_fields(differ, theirs, ours)}) and "
                                             "would replace its files: choose another hydra.sweep.dir or remove it")
