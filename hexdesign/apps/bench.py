"""hexdesign-bench: print a throughput table and write summary.json (target=sim, repair, train, policy, samplers,
batch) or kill workers of a study and check its storage (target=chaos)."""

from __future__ import annotations

import logging
import platform

import hydra
import torch
from hydra import compose
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

import hexdesign.config  # noqa: F401
from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit, write_json
from hexdesign.design.build import build_airframe
from hexdesign.errors import ConfigError
from hexdesign.threads import apply_cpu_threads

log = logging.getLogger(__name__)


def _device_name(device: str) -> str:
    if device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(device))
    return f"{platform.processor() or platform.machine()} ({torch.get_num_threads()} threads)"


def load_design(name: str, overrides=()):
    return OmegaConf.to_object(compose(config_name="inspect", overrides=[f"design={name}", *overrides])).design


def run_sim(cfg) -> dict:
    from hexdesign.bench.sim import bench_sim

    airframes = [build_airframe(load_design(n), cfg.airframe).airframe for n in cfg.designs]
    log.info(f"{'n':>9} {'warp steps/s':>14} {'torch eager':>14} {'ratio':>7} {'GB/s':>8}")

    def show(r):
        eager = f"{r['torch_eager_steps_per_s']:.3e}" if r["torch_eager_steps_per_s"] else "-"
        ratio = f"{r['speedup_vs_eager']:.1f}" if r["speedup_vs_eager"] else "-"
        log.info(f"{r['n']:>9} {r['steps_per_s']:>14.3e} {eager:>14} {ratio:>7} {r['effective_GB_per_s']:>8.1f}")

    rows = bench_sim(airframes, cfg.sizes, cfg.steps, cfg.device, cfg.task, cfg.motor, cfg.sim, cfg.eager_max_n, cfg.seed, show)
    return {"target": "sim", "device_name": _device_name(cfg.device), "designs": list(cfg.designs), "results": rows}


def run_repair(cfg) -> dict:
    from hexdesign.bench.repair import bench_repair

    torch.set_num_threads(1)
    enc = load_design("hex15")
    with tqdm(total=cfg.repair_designs, desc="repair", unit="design") as bar:
        res = bench_repair(enc, cfg.airframe, cfg.repair_designs, cfg.seed, progress=bar.update)
    log.info(f"repair of {res['n_designs']} random hex15 designs: median {res['median_s']:.3f} s, p95 {res['p95_s']:.3f} s, "
          f"repaired {100 * res['fraction_repaired']:.0f} %, median = {res['median_over_mass_properties']:.0f}x one mass-properties call")
    return {"target": "repair", "device_name": _device_name("cpu"), **res}


def run_train(cfg) -> dict:
    from hexdesign.bench.train import bench_train

    af = build_airframe(load_design(cfg.designs[0]), cfg.airframe).airframe
    cfg.sim.device = cfg.device
    log.info(f"{'runs':>5} {'env-steps/s':>12} {'rollout s/epoch':>16} {'update s/epoch':>15} {'no graphs':>12} {'ratio':>6}")

    def show(r):
        ref = f"{r['no_graphs_env_steps_per_s']:>12.3e} {r['speedup_vs_no_graphs']:>6.2f}" if r["speedup_vs_no_graphs"] else f"{'-':>12} {'-':>6}"
        log.info(f"{r['runs']:>5} {r['env_steps_per_s']:>12.3e} {r['rollout_s_per_epoch']:>16.4f} {r['update_s_per_epoch']:>15.4f} {ref}")

    rows = bench_train(af, cfg.train_runs, cfg.train_epochs, cfg.task, cfg.motor, cfg.sim, cfg.ppo, show)
    return {"target": "train", "device_name": _device_name(cfg.device), "design": cfg.designs[0], "results": rows}


def run_policy(cfg) -> dict:
    from hexdesign.bench.policy import bench_policy

    res = bench_policy(tuple(cfg.ppo.hidden))
    log.info(f"policy {res['hidden']} per call on one core: C {res.get('c_us_per_call', float('nan')):.2f} us, "
          f"torch {res['torch_us_per_call']:.1f} us, ONNX Runtime {res['onnxruntime_us_per_call']:.1f} us")
    return {"target": "policy", "device_name": _device_name("cpu"), **res}


def run_samplers(cfg) -> dict:
    from hexdesign.bench.samplers import bench_samplers

    rows = bench_samplers()
    log.info(f"{'trials':>7} {'sampler':>8} {'s/suggestion':>13}")
    for r in rows:
        log.info(f"{r['trials']:>7} {r['sampler']:>8} {r['s_per_suggestion']:>13.4f}")
    return {"target": "samplers", "device_name": _device_name("cpu"), "dim": 15, "results": rows}


def run_batch(cfg) -> dict:
    from hexdesign.bench.batch import bench_batch
    from hexdesign.evaluation.halving import AirframeEvaluator

    cfg.sim.device = cfg.device
    names = (list(cfg.designs) * cfg.batch_q)[: cfg.batch_q]
    afs = [build_airframe(load_design(n), cfg.airframe).airframe for n in names]
    res = bench_batch(afs, AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation))
    log.info(f"q = {res['q']} designs: together {res['together_s']:.1f} s, one after another {res['sequential_s']:.1f} s "
          f"({res['speedup']:.2f}x; {res['evaluations_per_hour_together']:.0f} vs {res['evaluations_per_hour_sequential']:.0f} evaluations/h)")
    return {"target": "batch", "device_name": _device_name(cfg.device), "designs": names, **res}


def run_chaos(cfg) -> dict:
    from contextlib import nullcontext

    from hexdesign.bench.chaos import Chaos
    from hexdesign.bench.postgres import ThrowawayPostgres

    for name, low in (("chaos_workers", 1), ("chaos_evaluations", 12), ("chaos_kills", 0), ("chaos_heartbeat_s", 1)):
        if getattr(cfg, name) < low:
            raise ConfigError(name, f"must be >= {low}, got {getattr(cfg, name)}")
    if not cfg.chaos_delay_s >= 0:
        raise ConfigError("chaos_delay_s", f"must be >= 0, got {cfg.chaos_delay_s}")
    out = run_dir() / "chaos"
    server = ThrowawayPostgres() if cfg.chaos_storage == "postgresql" else nullcontext()
    with server as pg:
        if pg is not None:
            storage, backend = pg.url, pg.version()
        elif cfg.chaos_storage == "sqlite":
            storage, backend = f"sqlite:///{out}/study.db", "SQLite (file)"
        elif "://" in cfg.chaos_storage:
            storage, backend = cfg.chaos_storage, cfg.chaos_storage.split("://")[0]
        else:
            raise ConfigError("chaos_storage", f"must be sqlite, postgresql or a database URL, got '{cfg.chaos_storage}'")
        chaos = Chaos(storage, out, cfg.chaos_workers, cfg.chaos_evaluations, cfg.chaos_kills, cfg.seed, cfg.chaos_delay_s,
                      cfg.chaos_heartbeat_s, log=log.info)
        res = chaos.run()
    log.info(f"{'storage':>12} {'workers':>8} {'evaluations':>12} {'kills':>6} {'lost':>5} {'repeated':>9} {'orphaned':>9} "
             f"{'overshoot':>10} {'wall s':>7}")
    log.info(f"{backend.split(' (')[0][:12]:>12} {res['workers']:>8} {res['evaluations']:>12} {res['kills']:>6} {res['lost']:>5} "
          f"{res['repeated']:>9} {res['orphaned']:>9} {res['overshoot']:>10} {res['wall_s']:>7.0f}")
    res = {"target": "chaos", "device_name": _device_name("cpu"), "storage": backend, **res}
    res["ok"] = all(res[k] == 0 for k in ("lost", "repeated", "orphaned", "overshoot", "unexpected_exits")) and res["kills"] >= cfg.chaos_kills
    log.info("chaos: " + ("all 0: nothing lost, repeated, orphaned or overshot" if res["ok"] else "FAILED (see summary.json)"))
    return res


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="bench")
@user_errors_exit
def main(dcfg: DictConfig) -> None:
    cfg = load_config(dcfg)
    apply_cpu_threads(cfg.sim.cpu_threads)
    runners = {"sim": run_sim, "repair": run_repair, "train": run_train, "policy": run_policy, "samplers": run_samplers, "batch": run_batch,
               "chaos": run_chaos}
    if cfg.target not in runners:
        raise ConfigError("target", f"must be one of {sorted(runners)}, got '{cfg.target}'")
    summary = runners[cfg.target](cfg)
    path = write_json(run_dir() / "summary.json", summary)
    print(f"wrote {path}")
    if summary.get("ok") is False:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
