"""The gain of feasible-only proposals and multi-fidelity across designs, on the CPU (issue 17, item 4).

The objective is FidelityAnalytic: the analytic objective with evaluation noise, a region that cannot
hover (xi[0] < infeasible_below, never trained) and a fidelity dimension (each design trains `seeds`
runs through halving boundaries; a value read early is biased and noisier). Each configuration
(feasible_only on/off x pruner none/successive_halving) runs the same optimizer (a Sobol start, then
the sampler: GP by default, or TPE) on the same GPU-epoch budget, repeated with other seeds; the result is the TRUE value of the
design each study would return (its best full-fidelity measurement) against the run-epochs spent.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from optuna.trial import TrialState

from hexdesign.files import save_figure
from hexdesign.optimize.config import OptimizerConfig, StageConfig
from hexdesign.optimize.objective import FidelityAnalytic
from hexdesign.optimize.study import StudyRunner

CONFIGS = [("baseline", False, "none"), ("feasible_only", True, "none"), ("multi_fidelity", False, "successive_halving"),
           ("both", True, "successive_halving")]


def objective(repeat: int, dim: int) -> FidelityAnalytic:
    return FidelityAnalytic(dim=dim, infeasible_below=0.6, epochs=(100, 100, 200), seeds=2, noise=0.3, bias=0.5, noise_seed=repeat)


def one_study(path: Path, repeat: int, feasible_only: bool, pruner: str, budget_epochs: int, dim: int, n_startup: int,
              sampler: str = "tpe") -> dict:
    """One study to its budget: the true value of its best measured design after each evaluation."""
    obj = objective(repeat, dim)
    stage = StageConfig(name=sampler, kind=sampler, budget=100_000, n_startup=n_startup, seed=repeat, pruner=pruner, reduction_factor=2,
                        budget_epochs=budget_epochs)
    cfg = OptimizerConfig(stages=[stage], storage=f"sqlite:///{path}/r{repeat}-{int(feasible_only)}-{pruner}-{sampler}.db", study_name="gain",
                          feasible_only=feasible_only)
    r = StudyRunner(obj, cfg, dim, heartbeat_s=60)
    t0 = time.perf_counter()
    r.run()
    wall = time.perf_counter() - t0
    done = sorted(r.trials(states=(TrialState.COMPLETE, TrialState.PRUNED)), key=lambda t: t.number)
    spent, best, best_true, curve = 0, -np.inf, None, []
    for t in done:
        spent += int(t.user_attrs.get("run_epochs", 0))
        if t.state == TrialState.COMPLETE and t.user_attrs["feasible"] and t.value > best:
            best, best_true = t.value, obj.true_value(r.xi_of(t))
        curve.append((spent, best_true))
    report = r.search_report()
    return {"curve": curve, "final_true": best_true, "trials": len(done), "pruned": report["n_pruned"][sampler],
            "rejected": report["n_rejected"][sampler], "infeasible": sum(not t.user_attrs["feasible"] for t in done),
            "run_epochs": spent, "wall_s": wall}


def best_at(curve: list, epochs: float) -> float:
    """The study's best true value with `epochs` spent (nan before its first feasible full evaluation)."""
    vals = [b for e, b in curve if e <= epochs and b is not None]
    return vals[-1] if vals else float("nan")


def bench_gain(repeats: int = 10, budget_epochs: int = 32_000, dim: int = 6, n_startup: int = 8, out: Path | None = None,
               log=print, sampler: str = "tpe", configs: list[str] | None = None) -> dict:
    """Each configuration of CONFIGS (or those named in `configs`; the baseline is the reference) on the same
    budget and seeds; `sampler` is the stage after the Sobol start (tpe, or gp as the paper's BO stage)."""
    grid = np.linspace(0, budget_epochs, 41)[1:]
    rows, curves = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, fo, pruner in [c for c in CONFIGS if configs is None or c[0] in configs]:
            runs = [one_study(Path(tmp), k, fo, pruner, budget_epochs, dim, n_startup, sampler) for k in range(repeats)]
            mean = [float(np.nanmean([best_at(r["curve"], e) for r in runs])) for e in grid]
            curves[name] = mean
            finals = [r["final_true"] for r in runs]
            rows.append({"config": name, "feasible_only": fo, "pruner": pruner, "final_true_mean": float(np.mean(finals)),
                         "final_true_sd": float(np.std(finals, ddof=1)) if repeats > 1 else 0.0,
                         "trials_mean": float(np.mean([r["trials"] for r in runs])), "pruned_mean": float(np.mean([r["pruned"] for r in runs])),
                         "rejected_mean": float(np.mean([r["rejected"] for r in runs])),
                         "infeasible_evaluated_mean": float(np.mean([r["infeasible"] for r in runs])),
                         "wall_s": float(sum(r["wall_s"] for r in runs))})
            log(f"{name}: final true {rows[-1]['final_true_mean']:.3f} ± {rows[-1]['final_true_sd']:.3f} over {repeats} repeats")
    target = rows[0]["final_true_mean"]  # the baseline's final quality
    for row in rows:
        reached = [e for e, v in zip(grid, curves[row["config"]]) if v >= target]
        row["epochs_to_baseline_final"] = float(reached[0]) if reached else None
        row["gain_vs_baseline"] = float(budget_epochs / reached[0]) if reached else None
    res = {"repeats": repeats, "budget_epochs": budget_epochs, "dim": dim, "n_startup": n_startup, "sampler": sampler,
           "objective": {k: v for k, v in objective(0, dim).__dict__.items() if k not in ("trained", "noise_seed")},
           "grid_epochs": grid.tolist(), "mean_best_true": curves, "rows": rows}
    if out is not None:
        res["plot"] = str(plot_gain(res, Path(out)))
    return res


def plot_gain(res: dict, path: Path) -> Path:
    import matplotlib.pyplot as plt

    import hexdesign.viz  # noqa: F401

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for name, mean in res["mean_best_true"].items():
        ax.plot(res["grid_epochs"], mean, lw=2, label=name.replace("_", " "))
    ax.axhline(res["rows"][0]["final_true_mean"], ls=":", color="0.5", label="baseline's final quality")
    ax.set(xlabel="GPU-epochs spent (run-epochs trained)", ylabel=f"true value of the best design (mean of {res['repeats']})",
           title="Design search on the analytic objective: quality against training spent")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
