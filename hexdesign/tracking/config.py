"""Tracking settings (hexdesign/conf/tracking/); importing this needs no MLflow."""

from __future__ import annotations

from dataclasses import dataclass

from hexdesign.errors import ConfigError

MLFLOW_SCHEMES = ("http", "https", "file", "databricks")  # besides the database URLs SQLAlchemy knows


@dataclass
class TrackingConfig:
    enabled: bool = True
    tracking_uri: str = "sqlite:///outputs/mlflow.db"
    artifact_root: str = "outputs/mlartifacts"  # used when the experiment is first created
    experiment: str = "hexdesign"
    export_onnx: bool = False  # every tracked policy.pt also as policy.onnx (hexdesign-export's export)

    def validate(self, prefix: str = "tracking") -> None:
        if not self.enabled:
            return
        if not self.experiment.strip():
            raise ConfigError(f"{prefix}.experiment", "must not be empty")
        scheme = self.tracking_uri.split("://", 1)[0] if "://" in self.tracking_uri else ""
        if scheme in ("", "file"):  # MLflow 3's folder store is in maintenance mode: it refuses new runs (after the training)
            raise ConfigError(f"{prefix}.tracking_uri", f"must be a database URL (sqlite:///outputs/mlflow.db, postgresql://...) or an "
                                                        f"MLflow server (http://host:5000), got {self.tracking_uri!r}")
        if scheme.split("+")[0] not in MLFLOW_SCHEMES:
            from hexdesign.optimize.storage import check_storage_url

            check_storage_url(self.tracking_uri, f"{prefix}.tracking_uri")
