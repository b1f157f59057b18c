import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch

from hexdesign import provenance
from hexdesign.evaluation.halving import policy_state
from hexdesign.rl.networks import ActorCritic
from hexdesign.sim2real.export import DeployedPolicy, export_c, export_onnx

HARNESS = r"""
#include <stdio.h>
#include "policy.h"
int main(void) {
    float obs[15], act[POLICY_ACT_DIM];
    while (1) {
        for (int i = 0; i < 15; ++i) if (scanf("%f", &obs[i]) != 1) return 0;
        policy(obs, act);
        for (int j = 0; j < POLICY_ACT_DIM; ++j) printf("%.9g ", act[j]);
        printf("\n");
    }
}
"""


@pytest.fixture
def trained_like_state(tmp_path):
    """A policy with non-trivial weights and normalizer statistics, saved as hexdesign-evaluate does."""
    m = ActorCritic(1, 15, 6, [64, 64, 64], seed=3)
    with torch.no_grad():
        m.obs_norm.mean.copy_(torch.randn(1, 1, 15))
        m.obs_norm.var.copy_(torch.rand(1, 1, 15) * 3 + 0.1)
        for p in m.actor.parameters():
            p.mul_(1.5)
    state = policy_state(m, 3)
    torch.save(state, tmp_path / "policy.pt")
    return m, state


def reference_actions(model, obs):
    with torch.no_grad():
        z = model.normalized_obs(obs[None], 5.0)
        return model.actor(z)[0].clamp(-1, 1).numpy()


def test_deployed_policy_equals_the_training_policy(trained_like_state):
    model, state = trained_like_state
    obs = torch.randn(500, 15) * 3
    np.testing.assert_allclose(DeployedPolicy(state)(obs).detach().numpy(), reference_actions(model, obs), atol=1e-6)


def test_onnx_reproduces_the_torch_policy(tmp_path, trained_like_state):
    import onnxruntime as ort

    model, state = trained_like_state
    path = export_onnx(DeployedPolicy(state), tmp_path / "p.onnx")
    obs = torch.randn(1000, 15) * 3
    got = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"obs": obs.numpy()})[0]
    np.testing.assert_allclose(got, reference_actions(model, obs), atol=1e-5)


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_c_code_compiled_with_the_system_compiler_reproduces_the_torch_policy(tmp_path, trained_like_state):
    model, state = trained_like_state
    export_c(DeployedPolicy(state), tmp_path)
    (tmp_path / "main.c").write_text(HARNESS)
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Werror", "-o", str(tmp_path / "p"), str(tmp_path / "main.c"),
                    str(tmp_path / "policy.c"), "-lm"], check=True, capture_output=True)
    obs = (torch.randn(300, 15) * 3).numpy()
    out = subprocess.run([str(tmp_path / "p")], input="\n".join(" ".join(f"{v:.9g}" for v in row) for row in obs),
                         capture_output=True, text=True, check=True).stdout
    got = np.array([[float(v) for v in line.split()] for line in out.strip().splitlines()])
    np.testing.assert_allclose(got, reference_actions(model, torch.as_tensor(obs)), atol=1e-5)


def export_to(out, *overrides):
    from hexdesign.checked_config import app_config
    from hexdesign.sim2real.deploy import export_policy

    return export_policy(app_config("export", overrides), out)


def test_export_app_from_a_policy_file(tmp_path, trained_like_state):
    export_to(tmp_path / "out", f"run={tmp_path / 'policy.pt'}")
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["software"] == provenance.software()  # every app's result names its packages
    assert s["act_dim"] == 6 and s["onnx_max_abs_diff"] < 1e-5
    for f in ["policy.onnx", "policy.h", "policy.c", "POLICY.md"]:
        assert (tmp_path / "out" / f).exists()
    assert "rev/s" in (tmp_path / "out" / "POLICY.md").read_text()


def test_export_app_from_an_mlflow_run(tmp_path, trained_like_state):
    from mlflow.tracking import MlflowClient

    uri = f"sqlite:///{tmp_path}/ml.db"
    c = MlflowClient(uri)
    exp = c.create_experiment("x", artifact_location=(tmp_path / "art").as_uri())
    run = c.create_run(exp).info.run_id
    c.log_artifact(run, str(tmp_path / "policy.pt"))
    export_to(tmp_path / "out", f"run={run}", f"tracking_uri={uri}")
    assert (tmp_path / "out" / "policy.c").exists()


def test_export_of_a_missing_source_names_the_field(tmp_path):
    r = subprocess.run([sys.executable, "-m", "hexdesign.apps.export", f"run={tmp_path}/nope.pt", f"hydra.run.dir={tmp_path}/out"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "run:" in r.stderr and "Traceback" not in r.stderr
