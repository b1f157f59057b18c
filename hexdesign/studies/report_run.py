"""`hexdesign-report`'s core: find the study and the comparison (run directories, or a comparison's MLflow run) and build
their page."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from hexdesign.errors import ConfigError


@dataclass
class ReportConfig:
    compare_dir: Optional[str] = None  # a hexdesign-compare run directory ...
    compare_run: Optional[str] = None  # ... or its MLflow run id
    study_dir: Optional[str] = None  # a hexdesign-optimize run directory: the study alone, or beside the comparison
    tracking_uri: str = "sqlite:///outputs/mlflow.db"
    title: str = "hexdesign report"

    def validate(self, prefix: str = "") -> None:
        """The folders given, refused before the run as by `--help` and `--cfg job` (an MLflow run is looked up by the run)."""
        study_dir(self)
        local_comparison_dir(self)


def study_dir(cfg: ReportConfig) -> Path | None:
    """The study's run directory (its summary.json, history.csv, best_so_far.png), refused when it is not one."""
    if not cfg.study_dir:
        return None
    src = Path(cfg.study_dir)
    if not src.is_dir():
        raise ConfigError("study_dir", f"{src} {'is a file, not' if src.exists() else 'does not exist: give'} a hexdesign-optimize run folder")
    if not (src / "summary.json").is_file():
        raise ConfigError("study_dir", f"{src} is not a hexdesign-optimize run (no study summary.json there)")
    if "n_evaluations" not in read_json(src / "summary.json", "study_dir"):  # damaged: refused as such
        raise ConfigError("study_dir", f"{src} is not a hexdesign-optimize run (its summary.json is another app's)")
    return src


def local_comparison_dir(cfg: ReportConfig) -> Path | None:
    """The comparison's run directory (compare_dir), refused when it is not one; None when none is given."""
    if not cfg.compare_dir:
        return None
    src = Path(cfg.compare_dir)
    if not src.is_dir():
        raise ConfigError("compare_dir", f"{src} {'is a file, not' if src.exists() else 'does not exist: give'} a hexdesign-compare run folder")
    if not (src / "summary.csv").exists():
        raise ConfigError("compare_dir", f"{src} is not a hexdesign-compare run (no summary.csv)")
    return src


def comparison_dir(cfg: ReportConfig, fetch_into: str | None = None) -> Path | None:
    """The comparison's files: its run directory, or its MLflow artifacts downloaded into `fetch_into` (a temporary
    folder of the caller's, made here when not given); None when only a study is reported."""
    if cfg.compare_dir:
        return local_comparison_dir(cfg)
    if cfg.compare_run:
        import mlflow

        from hexdesign.optimize.storage import check_storage

        check_storage(cfg.tracking_uri, "tracking_uri", database_only=True, must_exist=True)  # never created by the lookup

        try:
            return Path(mlflow.artifacts.download_artifacts(run_id=cfg.compare_run, tracking_uri=cfg.tracking_uri,
                                                            dst_path=fetch_into or tempfile.mkdtemp()))
        except Exception as e:  # noqa: BLE001 - MLflow's reason, its first line (a run id that is not there, a lost store)
            reason = (str(e).strip().splitlines() or [type(e).__name__])[0][:200]
            raise ConfigError("compare_run", f"cannot fetch the artifacts of MLflow run '{cfg.compare_run}' in {cfg.tracking_uri}: "
                                             f"{reason}") from None
    if cfg.study_dir:
        return None
    raise ConfigError("compare_dir", "give study_dir=<hexdesign-optimize run>, compare_dir=<hexdesign-compare run> or "
                                     "compare_run=<MLflow run id>, or a study and a comparison together")


# what the page reads of each file (the other columns and keys are optional): a file without them is damaged
STUDY_KEYS = ("study", "n_evaluations")
HISTORY_COLUMNS = ("trial", "task_performance", "feasible", "pruned")
COMPARISON_COLUMNS = ("design", "variant", "train_task", "eval_task", "field", "scale")
DESIGNS_KEYS = ("poses", "optimized_xi", "matched_arm_length_m")


def _damaged(field: str, path: Path, why: str) -> ConfigError:
    return ConfigError(field, f"{path} {why}: a damaged or unfinished run's file (the report needs it whole)")


def read_json(path: Path, field: str, keys=()) -> dict:
    """A run's JSON file as a dict with `keys`, or the ConfigError naming the field that points at its run."""
    import json

    if not path.is_file():
        raise ConfigError(field, f"{path.parent} has no {path.name} (not a finished run of the app it should be)")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise _damaged(field, path, f"is not valid JSON ({getattr(e, 'msg', None) or type(e).__name__})") from None
    if not isinstance(data, dict) or any(k not in data for k in keys):
        raise _damaged(field, path, f"lacks {', '.join(k for k in keys if not isinstance(data, dict) or k not in data)}")
    return data


def check_csv(path: Path, field: str, columns) -> None:
    """A run's CSV table, refused when pandas cannot read it or a column the page reads is missing."""
    import pandas as pd

    if not path.is_file():
        raise ConfigError(field, f"{path.parent} has no {path.name} (not a finished run of the app it should be)")
    try:
        table = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise _damaged(field, path, "is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as e:
        raise _damaged(field, path, f"is not a CSV table ({str(e).splitlines()[0]})") from None
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise _damaged(field, path, f"lacks the columns {', '.join(missing)} (it has {', '.join(map(str, table.columns))})")


def check_inputs(study: Path | None, comparison: Path | None, compare_field: str) -> None:
    """Every file the page reads, read once before anything is written: a truncated summary.json or a history.csv of
    other columns was a traceback from inside the page (exit 1, the run folder left behind)."""
    if study is not None:
        st = read_json(study / "summary.json", "study_dir", STUDY_KEYS)
        best = st.get("best_trial")
        if best is not None and (isinstance(best, bool) or not isinstance(best, int)):
            raise _damaged("study_dir", study / "summary.json", f"has best_trial {best!r}, not a trial number")
        if (study / "history.csv").exists():
            check_csv(study / "history.csv", "study_dir", HISTORY_COLUMNS)
    if comparison is not None:
        check_csv(comparison / "summary.csv", compare_field, COMPARISON_COLUMNS)
        read_json(comparison / "designs.json", compare_field, DESIGNS_KEYS)


def make_report(cfg: ReportConfig, out: Path) -> tuple[Path, Path]:
    """report.html and report.md in out; a comparison fetched from MLflow is read from a temporary folder, removed
    after."""
    study = study_dir(cfg)  # refused before anything is fetched, imported or written
    with tempfile.TemporaryDirectory(prefix="hexdesign-report-") as fetched:
        comparison = comparison_dir(cfg, fetched)
        check_inputs(study, comparison, "compare_dir" if cfg.compare_dir else "compare_run")
        from hexdesign.studies.report import build_report  # pandas and matplotlib: not needed to compose configs or refuse them

        return build_report(comparison, Path(out), study, cfg.title)
