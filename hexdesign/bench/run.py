"""`hexdesign-bench`'s core: one throughput table per target (sim, repair, train, policy, samplers, batch),
each against a reference measured in the same run, the chaos test of a study's storage (target=chaos), or the
design search's gain from feasible-only proposals and multi-fidelity on the analytic objective (target=gain)."""

from __future__ import annotations

import logging
import platform
from pathlib import Path

import torch
from tqdm import tqdm

from hexdesign.design.build import build_airframe
from hexdesign.errors import ConfigError
from hexdesign.files import write_summary
from hexdesign.options import load_option
from hexdesign.registry import Registry

# target -> runner(cfg: BenchConfig, out: the run directory) -> the summary (prints its table on the way)
BENCH_TARGETS: Registry = Registry("bench target")

log = logging.getLogger(__name__)


def _device_name(device: str) -> str:
    if device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(device))
    return f"{platform.processor() or platform.machine()} ({torch.get_num_threads()} threads)"


@BENCH_TARGETS.register("sim")
def run_sim(cfg, out: Path) -> dict:
    from hexdesign.bench.sim import bench_sim

    airframes = [build_airframe(load_option("design", n), cfg.airframe).airframe for n in cfg.designs]
    other = "generic kernel" if cfg.sim.specialize_kernel else "specialised"
    log.info(f"{'n':>9} {'warp steps/s':>14} {'torch eager':>14} {'ratio':>7} {'GB/s':>8} {other:>15}")

    def show(r):
        eager = f"{r['torch_eager_steps_per_s']:.3e}" if r["torch_eager_steps_per_s"] else "-"
        ratio = f"{r['speedup_vs_eager']:.1f}" if r["speedup_vs_eager"] else "-"
        log.info(f"{r['n']:>9} {r['steps_per_s']:>14.3e} {eager:>14} {ratio:>7} {r['effective_GB_per_s']:>8.1f} "
                 f"{r['other_kernel_steps_per_s']:>15.3e}")

    rows = bench_sim(airframes, cfg.sizes, cfg.steps, cfg.device, cfg.task, cfg.motor, cfg.sim, cfg.eager_max_n, cfg.seed, show)
    return {"target": "sim", "device_name": _device_name(cfg.device), "designs": list(cfg.designs), "results": rows}


@BENCH_TARGETS.register("repair")
def run_repair(cfg, out: Path) -> dict:
    from hexdesign.bench.repair import bench_repair

    torch.set_num_threads(1)
    enc = load_option("design", "hex15")
    with tqdm(total=cfg.repair_designs, desc="repair", unit="design") as bar:
        res = bench_repair(enc, cfg.airframe, cfg.repair_designs, cfg.seed, progress=bar.update)
    log.info(f"repair of {res['n_designs']} random hex15 designs: median {res['median_s']:.3f} s, p95 {res['p95_s']:.3f} s, "
          f"repaired {100 * res['fraction_repaired']:.0f} %, median = {res['median_over_mass_properties']:.0f}x one mass-properties call")
    return {"target": "repair", "device_name": _device_name("cpu"), **res}


@BENCH_TARGETS.register("train")
def run_train(cfg, out: Path) -> dict:
    from hexdesign.bench.train import bench_train

    af = build_airframe(load_option("design", cfg.designs[0]), cfg.airframe).airframe
    cfg.sim.device = cfg.device
    log.info(f"{'runs':>5} {'env-steps/s':>12} {'rollout s/epoch':>16} {'update s/epoch':>15} {'no graphs':>12} {'ratio':>6}")

    def show(r):
        ref = f"{r['no_graphs_env_steps_per_s']:>12.3e} {r['speedup_vs_no_graphs']:>6.2f}" if r["speedup_vs_no_graphs"] else f"{'-':>12} {'-':>6}"
        log.info(f"{r['runs']:>5} {r['env_steps_per_s']:>12.3e} {r['rollout_s_per_epoch']:>16.4f} {r['update_s_per_epoch']:>15.4f} {ref}")

    rows = bench_train(af, cfg.train_runs, cfg.train_epochs, cfg.task, cfg.motor, cfg.sim, cfg.ppo, show, reference=cfg.train_reference)
    return {"target": "train", "device_name": _device_name(cfg.device), "design": cfg.designs[0], "results": rows}


@BENCH_TARGETS.register("policy")
def run_policy(cfg, out: Path) -> dict:
    from hexdesign.bench.policy import bench_policy

    res = bench_policy(tuple(cfg.ppo.hidden))
    log.info(f"policy {res['hidden']} per call on one core: C {res.get('c_us_per_call', float('nan')):.2f} us, "
          f"torch {res['torch_us_per_call']:.1f} us, ONNX Runtime {res['onnxruntime_us_per_call']:.1f} us")
    return {"target": "policy", "device_name": _device_name("cpu"), **res}


@BENCH_TARGETS.register("samplers")
def run_samplers(cfg, out: Path) -> dict:
    from hexdesign.bench.samplers import bench_samplers

    rows = bench_samplers()
    log.info(f"{'trials':>7} {'sampler':>8} {'s/suggestion':>13}")
    for r in rows:
        log.info(f"{r['trials']:>7} {r['sampler']:>8} {r['s_per_suggestion']:>13.4f}")
    return {"target": "samplers", "device_name": _device_name("cpu"), "dim": 15, "results": rows}


@BENCH_TARGETS.register("batch")
def run_batch(cfg, out: Path) -> dict:
    from hexdesign.bench.batch import bench_batch
    from hexdesign.evaluation.halving import AirframeEvaluator

    cfg.sim.device = cfg.device
    names = (list(cfg.designs) * cfg.batch_q)[: cfg.batch_q]
    afs = [build_airframe(load_option("design", n), cfg.airframe).airframe for n in names]
    res = bench_batch(afs, AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation))
    log.info(f"q = {res['q']} designs: together {res['together_s']:.1f} s, one after another {res['sequential_s']:.1f} s "
          f"({res['speedup']:.2f}x; {res['evaluations_per_hour_together']:.0f} vs {res['evaluations_per_hour_sequential']:.0f} evaluations/h)")
    return {"target": "batch", "device_name": _device_name(cfg.device), "designs": names, **res}


@BENCH_TARGETS.register("chaos")
def run_chaos(cfg, out: Path) -> dict:
    from contextlib import nullcontext

    from hexdesign.bench.chaos import SIGNALS, VARIANTS, Chaos
    from hexdesign.bench.postgres import ThrowawayPostgres

    for name, low in (("chaos_workers", 1), ("chaos_evaluations", 12), ("chaos_kills", 0), ("chaos_heartbeat_s", 1)):
        if getattr(cfg, name) < low:
            raise ConfigError(name, f"must be >= {low}, got {getattr(cfg, name)}")
    if cfg.chaos_signal not in SIGNALS:
        raise ConfigError("chaos_signal", f"must be one of {', '.join(SIGNALS)}, got '{cfg.chaos_signal}'")
    if cfg.chaos_variant not in VARIANTS:
        raise ConfigError("chaos_variant", f"must be one of {', '.join(VARIANTS)}, got '{cfg.chaos_variant}'")
    if not cfg.chaos_delay_s >= 0:
        raise ConfigError("chaos_delay_s", f"must be >= 0, got {cfg.chaos_delay_s}")
    out = out / "chaos"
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
                      cfg.chaos_heartbeat_s, log=log.info, how=cfg.chaos_signal, variant=cfg.chaos_variant)
        res = chaos.run()
    log.info(f"{'storage':>12} {'workers':>8} {'evaluations':>12} {'kills':>6} {'lost':>5} {'repeated':>9} {'orphaned':>9} "
             f"{'overshoot':>10} {'wall s':>7}")
    log.info(f"{backend.split(' (')[0][:12]:>12} {res['workers']:>8} {res['evaluations']:>12} {res['kills']:>6} {res['lost']:>5} "
          f"{res['repeated']:>9} {res['orphaned']:>9} {res['overshoot']:>10} {res['wall_s']:>7.0f}")
    res = {"target": "chaos", "device_name": _device_name("cpu"), "storage": backend, **res}
    res["ok"] = all(res[k] == 0 for k in ("lost", "repeated", "orphaned", "overshoot", "unexpected_exits", "rejections_repeated",
                                          "rejections_lost")) and not res["bad_interrupts"] \
        and res["kills"] >= cfg.chaos_kills
    log.info("chaos: " + ("all 0: nothing lost, repeated, orphaned or overshot" if res["ok"] else "FAILED (see summary.json)"))
    return res


@BENCH_TARGETS.register("gain")
def run_gain(cfg, out: Path) -> dict:
    from hexdesign.bench.gain import bench_gain

    res = bench_gain(cfg.gain_repeats, cfg.gain_budget_epochs, cfg.gain_dim, out=out / "gain.png", log=log.info,
                     sampler=cfg.gain_sampler, configs=list(cfg.gain_configs))
    log.info(f"{'config':>15} {'final true':>16} {'trials':>7} {'pruned':>7} {'rejected':>9} {'epochs to baseline final':>25} {'gain':>6}")
    for r in res["rows"]:
        to = f"{r['epochs_to_baseline_final']:.0f}" if r["epochs_to_baseline_final"] else "not reached"
        gain = f"{r['gain_vs_baseline']:.2f}" if r["gain_vs_baseline"] else "-"
        log.info(f"{r['config']:>15} {r['final_true_mean']:>9.3f} ± {r['final_true_sd']:.3f} {r['trials_mean']:>7.1f} {r['pruned_mean']:>7.1f} "
                 f"{r['rejected_mean']:>9.1f} {to:>25} {gain:>6}")
    return {"target": "gain", "device_name": _device_name("cpu"), **res}


def run_bench(cfg, out: Path) -> dict:
    """Run cfg.target (a BenchConfig) and write its summary.json into out; the summary's `ok` is False when the
    target found a fault (chaos: something lost, repeated, orphaned or overshot)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = BENCH_TARGETS.get(cfg.target, "target")(cfg, out)
    write_summary(out, summary)
    return summary
