"""Tracking settings (conf/tracking/); importing this needs no MLflow."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class TrackingConfig:
    enabled: bool = True
    tracking_uri: str = "sqlite:///outputs/mlflow.db"
    artifact_root: str = "outputs/mlartifacts"  # used when the experiment is first created
    experiment: str = "hexdesign"
