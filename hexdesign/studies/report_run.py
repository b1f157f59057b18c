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


def study_dir(cfg: ReportConfig) -> Path | None:
    """The study's run directory (its summary.json, history.csv, best_so_far.png), refused when it is not one."""
    if not cfg.study_dir:
        return None
    src = Path(cfg.study_dir)
    if not (src / "summary.json").exists() or "n_evaluations" not in (src / "summary.json").read_text():
        raise ConfigError("study_dir", f"{src} is not a hexdesign-optimize run (no study summary.json there)")
    return src


def comparison_dir(cfg: ReportConfig) -> Path | None:
    """The comparison's files: its run directory, or its MLflow artifacts downloaded to a temporary folder; None
    when only a study is reported."""
    if cfg.compare_dir:
        src = Path(cfg.compare_dir)
        if not (src / "summary.csv").exists():
            raise ConfigError("compare_dir", f"{src} is not a hexdesign-compare run (no summary.csv)")
        return src
    if cfg.compare_run:
        import mlflow

        from hexdesign.optimize.storage import check_storage

        check_storage(cfg.tracking_uri, "tracking_uri", database_only=True, must_exist=True)  # never created by the lookup

        try:
            return Path(mlflow.artifacts.download_artifacts(run_id=cfg.compare_run, tracking_uri=cfg.tracking_uri, dst_path=tempfile.mkdtemp()))
        except Exception as e:  # noqa: BLE001
            raise ConfigError("compare_run", f"cannot fetch the artifacts of MLflow run '{cfg.compare_run}' ({type(e).__name__})") from None
    if cfg.study_dir:
        return None
    raise ConfigError("compare_dir", "give study_dir=<hexdesign-optimize run>, compare_dir=<hexdesign-compare run> or "
                                     "compare_run=<MLflow run id>, or a study and a comparison together")


def make_report(cfg: ReportConfig, out: Path) -> tuple[Path, Path]:
    """report.html and report.md in out."""
    study = study_dir(cfg)  # refused before anything is fetched, imported or written
    comparison = comparison_dir(cfg)
    from hexdesign.studies.report import build_report  # pandas and matplotlib: not needed to compose configs or refuse them

    return build_report(comparison, Path(out), study, cfg.title)
