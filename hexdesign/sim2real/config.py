"""Settings of the sim-to-real steps: fitting the motor model to a flight log, exporting a policy."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from omegaconf import MISSING

from hexdesign.design.airframe import AirframeConstants
from hexdesign.files import check_local_file, check_policy_file
from hexdesign.validation import at_least, positive


@dataclass
class ExportConfig:
    run: str = MISSING  # a policy.pt file or an MLflow run id with a policy.pt artifact
    tracking_uri: Optional[str] = "sqlite:///outputs/mlflow.db"
    airframe: AirframeConstants = field(default_factory=AirframeConstants)  # speed limits for the conventions page
    check_samples: int = 1000  # random observations on which ONNX and C are compared with torch
    tolerance: float = 1e-5  # largest |action difference| allowed between torch and the ONNX or C export

    def validate(self, prefix: str = "") -> None:
        check_policy_file(str(self.run), "run")
        at_least("check_samples", self.check_samples, 1)
        positive("tolerance", self.tolerance)


@dataclass
class FitMotorConfig:
    data: str = MISSING  # CSV with time_s, motor, command_rps, measured_rps[, run]
    airframe: AirframeConstants = field(default_factory=AirframeConstants)  # speed limits
    plot_series: int = 4  # series drawn in fit.png

    def validate(self, prefix: str = "") -> None:
        check_local_file(self.data, "data")
        at_least("plot_series", self.plot_series, 1)
