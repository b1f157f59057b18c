"""hexdesign-export run=<policy.pt or MLflow run id>: ONNX + C99 policy with normalization folded in."""

from __future__ import annotations

import logging
import sys
from dataclasses import dataclass, field
from typing import Optional

import hydra
import numpy as np
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig

import hexdesign.config  # noqa: F401
from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit, write_json
from hexdesign.design.airframe import AirframeConstants
from hexdesign.sim.simulator import OBS_DIM
from hexdesign.sim2real.export import DeployedPolicy, c_actions, export_c, export_onnx, load_policy_state, write_conventions
from hexdesign.validation import at_least, positive

log = logging.getLogger(__name__)


@dataclass
class ExportConfig:
    run: str = MISSING  # a policy.pt file or an MLflow run id with a policy.pt artifact
    tracking_uri: Optional[str] = "sqlite:///outputs/mlflow.db"
    airframe: AirframeConstants = field(default_factory=AirframeConstants)  # speed limits for the conventions page
    check_samples: int = 1000  # random observations on which ONNX and C are compared with torch
    tolerance: float = 1e-5  # largest |action difference| allowed between torch and the ONNX or C export

    def validate(self, prefix: str = "") -> None:
        at_least("check_samples", self.check_samples, 1)
        positive("tolerance", self.tolerance)


ConfigStore.instance().store(name="export_schema", node=ExportConfig)


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="export")
@user_errors_exit
def main(dcfg: DictConfig) -> None:
    cfg = load_config(dcfg)
    policy = DeployedPolicy(load_policy_state(cfg.run, cfg.tracking_uri)).eval()
    out = run_dir()
    onnx_path = export_onnx(policy, out / "policy.onnx")
    h, c = export_c(policy, out)
    write_conventions(out / "POLICY.md", policy, cfg.airframe.speed_min_rps, cfg.airframe.speed_max_rps)
    obs = torch.randn(cfg.check_samples, OBS_DIM) * 2.0
    with torch.no_grad():
        ref = policy(obs).numpy()
    import onnxruntime as ort

    got = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"]).run(None, {"obs": obs.numpy()})[0]
    diff = float(np.abs(got - ref).max())
    c_got = c_actions(c, h, obs.numpy()[:300])  # 300 rows: the C harness reads text
    c_diff = None if c_got is None else float(np.abs(c_got - ref[:300]).max())
    files = [onnx_path, h, c, out / "POLICY.md"]
    beyond = [(name, d) for name, d in (("ONNX", diff), ("C", c_diff)) if d is not None and not d <= cfg.tolerance]  # NaN too
    if beyond:
        for f in files:  # an export that does not act as the trained policy is not left to be deployed
            f.unlink(missing_ok=True)
        print(f"error: tolerance: the {beyond[0][0]} export differs from torch by {beyond[0][1]:.3g} > {cfg.tolerance:g} "
              f"(max |onnx - torch| = {diff:.3g}, max |c - torch| = {'not checked' if c_diff is None else f'{c_diff:.3g}'}); removed the export",
              file=sys.stderr)
        sys.exit(1)
    write_json(out / "summary.json", {"source": cfg.run, "obs_dim": OBS_DIM, "act_dim": policy.act_dim,
                                      "hidden": [w.shape[1] for w in policy.weights[:-1]], "onnx_max_abs_diff": diff,
                                      "c_max_abs_diff": c_diff, "tolerance": cfg.tolerance, "files": [str(p) for p in files]})
    c_note = "C not checked: no C compiler" if c_diff is None else f"max |c - torch| = {c_diff:.1e}"
    log.info(f"exported a {OBS_DIM}->{policy.act_dim} policy: {onnx_path.name} (max |onnx - torch| = {diff:.1e}), {h.name}, {c.name} "
          f"({c_note}), POLICY.md; within the tolerance {cfg.tolerance:g}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
