"""The smoke evaluation's training time alone and beside busy neighbour processes, per thread setting.

    python docs/diagnostics/threads_under_load.py --threads 0 --neighbours 0 1 2 --epochs 10
    python docs/diagnostics/threads_under_load.py --threads 2 --neighbours 0 1 2 --epochs 10 --env GOMP_SPINCOUNT=300000

Each row runs `hexdesign-evaluate design=planar evaluation=smoke` (shortened to --epochs per stage)
in a fresh process with `sim.cpu_threads=<t>` while <n> processes spin (`while True: pass`), and
reads the evaluation's own wall time from summary.json (training and measurement, without the start
of Python and warp). `--env KEY=VALUE` adds variables to the evaluation's environment: the second
command is torch's default before hexdesign chose (as many threads as cores, libgomp's default 3 ms
spin at barriers, which GOMP_SPINCOUNT=300000 restores). Prints a Markdown table for BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def one_run(threads: int, neighbours: int, epochs: int, env_extra: dict) -> tuple[float, float]:
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    env.update(env_extra)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "plugins"), env.get("PYTHONPATH", "")])
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(neighbours)]
    try:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "hexdesign.apps.evaluate", "design=planar", "evaluation=smoke",
                                f"evaluation.epochs=[{epochs},{epochs}]", "baseline_episodes=64", f"sim.cpu_threads={threads}",
                                f"hydra.run.dir={d}"], env=env, capture_output=True, text=True, timeout=1800)
            total = time.perf_counter() - t0
            if r.returncode != 0:
                raise RuntimeError(r.stderr[-2000:])
            return json.loads((Path(d) / "summary.json").read_text())["wall_time_s"], total
    finally:
        for p in spinners:
            p.kill()
            p.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, nargs="+", default=[0, 2], help="sim.cpu_threads values (0 = auto)")
    ap.add_argument("--neighbours", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--epochs", type=int, default=20, help="epochs per halving stage (the smoke protocol has 300)")
    ap.add_argument("--env", nargs="*", default=[], help="KEY=VALUE added to the evaluation's environment")
    a = ap.parse_args()
    env_extra = dict(kv.split("=", 1) for kv in a.env)
    print(f"cores usable: {len(os.sched_getaffinity(0))}; load average before: {os.getloadavg()[0]:.2f}; env {env_extra or '-'}")
    print("| sim.cpu_threads | neighbours | evaluation wall time [s] | process wall time [s] | ratio to alone |")
    print("|---|---|---|---|---|")
    for t in a.threads:
        alone = None
        for n in a.neighbours:
            wall, total = one_run(t, n, a.epochs, env_extra)
            alone = wall if n == 0 else alone
            ratio = f"{wall / alone:.2f}" if alone else "-"
            print(f"| {t if t else '0 (auto)'} | {n} | {wall:.1f} | {total:.1f} | {ratio} |", flush=True)


if __name__ == "__main__":
    main()
