"""Calibration of the simulator against the paper (issue 20): planar and franchi on task B with each
Aerial Gym option alone and with the presets, a table of task performance, crossed/missed, crash rate
and mean speed next to the paper's 24.3 and 26.6 (franchi/planar 1.09).

Each setting trains both designs together in one simulation (AirframeEvaluator.evaluate_many), settings
that differ only in airframe constants (k_f) share that simulation, and each simulation runs in its own
process; --jobs of them run at once on the one GPU. Each finished setting writes
<out>/calibration/<setting>.json and is skipped when the script runs again; a setting cut off mid-way
continues from its checkpoint at the last halving boundary (<out>/calibration/<settings>.checkpoint.pt);
the table (calibration.md, calibration.csv) is written from whatever has finished.

Usage (repo root):
  python docs/diagnostics/calibrate.py --out $OUT [--jobs 3] [--only ours,aerial_gym] [--timeout 540] [overrides...]
  e.g. the final candidates under the paper's protocol: --only ours,aerial_gym evaluation=paper
  CPU smoke: --smoke (task=smoke, evaluation=smoke, sim.device=cpu)

Budget: `quick` is ~61 s for one design alone on an H100 and ~37 s per evaluation when 10 train together
(BENCHMARKS.md), so one setting (2 designs) should take ~80-100 s; the 11 settings are 9 simulations
(~13 min serially); with --jobs 3 on one H100 expect ~7-10 min (unmeasured). The 540 s default limit stops what still runs;
calling the script again with the same --out resumes with the settings not yet done.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DESIGNS = ("planar", "franchi")
PAPER = {"planar": 24.3, "franchi": 26.6}  # paper §IV table, task B, no smoothing
AERIAL_GYM = ["sim=aerial_gym", "motor=aerial_gym"]
# each Aerial Gym row of issue 20 alone, then the presets (hexdesign/conf/sim/aerial_gym*.yaml, hexdesign/conf/motor/aerial_gym.yaml)
SETTINGS = {
    "ours": [],
    "discrete_rk4": ["motor.discretization=discrete_rk4"],
    "discrete_euler": ["motor.discretization=discrete_euler"],
    "uniform_thrust_reset": ["motor.reset=uniform_thrust"],
    "rate_100": ["sim.max_body_rate_rad_s=100"],
    "damping_0.01": ["sim.damping.linear_per_s=0.01", "sim.damping.angular_per_s=0.01"],
    "disturbance": ["sim.disturbance.probability=0.02", "sim.disturbance.force_n=[0.75,0.75,0.75]", "sim.disturbance.torque_nm=[0.004,0.004,0.004]"],
    "obs_noise": ["sim.obs_noise.gate_m=0.001", "sim.obs_noise.attitude_rad=0.003044", "sim.obs_noise.vel_mps=0.002",
                  "sim.obs_noise.rate_rad_s=0.001"],
    "k_f_1.286e-5": ["airframe.k_f=1.286e-5"],
    "aerial_gym": AERIAL_GYM,
    "aerial_gym_k_f": AERIAL_GYM + ["airframe.k_f=1.286e-5"],
}
BASE = ["task=task_b", "evaluation=quick", "sim.device=cuda"]
SMOKE = ["task=smoke", "evaluation=smoke", "sim.device=cpu"]


def merged(*lists: list[str]) -> list[str]:
    """Overrides with later ones replacing earlier ones of the same key (Hydra refuses duplicates)."""
    out: dict = {}
    for ov in lists:
        for o in ov:
            out[o.split("=", 1)[0]] = o
    return list(out.values())


def mean_speed(evaluator, airframes, policies, episodes: int, seed: int = 4242) -> list[float]:
    """Mean |v| over the steps of each design's first episodes with its kept policy (nominal airframe)."""
    import torch

    from hexdesign.evaluation.performance import deterministic_policy
    from hexdesign.rl.networks import ActorCritic
    from hexdesign.sim.simulator import OBS_DIM

    model = ActorCritic.from_states(policies).to(evaluator.sim_cfg.device)
    act = deterministic_policy(model, evaluator.ppo.obs_clip)
    sim = evaluator._sim(airframes, episodes, seed, training=False)
    runs, n = len(airframes), sim.num_envs
    flying = torch.ones(n, dtype=torch.bool, device=sim.device)
    total, count = torch.zeros(n, device=sim.device), torch.zeros(n, device=sim.device)
    sim.set_curriculum(1.0)
    with torch.no_grad():
        for _ in range(sim.episode_steps):
            sim.step(act(sim.obs.reshape(runs, -1, OBS_DIM)).reshape(n, -1))
            flying &= ~sim.done
            total += torch.where(flying, torch.linalg.norm(sim.vel, dim=1), 0.0)
            count += flying.float()
    return (total.reshape(runs, -1).sum(1) / count.reshape(runs, -1).sum(1).clamp(min=1)).tolist()


def run_group(names: list[str], extra: list[str], out: Path) -> None:
    """Train and measure planar and franchi under each setting of a group (settings that differ only in
    airframe constants) together in one simulation; writes each setting's rows."""
    import torch
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    from hexdesign.config import register_schemas
    from hexdesign.design.build import build_airframe
    from hexdesign.evaluation.halving import AirframeEvaluator

    register_schemas()
    torch.set_num_threads(1)
    overrides = {n: merged(BASE, SETTINGS[n], extra) for n in names}
    with initialize_config_module("hexdesign.conf", version_base="1.3"):
        cfgs = {(n, d): OmegaConf.to_object(compose("evaluate", overrides=overrides[n] + [f"design={d}"])) for n in names for d in DESIGNS}
    c = cfgs[names[0], DESIGNS[0]]
    for k, o in cfgs.items():  # one simulation: everything but the airframe must agree
        if (o.task, o.motor, o.sim, o.ppo, o.evaluation) != (c.task, c.motor, c.sim, c.ppo, c.evaluation):
            raise ValueError(f"settings {names} differ in more than airframe constants ({k})")
    keys = [(n, d) for n in names for d in DESIGNS]
    airframes = [build_airframe(cfgs[k].design, cfgs[k].airframe, repair_seed=cfgs[k].repair_seed).airframe for k in keys]
    ev = AirframeEvaluator(c.task, c.motor, c.sim, c.ppo, c.evaluation)
    t0 = time.perf_counter()
    # a setting cut off by the time limit continues from its last halving boundary on the next call (even on
    # the next GPU visit, when <out>/calibration comes back: docs/gpu_session.sh calibrate, CALIB_IN)
    results = ev.evaluate_many(airframes, checkpoint=out / "calibration" / f"{'+'.join(names)}.checkpoint.pt")
    wall = time.perf_counter() - t0
    flown = [i for i, r in enumerate(results) if r.policy is not None]
    speeds = dict(zip(flown, mean_speed(ev, [airframes[i] for i in flown], [results[i].policy for i in flown], 1024) if flown else []))
    device = torch.cuda.get_device_name() if c.sim.device.startswith("cuda") else "cpu"
    (out / "calibration").mkdir(parents=True, exist_ok=True)
    for n in names:
        rows = [{"setting": n, "overrides": " ".join(SETTINGS[n]), "all_overrides": " ".join(overrides[n]), "design": d, "task": c.task.name,
                 "evaluation": c.evaluation.name, "task_performance": results[i].task_performance, "gates_crossed": results[i].gates_crossed_mean,
                 "gates_missed": results[i].gates_missed_mean, "crash_rate": results[i].crash_rate, "mean_speed_mps": speeds.get(i, float("nan")),
                 "paper": PAPER[d], "wall_s": wall, "trained_with": ",".join(names), "device": device}
                for i, (m, d) in enumerate(keys) if m == n]
        (out / "calibration" / f"{n}.json").write_text(json.dumps(rows, indent=1))


def groups(names: list[str]) -> list[list[str]]:
    """Settings whose overrides differ only in airframe.* train together (e.g. ours and k_f_1.286e-5)."""
    out: dict = {}
    for n in names:
        out.setdefault(tuple(o for o in SETTINGS[n] if not o.startswith("airframe.")), []).append(n)
    return list(out.values())


def write_table(out: Path) -> Path:
    import pandas as pd

    rows = [r for f in sorted((out / "calibration").glob("*.json")) for r in json.loads(f.read_text())]
    df = pd.DataFrame(rows)
    if df.empty:
        return out / "calibration.md"
    order = {n: i for i, n in enumerate(SETTINGS)}
    df["order"] = df["setting"].map(lambda s: order.get(s, len(order)))
    df = df.sort_values(["order", "design"]).drop(columns="order")
    df.to_csv(out / "calibration.csv", index=False)
    p = df.pivot_table(index="setting", columns="design", values=["task_performance", "gates_crossed", "gates_missed", "mean_speed_mps"], sort=False)
    lines = ["# Calibration against the paper (task B; paper: planar 24.3, franchi 26.6, ratio 1.09)", "",
             f"evaluation {df['evaluation'].iloc[0]}, device {df['device'].iloc[0]}", "",
             "| setting | planar | franchi | franchi/planar | crossed p / f | missed p / f | mean speed p / f (m/s) | overrides |",
             "|---|---:|---:|---:|---|---|---|---|"]
    for s in p.index:
        g = lambda k, d: p.loc[s, (k, d)] if (k, d) in p.columns else float("nan")  # noqa: B023  (used in this iteration)
        tp, tf = g("task_performance", "planar"), g("task_performance", "franchi")
        ov = df[df.setting == s]["overrides"].iloc[0] or "(defaults)"
        lines.append(f"| {s} | {tp:.1f} | {tf:.1f} | {tf / tp if tp else float('nan'):.2f} "
                     f"| {g('gates_crossed', 'planar'):.1f} / {g('gates_crossed', 'franchi'):.1f} "
                     f"| {g('gates_missed', 'planar'):.2f} / {g('gates_missed', 'franchi'):.2f} "
                     f"| {g('mean_speed_mps', 'planar'):.2f} / {g('mean_speed_mps', 'franchi'):.2f} | `{ov}` |")
    (out / "calibration.md").write_text("\n".join(lines) + "\n")
    return out / "calibration.md"


def warm_kernels(overrides: list[str]) -> None:
    """Compile the step kernels once before the settings' processes start (they share warp's kernel cache)."""
    import numpy as np
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    from hexdesign.config import register_schemas
    from hexdesign.design.build import build_airframe
    from hexdesign.sim.simulator import Simulator

    register_schemas()
    with initialize_config_module("hexdesign.conf", version_base="1.3"):
        c = OmegaConf.to_object(compose("evaluate", overrides=overrides + ["design=planar"]))
    sim = Simulator([build_airframe(c.design, c.airframe).airframe], np.zeros(1, dtype=int), c.task, c.motor, c.sim)
    sim.step()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.environ.get("OUT", "/tmp/calibration"))
    ap.add_argument("--jobs", type=int, default=3, help="settings trained at once (one process each)")
    ap.add_argument("--only", default="", help="comma-separated settings (default: all)")
    ap.add_argument("--timeout", type=int, default=540, help="seconds after which running settings are stopped")
    ap.add_argument("--smoke", action="store_true", help="tiny CPU run of the whole pipeline")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)  # child process: run these settings (comma-separated)
    ap.add_argument("overrides", nargs="*", help="extra overrides for every setting, e.g. evaluation=paper")
    a = ap.parse_args()
    out = Path(a.out)
    extra = merged(SMOKE if a.smoke else [], a.overrides)
    if a.one is not None:
        run_group(a.one.split(","), extra, out)
        return 0
    names = [n for n in (a.only.split(",") if a.only else SETTINGS) if n]
    unknown = [n for n in names if n not in SETTINGS]
    if unknown:
        print(f"error: --only: unknown settings {unknown} (known: {', '.join(SETTINGS)})", file=sys.stderr)
        return 2
    todo = [",".join(g) for g in groups([n for n in names if not (out / "calibration" / f"{n}.json").exists()])]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "plugins"), os.environ.get("PYTHONPATH", "")])}
    (out / "calibration").mkdir(parents=True, exist_ok=True)
    deadline = time.monotonic() + a.timeout
    if todo:
        warm_kernels(merged(BASE, extra))
    running: dict = {}
    while todo or running:
        while todo and len(running) < a.jobs:
            n = todo.pop(0)
            log = open(out / "calibration" / f"{n.replace(',', '+')}.log", "w")
            cmd = [sys.executable, __file__, "--out", str(out), "--one", n, *(["--smoke"] if a.smoke else []), *a.overrides]
            running[n] = (subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT), log)
        for n, (proc, log) in list(running.items()):
            if proc.poll() is not None:
                log.close()
                print(f"{n}: {'done' if proc.returncode == 0 else f'failed ({proc.returncode}), see its log in calibration/'}", flush=True)
                del running[n]
        if time.monotonic() > deadline:
            for n, (proc, log) in running.items():
                proc.terminate()
                proc.wait()
                log.close()
                print(f"{n}: stopped at the {a.timeout} s limit (run again to resume)", flush=True)
            running, todo = {}, []
        time.sleep(1.0)
    print("wrote", write_table(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
