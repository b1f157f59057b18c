"""hexdesign-bench: print a throughput table and write summary.json (target=sim, repair, train, policy, samplers,
batch) or kill workers of a study and check its storage (target=chaos)."""

from __future__ import annotations

from omegaconf import DictConfig

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.threads import apply_cpu_threads


@hexdesign_app("bench")
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.bench.run import run_bench
    cfg = load_config(dcfg)
    apply_cpu_threads(cfg.sim.cpu_threads)
    summary = run_bench(cfg, run_dir())
    print(f"wrote {run_dir() / 'summary.json'}")
    if summary.get("ok") is False:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
