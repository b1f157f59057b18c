"""hexdesign-export run=<policy.pt or MLflow run id>: ONNX + C99 policy with normalization folded in."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import hydra
import numpy as np
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

import hexdesign.config  # noqa: F401
from hexdesign.apps.common import CONF_DIR, load_config, run_dir, user_errors_exit, write_json
from hexdesign.design.airframe import AirframeConstants
from hexdesign.sim.simulator import OBS_DIM
from hexdesign.sim2real.export import DeployedPolicy, export_c, export_onnx, load_policy_state, write_conventions


@dataclass
class ExportConfig:
    run: str = MISSING  # a policy.pt file or an MLflow run id with a policy.pt artifact
    tracking_uri: Optional[str] = "sqlite:///outputs/mlflow.db"
    airframe: AirframeConstants = field(default_factory=AirframeConstants)  # speed limits for the conventions page
    check_samples: int = 1000  # random observations on which ONNX is compared with torch


ConfigStore.instance().store(name="export_schema", node=ExportConfig)


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="export")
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
    write_json(out / "summary.json", {"source": cfg.run, "obs_dim": OBS_DIM, "act_dim": policy.act_dim,
                                      "hidden": [w.shape[1] for w in policy.weights[:-1]], "onnx_max_abs_diff": diff,
                                      "files": [str(p) for p in (onnx_path, h, c, out / "POLICY.md")]})
    print(f"exported a {OBS_DIM}->{policy.act_dim} policy: {onnx_path.name} (max |onnx - torch| = {diff:.1e}), {h.name}, {c.name}, POLICY.md")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
