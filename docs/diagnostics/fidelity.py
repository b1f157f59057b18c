"""The fidelity of cheap scores, measured (issue 17, item 3): do the scores after 800 epochs and after
`quick` rank designs as the paper protocol does, and how repeatable is each over independent seed sets?

Designs: the four baselines (planar, franchi, shen, rajappa) and --random random hex15 designs that hover
after repair (seeded, so every visit draws the same). Fidelities: `800` (the paper protocol's first
stage alone: its 8 seeds after 800 epochs, the best kept: what a pruner sees at its first rung),
`quick` and `paper`. Each (fidelity, seed set, batch of designs) trains together in one simulation
(AirframeEvaluator.evaluate_many, seed set k shifts every seed by 1000 k) and appends one JSON line
per design to <out>/fidelity.jsonl as soon as it is measured; a rerun with the same --out skips what is
there (a cut-off visit resumes). The report (printed, and <out>/fidelity.md) is written from whatever
has finished: per cheap fidelity, Spearman's rho against the paper score (means over seed sets) with
a bootstrap confidence interval (scipy.stats.bootstrap, paired over designs), and per fidelity the
spread of a design's score over seed sets (median over designs of max - min, and of the std).

Usage (repo root):
  python docs/diagnostics/fidelity.py --out $OUT [--random 8] [--seed-sets 2] [--batch 4] [--fidelities 800,quick,paper] [overrides...]
  CPU test: --tiny (task=smoke, 8 envs per seed, protocols of an epoch or two)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from calibrate import merged  # the sibling script (its folder is on sys.path when run as a script)

ROOT = Path(__file__).resolve().parents[2]
BASELINES = ("planar", "franchi", "shen", "rajappa")
FIDELITIES = {  # overrides of each protocol
    "800": ["evaluation=paper", "evaluation.epochs=[800]", "evaluation.keep=[1]", "evaluation.name=paper_800"],
    "quick": ["evaluation=quick"],
    "paper": ["evaluation=paper"],
}
BASE = ["task=task_b", "sim.device=cuda"]
TINY = ["task=smoke", "sim.device=cpu", "ppo=smoke_study", "ppo.envs_per_seed=8", "ppo.horizon=2", "ppo.minibatch_size=16",
        "ppo.update_epochs=1", "evaluation.ranking_episodes=2", "evaluation.final_episodes=2"]
TINY_FIDELITIES = {
    "800": ["evaluation=smoke", "evaluation.seeds=2", "evaluation.epochs=[1]", "evaluation.keep=[1]", "evaluation.name=tiny_1"],
    "quick": ["evaluation=smoke", "evaluation.seeds=2", "evaluation.epochs=[2]", "evaluation.keep=[1]", "evaluation.name=tiny_2"],
    "paper": ["evaluation=smoke", "evaluation.seeds=2", "evaluation.epochs=[1,2]", "evaluation.keep=[2,1]", "evaluation.name=tiny_3"],
}


def compose_cfg(overrides: list[str]):
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    from hexdesign.config import register_schemas

    register_schemas()
    with initialize_config_module(config_module="hexdesign.conf", version_base="1.3"):
        return OmegaConf.to_object(compose("evaluate", overrides=overrides))


def designs(n_random: int, base: list[str], seed: int = 17) -> dict:
    """name -> airframe: the baselines, then random hex15 designs that hover after repair."""
    from hexdesign.design.build import build_airframe
    from hexdesign.design.encoding import MirroredEncoding
    from hexdesign.design.feasibility import is_hover_feasible

    out = {}
    for name in BASELINES:
        c = compose_cfg(base + [f"design={name}"])
        out[name] = build_airframe(c.design, c.airframe, c.repair_seed).airframe
    c = compose_cfg(base + ["design=hex15"])
    rng = np.random.default_rng(seed)
    while len(out) < len(BASELINES) + n_random:
        xi = rng.random(c.design.dim)
        af = build_airframe(MirroredEncoding(c.design.name, c.design.pairs, xi.tolist()), c.airframe, c.repair_seed).airframe
        if is_hover_feasible(af):
            out[f"hex15_{len(out) - len(BASELINES):02d}"] = af
    return out


def done_keys(path: Path) -> set:
    if not path.exists():
        return set()
    return {(r["design"], r["fidelity"], r["seed_set"]) for r in map(json.loads, path.read_text().splitlines()) if r}


def measure(out: Path, fidelities: list[str], n_random: int, seed_sets: int, batch: int, tiny: bool, extra: list[str]) -> None:
    from hexdesign.evaluation.halving import AirframeEvaluator

    base = merged(TINY if tiny else BASE, extra)
    table = TINY_FIDELITIES if tiny else FIDELITIES
    # designs()'s names, known without building (the random ones are numbered as they are found): a visit with
    # nothing left to measure builds no airframe (the collision repair of franchi and of random designs takes seconds)
    every = [*BASELINES, *(f"hex15_{i:02d}" for i in range(n_random))]
    afs = None
    path = out / "fidelity.jsonl"
    for k in range(seed_sets):  # every fidelity on one seed set, then the next: a short visit gives rho early
        for fid in fidelities:
            todo = [n for n in every if (n, fid, k) not in done_keys(path)]
            if not todo:
                continue
            c = compose_cfg(merged(base, table[fid], extra) + ["design=planar"])
            if afs is None:
                afs = designs(n_random, base)
                assert list(afs) == every, (list(afs), every)
            for i in range(0, len(todo), batch):
                names = todo[i:i + batch]
                ev = AirframeEvaluator(c.task, c.motor, c.sim, c.ppo, c.evaluation)
                t0 = time.perf_counter()
                res = ev.evaluate_many([afs[n] for n in names], seed_offsets=[1000 * k] * len(names))
                wall = time.perf_counter() - t0
                with path.open("a") as f:
                    for n, r in zip(names, res):
                        f.write(json.dumps({"design": n, "fidelity": fid, "seed_set": k, "score": r.task_performance,
                                            "hover_feasible": r.hover_feasible, "run_epochs": r.run_epochs, "batch_wall_s": wall,
                                            "protocol": c.evaluation.name, "device": c.sim.device}) + "\n")
                print(f"seed set {k}, {fid}: {', '.join(f'{n} {r.task_performance:.1f}' for n, r in zip(names, res))} ({wall:.0f} s)", flush=True)


def report(out: Path, fidelities: list[str], reference: str = "paper") -> str:
    """Spearman's rho of each cheap fidelity against the reference, with a bootstrap CI, and each fidelity's spread."""
    from scipy.stats import bootstrap, spearmanr

    rows = [json.loads(x) for x in (out / "fidelity.jsonl").read_text().splitlines() if x] if (out / "fidelity.jsonl").exists() else []
    scores: dict = {}
    for r in rows:
        scores.setdefault(r["fidelity"], {}).setdefault(r["design"], []).append(r["score"])
    lines = ["| fidelity | designs | Spearman's rho vs paper | 95 % CI (bootstrap) | seed sets | spread max-min (median) | std (median) |",
             "|---|---|---|---|---|---|---|"]
    ref = {d: float(np.mean(v)) for d, v in scores.get(reference, {}).items()}
    for fid in fidelities:
        mine = scores.get(fid, {})
        common = sorted(set(mine) & set(ref))
        rho, ci = "-", "-"
        if fid != reference and len(common) >= 3:
            x, y = np.array([np.mean(mine[d]) for d in common]), np.array([ref[d] for d in common])
            rho = f"{spearmanr(x, y).statistic:.2f}"
            if len(common) >= 5:
                b = bootstrap((x, y), lambda a, b: spearmanr(a, b).statistic, paired=True, vectorized=False, n_resamples=2000,
                              method="percentile", random_state=np.random.default_rng(0))
                ci = f"[{b.confidence_interval.low:.2f}, {b.confidence_interval.high:.2f}]"
        multi = [v for v in mine.values() if len(v) >= 2]
        spread = f"{np.median([max(v) - min(v) for v in multi]):.1f}" if multi else "-"
        sd = f"{np.median([np.std(v, ddof=1) for v in multi]):.1f}" if multi else "-"
        sets = max((len(v) for v in mine.values()), default=0)
        lines.append(f"| {fid} | {len(mine)} | {rho} | {ci} | {sets} | {spread} | {sd} |")
    text = "\n".join(lines) + "\n"
    (out / "fidelity.md").write_text(text)
    return text


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--random", type=int, default=8, help="random feasible hex15 designs beside the 4 baselines")
    p.add_argument("--seed-sets", type=int, default=2)
    p.add_argument("--batch", type=int, default=4, help="designs trained together in one simulation")
    p.add_argument("--fidelities", default="800,quick,paper")
    p.add_argument("--tiny", action="store_true", help="CPU test: task=smoke, protocols of an epoch or two")
    p.add_argument("--report-only", action="store_true")
    args, extra = p.parse_known_args()
    fids = args.fidelities.split(",")
    if bad := [f for f in fids if f not in FIDELITIES]:
        print(f"error: --fidelities: unknown {bad}, choose from {list(FIDELITIES)}", file=sys.stderr)
        return 2
    for name in ("random", "seed_sets", "batch"):
        if getattr(args, name) < (0 if name == "random" else 1):
            print(f"error: --{name.replace('_', '-')}: must be >= {0 if name == 'random' else 1}, got {getattr(args, name)}", file=sys.stderr)
            return 2
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        import torch

        torch.set_num_threads(1) if args.tiny else None
        measure(args.out, fids, args.random, args.seed_sets, args.batch, args.tiny, extra)
    print(report(args.out, fids))
    return 0


if __name__ == "__main__":
    sys.exit(main())
