"""`hexdesign-report`'s core: find the comparison (a run directory or an MLflow run) and build its page."""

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
    study_dir: Optional[str] = None  # optional hexdesign-optimize run directory (best-so-far curve)
    tracking_uri: str = "sqlite:///outputs/mlflow.db"
    title: str = "hexdesign report"


def comparison_dir(cfg: ReportConfig) -> Path:
    """The comparison's files: its run directory, or its MLflow artifacts downloaded to a temporary folder."""
    if cfg.compare_dir:
        src = Path(cfg.compare_dir)
        if not (src / "summary.csv").exists():
            raise ConfigError("compare_dir", f"{src} is not a hexdesign-compare run (no summary.csv)")
        return src
    if cfg.compare_run:
        import mlflow

        try:
            return Path(mlflow.artifacts.download_artifacts(run_id=cfg.compare_run, tracking_uri=cfg.tracking_uri, dst_path=tempfile.mkdtemp()))
        except Exception as e:  # noqa: BLE001
            raise ConfigError("compare_run", f"cannot fetch the artifacts of MLflow run '{cfg.compare_run}' ({type(e).__name__})") from None
    raise ConfigError("compare_dir", "give compare_dir=<hexdesign-compare run> or compare_run=<MLflow run id>")


def make_report(cfg: ReportConfig, out: Path) -> tuple[Path, Path]:
    """report.html and report.md in out."""
    from hexdesign.studies.report import build_report  # pandas and the comparison code: not needed to compose configs

    return build_report(comparison_dir(cfg), Path(out), Path(cfg.study_dir) if cfg.study_dir else None, cfg.title)
