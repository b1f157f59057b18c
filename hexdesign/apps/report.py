"""hexdesign-report: one self-contained HTML page (and Markdown) of a comparison and its study."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit
from hexdesign.apps.written import print_written
from hexdesign.errors import ConfigError
from hexdesign.studies.report import build_report


@dataclass
class ReportConfig:
    compare_dir: Optional[str] = None  # a hexdesign-compare run directory ...
    compare_run: Optional[str] = None  # ... or its MLflow run id
    study_dir: Optional[str] = None  # optional hexdesign-optimize run directory (best-so-far curve)
    tracking_uri: str = "sqlite:///outputs/mlflow.db"
    title: str = "hexdesign report"


ConfigStore.instance().store(name="report_schema", node=ReportConfig)


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="report")
@user_errors_exit
def main(dcfg: DictConfig) -> None:
    cfg = load_config(dcfg)
    if cfg.compare_dir:
        src = Path(cfg.compare_dir)
        if not (src / "summary.csv").exists():
            raise ConfigError("compare_dir", f"{src} is not a hexdesign-compare run (no summary.csv)")
    elif cfg.compare_run:
        import mlflow

        try:
            src = Path(mlflow.artifacts.download_artifacts(run_id=cfg.compare_run, tracking_uri=cfg.tracking_uri, dst_path=tempfile.mkdtemp()))
        except Exception as e:  # noqa: BLE001
            raise ConfigError("compare_run", f"cannot fetch the artifacts of MLflow run '{cfg.compare_run}' ({type(e).__name__})") from None
    else:
        raise ConfigError("compare_dir", "give compare_dir=<hexdesign-compare run> or compare_run=<MLflow run id>")
    page, text = build_report(src, run_dir(), Path(cfg.study_dir) if cfg.study_dir else None, cfg.title)
    print_written(page.parent)


if __name__ == "__main__":
    main()
