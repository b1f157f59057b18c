"""What MLflow tracking adds to an evaluation's wall time (issue 19 item 2; BENCHMARKS.md, "Tracking overhead").

One evaluation is trained once; the very same result is then tracked as `hexdesign-evaluate` tracks it
(`hexdesign.tracking.runs.log_single_evaluation`: parameters, metrics with every seed's curves, tags,
config.yaml, policy.pt, summary.json, training_curves.png) into a local SQLite store, first into a new
store (MLflow creates its tables) and then into an existing one, as a study's trials and repeated
evaluations are. The MLflow import is timed in a fresh interpreter. A paper-sized set of curves (8 seeds,
800 + 800 + 3,200 epochs, a point every 10) is timed the same way. With --end-to-end the app itself runs
with tracking=none and tracking=mlflow alternately and its process wall times are compared.

    PYTHONPATH=$PWD:$PWD/plugins OMP_NUM_THREADS=1 python docs/diagnostics/tracking_overhead.py --out /tmp/overhead
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

PROTOCOL = ["evaluation=smoke", "evaluation.epochs=[100,100]"]  # about a minute on 2 cores


def compose(overrides):
    from hydra import compose as hcompose
    from hydra import initialize_config_module
    from omegaconf import OmegaConf

    import hexdesign.options  # noqa: F401  (registers every schema)

    with initialize_config_module(config_module="hexdesign.conf", version_base="1.3"):
        dcfg = hcompose("evaluate", overrides=list(overrides))
    return OmegaConf.to_object(dcfg), OmegaConf.to_yaml(dcfg, resolve=True)


def app_files(result, cfg, folder: Path) -> dict:
    """The files hexdesign-evaluate writes and tracks."""
    import itertools

    import torch

    from hexdesign.files import write_json
    from hexdesign.viz.training import curves_frame, plot_training_curves

    write_json(folder / "summary.json", result.summary())
    torch.save(result.policy, folder / "policy.pt")
    kept = next(s["seed"] for s in result.seeds if s["kept"])
    plot_training_curves(result.curves, list(itertools.accumulate(cfg.evaluation.epochs)), kept, folder / "training_curves.png")
    curves_frame(result.curves).to_csv(folder / "training_curves.csv", index=False)
    return {"summary": folder / "summary.json", "policy": folder / "policy.pt", "curves": folder / "training_curves.png",
            "curves_csv": folder / "training_curves.csv"}


def paper_sized(result):
    """The same result with the curves of a paper-protocol evaluation: 8 -> 6 -> 4 -> 1 runs, a point every 10 epochs."""
    from dataclasses import replace

    curves, ends = {}, [800, 1600, 4800]
    alive = {0: 8, 1: 6, 2: 4}
    for seed in range(8):
        pts = []
        for stage, end in enumerate(ends):
            if seed >= alive[stage]:
                break
            start = 0 if stage == 0 else ends[stage - 1]
            pts += [{"epoch": e, "stage": stage, "lr": 3e-4, "reward": 0.01 * e, "crossed": 1.0, "missed": 0.1, "crashes": 0.0,
                     "gate_distance": 1.0} for e in range(start + 10, end + 1, 10)]
        curves[str(seed)] = pts
    seeds = [{"seed": s, "epochs": 4800 if s == 0 else 800, "task_performance": [1.0], "kept": s == 0} for s in range(8)]
    return replace(result, curves=curves, seeds=seeds)


def time_tracking(tcfg, cfg, built, result, files, config_yaml, n: int) -> list[float]:
    from hexdesign.tracking.runs import log_single_evaluation, training_context

    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        log_single_evaluation(tcfg, f"evaluate-{cfg.design.name}", cfg.design, built, result, context=training_context(cfg),
                              artifacts=files, config_yaml=config_yaml)
        out.append(time.perf_counter() - t0)
    return out


def import_seconds() -> float:
    code = ("import time; t = time.perf_counter(); import hexdesign.tracking.mlflow_tracker; "
            "print(time.perf_counter() - t)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return float(r.stdout.strip().splitlines()[-1])


def end_to_end(out: Path, overrides, rounds: int) -> dict:
    walls = {"none": [], "mlflow": []}
    for i in range(rounds):
        for mode in ("none", "mlflow"):
            cmd = [sys.executable, "-m", "hexdesign.apps.evaluate", *overrides, f"tracking={mode}", f"hydra.run.dir={out}/e2e_{mode}_{i}",
                   f"tracking.tracking_uri=sqlite:///{out}/e2e.db", f"tracking.artifact_root={out}/e2e_art"]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
            walls[mode].append(time.perf_counter() - t0)
    return walls


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--repeats", type=int, default=3, help="trackings of the result into the existing store")
    ap.add_argument("--end-to-end", type=int, default=0, metavar="ROUNDS", help="also run the app ROUNDS times with each tracking")
    ap.add_argument("overrides", nargs="*", default=PROTOCOL)
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    from hexdesign.design.build import build_airframe
    from hexdesign.evaluation.halving import AirframeEvaluator
    from hexdesign.threads import apply_cpu_threads
    from hexdesign.tracking.config import TrackingConfig

    cfg, config_yaml = compose(a.overrides)
    apply_cpu_threads(cfg.sim.cpu_threads)
    built = build_airframe(cfg.design, cfg.airframe, repair_seed=cfg.repair_seed)
    t0 = time.perf_counter()
    result = AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation).evaluate(built.airframe)
    evaluation_s = time.perf_counter() - t0
    store = a.out / "mlflow.db"
    store.unlink(missing_ok=True)
    tcfg = TrackingConfig(tracking_uri=f"sqlite:///{store}", artifact_root=str(a.out / "mlartifacts"), experiment="overhead")
    with tempfile.TemporaryDirectory() as d:
        files = app_files(result, cfg, Path(d))
        first = time_tracking(tcfg, cfg, built, result, files, config_yaml, 1)[0]
        warm = time_tracking(tcfg, cfg, built, result, files, config_yaml, a.repeats)
        paper = time_tracking(tcfg, cfg, built, paper_sized(result), files, config_yaml, a.repeats)
    points = sum(len(v) for v in result.curves.values())
    row = {"protocol": " ".join(a.overrides), "evaluation_s": evaluation_s, "curve_points": points,
           "tracking_new_store_s": first, "tracking_existing_store_s": statistics.median(warm), "tracking_existing_all_s": warm,
           "paper_sized_tracking_s": statistics.median(paper), "mlflow_import_s": import_seconds()}
    row["overhead_existing_store_pct"] = 100 * row["tracking_existing_store_s"] / evaluation_s
    row["overhead_new_store_with_import_pct"] = 100 * (first + row["mlflow_import_s"]) / evaluation_s
    if a.end_to_end:
        walls = end_to_end(a.out, a.overrides, a.end_to_end)
        row["end_to_end_s"] = walls
        row["end_to_end_pct"] = 100 * (statistics.median(walls["mlflow"]) / statistics.median(walls["none"]) - 1)
    (a.out / "tracking_overhead.json").write_text(json.dumps(row, indent=2))
    print(json.dumps(row, indent=2))


if __name__ == "__main__":
    main()
