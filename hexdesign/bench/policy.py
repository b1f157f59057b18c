"""Time per call of the exported C policy on one CPU core, next to torch and ONNX Runtime (batch 1)."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import torch

from hexdesign.evaluation.halving import policy_state
from hexdesign.rl.networks import ActorCritic
from hexdesign.sim2real.export import DeployedPolicy, export_c, export_onnx

TIMER = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "policy.h"
int main(void) {
    float obs[15], act[POLICY_ACT_DIM], sink = 0.0f;
    const long n = %d;
    struct timespec a, b;
    for (int i = 0; i < 15; ++i) obs[i] = 0.1f * (float)i;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long k = 0; k < n; ++k) { obs[k %% 15] += 1e-6f; policy(obs, act); sink += act[0]; }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%%.9f %%f\n", ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / n, sink);
    return 0;
}
"""


def bench_policy(hidden=(64, 64, 64), calls: int = 200_000) -> dict:
    policy = DeployedPolicy(policy_state(ActorCritic(1, 15, 6, list(hidden), seed=0), 0)).eval()
    out = {"hidden": list(hidden)}
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        if shutil.which("cc"):
            export_c(policy, d)
            (d / "t.c").write_text(TIMER % calls)
            subprocess.run(["cc", "-std=c99", "-O2", "-o", str(d / "t"), str(d / "t.c"), str(d / "policy.c"), "-lm"], check=True)
            out["c_us_per_call"] = 1e6 * float(subprocess.run([str(d / "t")], capture_output=True, text=True, check=True).stdout.split()[0])
        torch.set_num_threads(1)
        obs = torch.zeros(1, 15)
        with torch.no_grad():
            for _ in range(200):
                policy(obs)
            t0 = time.perf_counter()
            for _ in range(5000):
                policy(obs)
            out["torch_us_per_call"] = 1e6 * (time.perf_counter() - t0) / 5000
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        sess = ort.InferenceSession(str(export_onnx(policy, d / "p.onnx")), opts, providers=["CPUExecutionProvider"])
        x = obs.numpy()
        for _ in range(200):
            sess.run(None, {"obs": x})
        t0 = time.perf_counter()
        for _ in range(5000):
            sess.run(None, {"obs": x})
        out["onnxruntime_us_per_call"] = 1e6 * (time.perf_counter() - t0) / 5000
    if "c_us_per_call" in out:
        out["c_speedup_vs_torch"] = out["torch_us_per_call"] / out["c_us_per_call"]
    return out
