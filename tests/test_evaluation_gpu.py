"""One short GPU evaluation gives bitwise the recorded result on every card (an H100 and an H200 alike): its
score and episode statistics, a digest of the kept policy's weights and normalizers (40 epochs learn little, the
weights show it all) and one of every seed's training curves (each epoch's rewards, gates, crashes, learning rate).

The reference lives in tests/data/gpu_score.json with the card that recorded it. Where it is missing (a new
protocol), the test skips and writes what it measured to $OUT/gpu_score.json, to be committed."""

import hashlib
import json
import os
from pathlib import Path

import pytest
import torch

pytestmark = [pytest.mark.gpu, pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")]

REFERENCE = Path(__file__).parent / "data" / "gpu_score.json"
OVERRIDES = ["design=planar", "task=task_b", "evaluation=quick", "evaluation.seeds=2", "evaluation.epochs=[40]",
             "evaluation.keep=[1]", "evaluation.ranking_episodes=64", "evaluation.final_episodes=128", "sim.device=cuda",
             "tracking=none"]


def policy_digest(policy) -> str:
    """sha256 over every tensor of the kept policy's state, in key order, as raw bytes."""
    h = hashlib.sha256()

    def walk(node, key=""):
        if isinstance(node, dict):
            for k in sorted(node):
                walk(node[k], f"{key}/{k}")
        elif isinstance(node, torch.Tensor):
            h.update(key.encode())
            h.update(node.detach().cpu().contiguous().numpy().tobytes())
        else:
            h.update(f"{key}={node!r}".encode())

    walk(policy)
    return h.hexdigest()


def curves_digest(curves: dict) -> str:
    """sha256 over every seed's per-epoch curve values, floats as their exact hex form."""
    text = json.dumps({str(k): [{f: float(v).hex() if isinstance(v, float) else v for f, v in row.items()} for row in rows]
                       for k, rows in sorted(curves.items(), key=lambda kv: str(kv[0]))}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def test_gpu_evaluation_gives_the_recorded_score_bitwise(tmp_path):
    from hexdesign.checked_config import app_config
    from hexdesign.evaluation.single import evaluate_airframe

    result = evaluate_airframe(app_config("evaluate", OVERRIDES), tmp_path / "run").result
    measured = {"overrides": OVERRIDES, "score_hex": float(result.task_performance).hex(), "score": float(result.task_performance),
                "episodes_hex": [float(v).hex() for v in (result.gates_crossed_mean, result.gates_missed_mean, result.crash_rate)],
                "policy_sha256": policy_digest(result.policy), "curves_sha256": curves_digest(result.curves),
                "card": torch.cuda.get_device_name()}
    if os.environ.get("OUT"):
        Path(os.environ["OUT"], "gpu_score.json").write_text(json.dumps(measured, indent=1))
    if not REFERENCE.exists():
        pytest.skip(f"no recorded GPU score yet: measured {measured}")
    recorded = json.loads(REFERENCE.read_text())
    assert recorded["overrides"] == OVERRIDES, "the protocol changed: record the score anew"
    keys = ("score_hex", "episodes_hex", "policy_sha256", "curves_sha256")
    assert {k: measured[k] for k in keys} == {k: recorded[k] for k in keys}, f"{measured} differs from {recorded}"
