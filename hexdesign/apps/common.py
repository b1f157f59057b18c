"""What every Hydra entry point shares: checking the config before the run directory exists, error reporting, the run directory.

Bad input is refused before anything is written. `RefuseBadInput` (a Hydra callback every app's config
names) runs `load_config` on the composed config before Hydra creates the run directory; a refusal
found later inside an app (a damaged storage, an unreadable log) removes what Hydra created for the run
(its .hydra/ files, the log, the folders that did not exist before), so a refused run leaves nothing.
"""

from __future__ import annotations

import functools
import os
import re
import sys
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict

from hexdesign.apps.help import fast_help  # (and the resolver the apps' --help pages use)
from hexdesign.apps.run_folder import refuse_another_run
from hexdesign.checked_config import checked_config as load_config
from hexdesign.errors import ConfigError, RunFailedError, WriteFailedError
from hexdesign.files import check_creatable, write_json  # noqa: F401  (write_json: the apps' import of it)
from hexdesign.options import CONFIG_PATH  # noqa: F401  (the apps' config_path)


def run_dir() -> Path:
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


# directories of this run's hydra.run.dir that did not exist before Hydra made it (RefuseBadInput records them)
_CREATED_BY_RUN: list[Path] = []
# a hydra.run.dir that existed: its Hydra record and log as they were (RefuseBadInput reads them), put back when the
# app refuses the run: the earlier run's record stays its own (run_folder.py tells runs apart by it)
_EARLIER_RECORD: dict = {}
HYDRA_FILES = (".hydra/config.yaml", ".hydra/hydra.yaml", ".hydra/overrides.yaml")


class RefuseBadInput(Callback):
    """Hydra callback: check the composed config before Hydra creates the run directory; for a multirun, every
    job's config before the sweeper writes anything or launches a job (so a typo in a Slurm sweep is one line
    here, not eight queued jobs failing on their nodes)."""

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        try:
            jobs = check_sweep_jobs(config)
            sweep = Path(os.path.abspath(str(OmegaConf.select(config, "hydra.sweep.dir"))))
            check_creatable(sweep, "hydra.sweep.dir")
            refuse_other_apps_folder(config, sweep, "multirun.yaml", "hydra.sweep.dir")
            refuse_other_runs_in_sweep(config, sweep, jobs)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        run = Path(os.path.abspath(str(OmegaConf.select(config, "hydra.run.dir"))))
        _CREATED_BY_RUN[:] = [p for p in [run, *run.parents] if not p.exists()]
        _remember_record(run, f"{OmegaConf.select(config, 'hydra.job.name')}.log")
        try:
            load_config(config)
            check_creatable(run, "hydra.run.dir")
            refuse_other_apps_folder(config, run, ".hydra/hydra.yaml", "hydra.run.dir")
            refuse_another_run(config, run, "hydra.run.dir")  # the same app's folder, of another run (run_folder.py)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)
        warn_unused_tracking_settings(config)


def app_name(config_name: str) -> str:
    """The command an app's config belongs to: fit_motor -> hexdesign-fit-motor."""
    return f"hexdesign-{config_name.replace('_', '-')}"


def refuse_other_apps_folder(config: DictConfig, folder: Path, record: str, field: str) -> None:
    """A run folder that holds another app's run is refused: Hydra would replace that run's record (.hydra/, which
    `hexdesign-report` reads a study's settings from) and mix the two runs' files. The same app again is its own
    business: a resume, a rerun that replaces its files (`print_written` names an earlier run's files apart), or, for
    the resuming apps, another run of it, refused by `run_folder.refuse_another_run`."""
    earlier = folder / record
    if not earlier.is_file():
        return
    try:
        theirs = OmegaConf.select(OmegaConf.load(earlier), "hydra.job.config_name")
    except Exception:  # noqa: BLE001 - a record cut short: which app wrote it cannot be told, so nothing to protect
        return
    ours = OmegaConf.select(config, "hydra.job.config_name")
    if theirs and ours and theirs != ours:
        raise ConfigError(field, f"{folder} holds a {app_name(theirs)} run ({record}); {app_name(ours)} would replace its "
                                 f"record there: choose another folder (a subfolder, e.g. {folder / str(ours)}, is fine)")


def warn_unused_tracking_settings(config: DictConfig) -> None:
    """`experiment=analytic tracking.tracking_uri=...`: the preset chose tracking=none, so the store given is never
    used; one warning line says so (the run itself is valid)."""
    given = [o.split("=", 1)[0].lstrip("+") for o in OmegaConf.select(config, "hydra.overrides.task") or [] if "=" in o]
    fields = [g for g in given if g.startswith("tracking.") and g != "tracking.enabled"]
    if fields and OmegaConf.select(config, "tracking.enabled") is False:
        print(f"warning: {', '.join(fields)} given, but tracking is off (tracking=none, maybe chosen by a preset): "
              "nothing is tracked; add tracking=mlflow to track this run", file=sys.stderr)


def sweep_jobs(config: DictConfig) -> list[list[str]] | None:
    """The overrides of each job a basic sweep of `config` will launch (Hydra's own expansion: the sweeper's
    `params`, then the command line's overrides, their cross product); None when a job list is not known up front
    (a sweeper of our own or of a plugin that proposes as it goes, a range or interval sweep)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    target = str(OmegaConf.select(config, "hydra.sweeper._target_") or "")
    if not target.endswith(".BasicSweeper"):
        return None  # hexdesign's sweeper checks the study itself before its first batch; others propose as they go
    params = OmegaConf.select(config, "hydra.sweeper.params") or {}
    arguments = [f"{k}={v}" for k, v in params.items()] + list(OmegaConf.select(config, "hydra.overrides.task") or [])
    overrides = OverridesParser.create().parse_overrides(arguments)
    if any(o.is_sweep_override() and not o.is_discrete_sweep() for o in overrides):
        return None
    return [job for batch in BasicSweeper.split_arguments(overrides, None) for job in batch]


def check_sweep_jobs(config: DictConfig) -> list[tuple[list[str], DictConfig]]:
    """Compose every job of a basic sweep as its launcher will, and check it as a single run would be checked
    (ConfigError naming the field and the job). A few tenths of a second a job. Each job's overrides and config, in
    the order of their job numbers (none when the jobs are not known up front)."""
    from hydra.core.global_hydra import GlobalHydra

    jobs = sweep_jobs(config)
    if not jobs:
        return []
    loader = GlobalHydra.instance().config_loader()
    if len(jobs) > 20:
        print(f"checking the settings of the sweep's {len(jobs)} jobs before launching any", file=sys.stderr)
    composed = []
    for i, overrides in enumerate(jobs):
        try:
            job = composed_or_refused(functools.partial(loader.load_sweep_config, config, list(overrides)))
            load_config(job)
        except ConfigError as e:
            raise ConfigError(e.field, f"{e.problem}{which_jobs(e, i, jobs)}; nothing was launched") from None
        composed.append((list(overrides), job))
    return composed


def refuse_other_runs_in_sweep(config: DictConfig, sweep: Path, jobs: list[tuple[list[str], DictConfig]]) -> None:
    """A sweep folder whose job folders (<sweep>/<job number>: Hydra's subdir) hold other runs of the app than the
    sweep's jobs of those numbers is refused before any job starts (run_folder.py): the same sweep again resumes its
    jobs, a longer one adds jobs. A study of hexdesign's sweeper runs in the sweep folder itself: one of another study
    (its launcher jobs' records name it) is refused likewise."""
    from hexdesign.apps.run_folder import refuse_another_study_sweep

    shared = set.intersection(*(set(o) for o, _ in jobs)) if len(jobs) > 1 else set()
    for i, (overrides, job) in enumerate(jobs):
        with open_dict(job):
            job.hydra.job.id, job.hydra.job.num = i, i  # as the launcher sets them, for the job's subdir
        try:
            folder = sweep / str(OmegaConf.select(job, "hydra.sweep.subdir"))
        except Exception:  # noqa: BLE001 - a subdir made of what only the launcher knows: no folder to check
            continue
        swept = " ".join(o for o in overrides if o not in shared)
        refuse_another_run(job, folder, "hydra.sweep.dir", this=f"job {i} of this sweep" + (f" ({swept})" if swept else ""))
    refuse_another_study_sweep(config, sweep)


def which_jobs(e: ConfigError, i: int, jobs: list[list[str]]) -> str:
    """Which jobs of a sweep a refusal of its job i concerns: ` (job 3: design=franchi seed=2)` where the field is a
    swept one or a file a swept option chose, ` (all 4 jobs of the sweep)` where it is a setting the jobs share."""
    swept = [o for o in jobs[i] if o not in set.intersection(*map(set, jobs))] if len(jobs) > 1 else []
    field = re.sub(r"\[(\d+)\]", r".\1", e.field)
    keys = [o.split("=", 1)[0].lstrip("+~") for o in swept]
    from_a_file = e.problem.endswith(".yaml)")  # a file a swept option chose: that job's
    if swept and not from_a_file and not any(field.startswith(k) or k.startswith(field) for k in keys):
        return f" (all {len(jobs)} jobs of the sweep)"
    return f" (job {i}: {' '.join(swept)})" if swept else ""


def composed_or_refused(compose, config_name: str | None = None):
    """`compose()`, with Hydra's refusal of an unknown field or a mistyped value as the ConfigError a single run gets
    (`config_name`: the app, named in the refusal of a group it does not use)."""
    import yaml
    from hydra.errors import ConfigCompositionException

    from hexdesign.checked_config import composition_refusal, yaml_refusal

    try:
        return compose()
    except yaml.YAMLError as e:  # a file of the user's that is not YAML
        raise yaml_refusal(e, sys.argv[1:]) from None
    except ConfigCompositionException as e:
        err = composition_refusal(e, config_name, sys.argv[1:])
        if err is None:
            raise
        raise err from None


def _remember_record(run: Path, log: str) -> None:
    """The Hydra record and log an existing run folder holds (none: the folder is new), for remove_hydra_files."""
    _EARLIER_RECORD.clear()
    if not run.is_dir():
        return
    try:
        files = {name: (run / name).read_bytes() if (run / name).is_file() else None for name in HYDRA_FILES}
        size = (run / log).stat().st_size if (run / log).is_file() else None
    except OSError:  # unreadable: nothing to put back
        return
    _EARLIER_RECORD.update(run=run, files=files, log=log, log_size=size, hydra_dir=(run / ".hydra").is_dir())


def _restore_record(run: Path) -> None:
    """Put back the Hydra record and log of a folder that existed, as RefuseBadInput found them."""
    try:
        for name, data in _EARLIER_RECORD["files"].items():
            if data is None:
                (run / name).unlink(missing_ok=True)
            else:
                (run / name).write_bytes(data)
        log, size = run / _EARLIER_RECORD["log"], _EARLIER_RECORD["log_size"]
        if size is None:
            log.unlink(missing_ok=True)
        elif log.is_file():
            os.truncate(log, size)
        if not _EARLIER_RECORD["hydra_dir"]:
            (run / ".hydra").rmdir()
    except OSError:  # not empty, or not writable: what can be put back is
        pass


def remove_hydra_files(run: Path | None) -> None:
    """Undo what Hydra wrote for a refused run: its own files, then the folders this run created while empty.
    Files the app wrote stay (and so does their folder): this only removes what Hydra made. In a folder that existed,
    Hydra's record and log are put back as they were (an earlier run's record stays its own)."""
    if run is not None and _EARLIER_RECORD.get("run") == Path(os.path.abspath(run)):
        _restore_record(_EARLIER_RECORD["run"])
        return
    if run is None or not _CREATED_BY_RUN or Path(os.path.abspath(run)) != _CREATED_BY_RUN[0]:
        return
    from hydra.core.hydra_config import HydraConfig

    names = [*HYDRA_FILES, f"{HydraConfig.get().job.name}.log"]
    for name in names:
        (run / name).unlink(missing_ok=True)
    for d in [run / ".hydra", *_CREATED_BY_RUN]:
        try:
            d.rmdir()
        except FileNotFoundError:
            continue
        except OSError:  # not empty: the app wrote something, or the folder holds other runs
            return


RESUMING_APPS = ("optimize", "evaluate", "compare")  # after Ctrl-C (interrupted_line) the same command goes on; the others start again


def user_errors_exit(fn, config_name: str | None = None):
    """Turn a ConfigError into one line on stderr and exit code 2 (no traceback), leaving no run folder behind;
    an evaluation that went non-finite into one line and exit code 1 (and no result files), as a write the machine
    refused (write_refused: the file or store, and how to go on); Ctrl-C (SIGINT, also
    `timeout -s INT`) into one line saying how that app goes on (interrupted_line) and exit code 130."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from hexdesign import interrupts

        interrupts.install()
        try:
            return fn(*args, **kwargs)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            remove_hydra_files(_current_run_dir())
            sys.exit(2)
        except RunFailedError as e:  # the run was valid but failed (non-finite, an export beyond its tolerance): its log stays, no result is written
            print(f"error: {e}", file=sys.stderr)
            sys.exit(1)
        except Exception as e:
            line = write_refused(e, args[0] if args and isinstance(args[0], DictConfig) else None, config_name)
            if line is None:
                raise
            print(f"error: {line}", file=sys.stderr)
            sys.exit(1)
        except KeyboardInterrupt:
            # the interrupt may have stopped a library between two updates of its own objects (matplotlib's
            # CallbackRegistry.connect, found by tests/test_compare_resume.py): on the way out their finalizers may fail;
            # Python would print each as "Exception ignored ... Traceback" after the line below, which is no news
            sys.unraisablehook = lambda unraisable: None
            print(interrupted_line(config_name, _current_run_dir(), args[0] if args and isinstance(args[0], DictConfig) else None),
                  file=sys.stderr)
            sys.exit(130)

    return wrapper


def interrupted_line(config_name: str | None, run: Path | None, config: DictConfig | None = None) -> str:
    """The one line after Ctrl-C: what the interrupted app keeps and how the same command goes on, for that app (a study
    resumes from its storage, in any run folder where its checkpoints lie beside a SQLite file; an evaluation and a
    comparison from their last halving boundary in the same run folder; the other apps start again)."""
    here = f"hydra.run.dir={run}"
    if config_name == "optimize":
        return "interrupted: nothing finished is lost; " + _study_resumes(config, run)
    if config_name == "evaluate":
        return ("interrupted: nothing finished is lost; the same command resumes the evaluation from its last halving boundary "
                f"when run again in the same folder ({here}); one stopped before its first boundary starts again")
    if config_name == "compare":
        return ("interrupted: nothing finished is lost; the same command resumes the comparison, each batch of trainings from "
                f"its last halving boundary, when run again in the same folder ({here})")
    if config_name is None:  # a caller without an app of its own
        return f"interrupted: nothing finished is lost; the same command goes on from what was kept ({here})"
    return f"interrupted: nothing half-written was kept; the same command starts {app_name(config_name)} again ({here})"


def _study_resumes(config: DictConfig | None, run: Path | None) -> str:
    """hexdesign-optimize's part: which study in which storage, and where the designs cut off in training resume
    from (their halving checkpoints: beside a SQLite storage, else in this run folder)."""
    here = f"hydra.run.dir={run}"
    name, storage = (OmegaConf.select(config, f"optimizer.{k}", default=None) if config is not None else None
                     for k in ("study_name", "storage"))
    kind = OmegaConf.select(config, "objective.kind", default=None) if config is not None else None
    if not name or not storage:
        return f"the same command resumes the study, and each design cut off in training from its last halving boundary ({here})"
    try:
        from sqlalchemy.engine import make_url

        shown = make_url(str(storage)).render_as_string(hide_password=True)
    except Exception:  # noqa: BLE001 - a courtesy: a URL sqlalchemy cannot read is shown without its credentials
        shown = re.sub(r"//[^/@]*@", "//***@", str(storage))
    study = f"the same command resumes study '{name}' in {shown}"
    from hexdesign.optimize.objectives import STAND_INS

    if kind in STAND_INS:  # nothing is trained: no halving boundary to resume from
        return f"{study} (this run's folder: {here})"
    from hexdesign.optimize.objectives import checkpoint_dir

    out = run or Path(".")
    kept = checkpoint_dir(OmegaConf.create({"storage": storage, "study_name": name}), out)
    if kept == out / "evaluations" / "checkpoints":  # not beside a SQLite file: in this run's folder
        return f"{study}, each design cut off in training from its last halving boundary when run again in the same folder ({here})"
    return f"{study}, each design cut off in training from its last halving boundary (kept in {kept}/, beside the storage; this run's folder: {here})"


SQLITE_HINTS = {"unable to open database file": " (SQLite writes a journal beside the file: is its folder writable?)",
                "attempt to write a readonly database": " (the file read-only, or removed or replaced while the app ran)"}


def write_refused(e: Exception, config: DictConfig | None, config_name: str | None, before_start: bool = False) -> str | None:
    """A write the machine refused mid-run (a full disk, `ulimit -f`, a folder or storage made read-only, removed or
    replaced) as one line: the file or store and the reason, and what a rerun does; None when `e` is no such failure.
    The file writers leave nothing half-written (hexdesign.files.atomic_write), a study gives its batch back, an
    evaluation keeps its last checkpoint. `before_start`: refused to Hydra, writing its record of the run."""
    from hexdesign.files import refused_write

    reason = refused_write(e)
    if reason is None:
        return None
    if isinstance(e, OSError) and not isinstance(e, WriteFailedError) and not e.filename:  # a write() refused: no name
        what = "Hydra's record of the run (.hydra/)" if before_start else "a file"
        reason = f"could not write {what}: {e.strerror or e}"
    if not isinstance(e, OSError):  # SQLite under optuna, the ledger or MLflow: which store, from where it was raised
        import traceback

        mlflow = any("/mlflow/" in f.filename for f in traceback.extract_tb(e.__traceback__))
        field = "tracking.tracking_uri" if mlflow else "optimizer.storage"
        url = next((v for f in (field, f"compare.{field}") if config is not None and (v := OmegaConf.select(config, f))), None)
        if url and url.startswith("sqlite:///") and not Path(url.removeprefix("sqlite:///")).exists():
            return (f"{field}: {url.removeprefix('sqlite:///')} was removed while the app ran (SQLite: {reason}): what it held "
                    "is gone, and the same command starts anew")
        reason = f"{field}: writing {url or 'the store'} failed: {reason}{SQLITE_HINTS.get(reason, '')}"
    if before_start:
        return f"{reason}; the app did not start: once it can be written, the same command runs it"
    run = _current_run_dir()
    where = f" (hydra.run.dir={run})" if run is not None else ""
    if config_name is None or config_name in RESUMING_APPS:
        return f"{reason}; nothing finished is lost: once it can be written, the same command resumes{where}"
    return f"{reason}; nothing half-written was kept: once it can be written, the same command starts {app_name(config_name)} again"


def refuse_empty_groups(argv: list[str]) -> None:
    """`design=null` (or `design=`) names no option of a group: Hydra's defaults list fails on it with a traceback,
    before any of our checks; one line and exit code 2 instead."""
    from hexdesign.options import option_names

    groups = {p.name for p in Path(__file__).resolve().parents[1].joinpath("conf").iterdir() if p.is_dir() and not p.name.startswith("_")}
    for arg in argv:
        group, eq, value = arg.partition("=")
        if eq and group in groups - {"schema"} and (value.strip() in ("", "null", "None", "~") or _not_a_name(value.strip())):
            print(f"error: {group}: choose one of the {group} options {option_names(group)}, got {value.strip() or 'nothing'}",
                  file=sys.stderr)
            sys.exit(2)


def refuse_unusable_flags(argv: list[str]) -> None:
    """`--config-dir` naming no folder (Hydra: "Additional config directory ... not found", exit 1) and `-m` with
    `--cfg` (Hydra's ValueError traceback) as one line and exit code 2."""
    from hexdesign.apps.help import config_dir_of

    folder, rest = config_dir_of(argv)
    if folder is not None and not folder.strip():
        print("error: --config-dir: give a folder (--config-dir <folder>)", file=sys.stderr)
        sys.exit(2)
    if folder is not None and not os.path.isdir(folder):
        print(f"error: --config-dir: '{os.path.abspath(folder)}' is not a folder", file=sys.stderr)
        sys.exit(2)
    if {"-m", "--multirun"} & set(rest) and any(a.split("=")[0] in ("--cfg", "-c", "--info", "-i") for a in rest):
        flag = next(a.split("=")[0] for a in rest if a.split("=")[0] in ("--cfg", "-c", "--info", "-i"))
        print(f"error: {flag}: Hydra shows one run's config, not a sweep's; drop -m to read a job's (give one value of "
              "each swept setting)", file=sys.stderr)
        sys.exit(2)


def refuse_before_cfg(config_name: str, argv: list[str]) -> None:
    """`--cfg job` prints the composed config without running the app, so no check of ours ran (Hydra calls no
    callback): `optimizer.feasible_only=2 --cfg job` printed `true`. The settings are checked as `--help` checks them
    (devices and the fields a run must be given left out), a refusal one line and exit code 2."""
    if not any(a.split("=")[0] in ("--cfg", "-c") for a in argv) or {"--help", "-h", "-m", "--multirun"} & set(argv):
        return
    from hexdesign.apps.help import HelpSettingError, config_dir_of, render_help

    folder, rest = config_dir_of(argv)
    overrides, skip = [], False
    for a in rest:  # the flags and their values left out (`--cfg job`, `--package x`)
        if skip:
            skip = False
        elif a in ("--cfg", "-c", "--package", "-p", "--resolve"):
            skip = a != "--resolve"
        elif not a.startswith("-"):
            overrides.append(a)
    try:
        render_help(config_name, overrides, check=True, config_dir=folder)
    except (HelpSettingError, ConfigError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except Exception:  # noqa: BLE001 - what does not compose: Hydra's --cfg reports it as before
        return


def refuse_unusable_indexes(argv: list[str]) -> None:
    """`~optimizer.stages[2]` (OmegaConf's TypeError: a list element cannot be deleted) and `design.pairs[-1]` (Hydra's
    lexer traceback: indexes count from 0) as one line and exit code 2."""
    for arg in argv:
        key, eq, _ = arg.partition("=")
        if not (eq or key.startswith("~")) or key.startswith("-") or not re.search(r"\[[^\]]*\]|\.\d+(\.|$)", key):
            continue
        bad = re.search(r"\[([^\]]*)\]", key)
        if bad and not bad.group(1).isdigit():
            print(f"error: {key.lstrip('+~')}: a list element is named by its index, from 0 (e.g. [0]), got [{bad.group(1)}]", file=sys.stderr)
            sys.exit(2)
        if key.startswith("~") and re.search(r"(\[\d+\]|\.\d+)$", key):
            from hexdesign.checked_config import field_name

            name = field_name(key)
            whole = re.sub(r"(\[\d+\])$", "", name)
            print(f"error: {name}: a list element cannot be removed on the command line; give the list whole ({whole}=[...])",
                  file=sys.stderr)
            sys.exit(2)


def _not_a_name(value: str) -> bool:
    """`design=5`, `tracking=true`: Hydra reads a number or a bool, then fails on it with a traceback (a group's option
    is a name)."""
    return value.lower() in ("true", "false") or re.fullmatch(r"[-+]?(\d[\d_]*)?\.?\d*([eE][-+]?\d+)?", value) is not None


def refuse_unknown_overrides(config_name: str | None = None) -> None:
    """`airframe.k_ff=1` (a field that does not exist, given without `+`) as one line naming the nearest field and exit
    code 2, as `+airframe.k_ff=1` is; Hydra's own message (exit 1) suggests the `+` instead. `stop_after_s=abc` (a
    value of the wrong type) likewise: one line, not Hydra's five. Hydra reports a failed
    composition inside `hydra._internal.utils.run_and_report`: the refusal wraps what it runs (Hydra 1.3; any other
    error goes on to Hydra's reporting as before; tests/test_refusals_first_hour.py)."""
    import hydra._internal.utils as hydra_utils

    report = hydra_utils.run_and_report
    if getattr(report, "refuses_unknown_overrides", False):
        return

    def refusing(func):
        try:
            return composed_or_refused(func, config_name)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)
        except Exception as e:  # Hydra's own writes (.hydra/config.yaml, before the app runs) refused: one line too
            if (line := write_refused(e, None, config_name, before_start=True)) is None:
                raise
            print(f"error: {line}", file=sys.stderr)
            sys.exit(1)

    def run_and_report(func):
        return report(lambda: refusing(func))

    run_and_report.refuses_unknown_overrides = True
    hydra_utils.run_and_report = run_and_report


def hexdesign_app(config_name: str):
    """An app's entry point: Hydra's main over hexdesign/conf/<config_name>.yaml, ConfigError and
    RunFailedError as one line and an exit code (user_errors_exit), and a fast `--help` (help.fast_help)."""
    import hydra

    def decorate(fn):
        hydra_main = hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name=config_name)
        main = fast_help(config_name)(hydra_main(user_errors_exit(fn, config_name)))

        @functools.wraps(main)
        def checked(*args, **kwargs):
            if not args and not kwargs:
                from hexdesign.checked_config import indexes_as_hydra_reads_them

                refuse_unusable_flags(sys.argv[1:])
                refuse_unusable_indexes(sys.argv[1:])
                sys.argv[1:] = indexes_as_hydra_reads_them(sys.argv[1:])
                load_plugins()
                refuse_empty_groups(sys.argv[1:])
                refuse_unknown_overrides(config_name)
                refuse_before_cfg(config_name, sys.argv[1:])
            return main(*args, **kwargs)

        return checked

    return decorate


def load_plugins() -> None:
    """Hydra imports every module under `hydra_plugins` when an app starts (README, "Extending"). A plugin that
    raises there (a name registered twice, a bug of its own) is one line naming it and where, and exit code 2,
    before anything else (Hydra's is a traceback, even for `--help`); one that cannot be imported is one warning
    line naming it and what is missing (Hydra's is six, and the app then refuses the plugin's options as unknown)."""
    import traceback
    import warnings

    from hydra.core.plugins import Plugins

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            Plugins.instance()
        except Exception as e:  # noqa: BLE001 - whatever a plugin's import raised: the user's plugin, named
            frames = traceback.extract_tb(e.__traceback__)
            parts = next((Path(f.filename).with_suffix("").parts for f in frames if "hydra_plugins" in Path(f.filename).parts), None)
            module = ".".join(parts[parts.index("hydra_plugins"):]).removesuffix(".__init__") if parts else frames[-1].filename
            print(f"error: plugin {module} failed to load: {type(e).__name__}: {e} ({frames[-1].filename}:{frames[-1].lineno})",
                  file=sys.stderr)
            sys.exit(2)
    for w in caught:
        text = str(w.message)
        if "Error importing '" in text and "Plugin is incompatible" in text:
            module = text.split("Error importing '", 1)[1].split("'", 1)[0]
            reason = text.strip().splitlines()[-1].strip()
            print(f"warning: plugin {module} was not loaded ({reason}); the options it adds are missing", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _current_run_dir() -> Path | None:
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return None
    return Path(HydraConfig.get().runtime.output_dir)
