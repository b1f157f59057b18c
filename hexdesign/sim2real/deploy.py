"""`hexdesign-export`'s core: a trained policy as ONNX and C99, each checked against torch before it is kept."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from hexdesign.errors import RunFailedError
from hexdesign.files import write_summary
from hexdesign.sim.simulator import OBS_DIM
from hexdesign.sim2real.config import ExportConfig
from hexdesign.sim2real.export import DeployedPolicy, c_actions, export_c, export_onnx, load_policy_state, write_conventions


@dataclass
class Export:
    act_dim: int
    onnx_max_abs_diff: float
    c_max_abs_diff: float | None  # None: no C compiler to check it with
    files: list[Path]

    def line(self, tolerance: float) -> str:
        c_note = "C not checked: no C compiler" if self.c_max_abs_diff is None else f"max |c - torch| = {self.c_max_abs_diff:.1e}"
        onnx, h, c = self.files[0], self.files[1], self.files[2]
        return (f"exported a {OBS_DIM}->{self.act_dim} policy: {onnx.name} (max |onnx - torch| = {self.onnx_max_abs_diff:.1e}), {h.name}, "
                f"{c.name} ({c_note}), POLICY.md; within the tolerance {tolerance:g}")


def export_policy(cfg: ExportConfig, out: Path) -> Export:
    """Write policy.onnx, policy.h/.c, POLICY.md and summary.json into out; an export that does not act as the
    trained policy (beyond cfg.tolerance, or NaN) is removed and raises RunFailedError."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state = load_policy_state(cfg.run, cfg.tracking_uri)
    policy = DeployedPolicy(state).eval()
    files = [out / "policy.onnx", out / "policy.h", out / "policy.c", out / "POLICY.md"]
    try:
        return _export_checked(cfg, out, state, policy, files)
    except BaseException:  # beyond the tolerance, a write refused (a full disk), Ctrl-C: an export not checked whole
        for f in files:  # is not left to be deployed, nor half of it beside an earlier export's other files
            f.unlink(missing_ok=True)
        raise


def _export_checked(cfg: ExportConfig, out: Path, state: dict, policy: DeployedPolicy, files: list[Path]) -> Export:
    onnx_path = export_onnx(policy, out / "policy.onnx")
    h, c = export_c(policy, out)
    write_conventions(out / "POLICY.md", policy, cfg.airframe.speed_min_rps, cfg.airframe.speed_max_rps, state.get("trained_on"))
    obs = torch.randn(cfg.check_samples, OBS_DIM) * 2.0
    with torch.no_grad():
        ref = policy(obs).numpy()
    import onnxruntime as ort

    got = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"]).run(None, {"obs": obs.numpy()})[0]
    diff = float(np.abs(got - ref).max())
    c_got = c_actions(c, h, obs.numpy()[:300])  # 300 rows: the C harness reads text
    c_diff = None if c_got is None else float(np.abs(c_got - ref[:300]).max())
    beyond = [(name, d) for name, d in (("ONNX", diff), ("C", c_diff)) if d is not None and not d <= cfg.tolerance]  # NaN too
    if beyond:  # an export that does not act as the trained policy: removed by export_policy
        raise RunFailedError(f"tolerance: the {beyond[0][0]} export differs from torch by {beyond[0][1]:.3g} > {cfg.tolerance:g} "
                             f"(max |onnx - torch| = {diff:.3g}, max |c - torch| = {'not checked' if c_diff is None else f'{c_diff:.3g}'}); "
                             "removed the export")
    write_summary(out, {"source": cfg.run, "obs_dim": OBS_DIM, "act_dim": policy.act_dim,
                                      "hidden": [w.shape[1] for w in policy.weights[:-1]], "onnx_max_abs_diff": diff,
                                      "c_max_abs_diff": c_diff, "tolerance": cfg.tolerance, "files": [str(p) for p in files]})
    return Export(policy.act_dim, diff, c_diff, files + [out / "summary.json"])
