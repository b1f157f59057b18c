"""A study's story in a table and a line: every evaluation in completion order with the best so far."""

from __future__ import annotations

import pandas as pd

COLUMNS = ["evaluation", "trial", "stage", "sampler", "task_performance", "feasible", "pruned", "run_epochs", "software"]


def history_frame(runner) -> pd.DataFrame:
    """One row per finished evaluation of the study (a StudyRunner; pruned designs included, with their rung
    value), the GPU-epochs spent so far and the best feasible, unpruned value so far."""
    from optuna.trial import TrialState

    done = runner.trials(states=(TrialState.COMPLETE, TrialState.PRUNED))
    rows = [{"evaluation": i + 1, "trial": t.number, "stage": t.user_attrs.get("stage"), "sampler": t.user_attrs.get("sampler"),
             "task_performance": t.value, "feasible": t.user_attrs.get("feasible", True), "pruned": t.state == TrialState.PRUNED,
             "run_epochs": t.user_attrs.get("run_epochs", 0),
             "software": t.user_attrs.get("software")}  # the package set that told it (hexdesign/provenance.py); None before 2026-12-17
            for i, t in enumerate(sorted(done, key=lambda t: t.datetime_complete))]
    df = pd.DataFrame(rows, columns=COLUMNS)
    df["gpu_epochs"] = df["run_epochs"].cumsum()  # run-epochs trained by the end of each evaluation
    # the best feasible design so far (an infeasible design's 0, a pruned one's rung value: no result); empty before the first
    df["best_so_far"] = df["task_performance"].where(df["feasible"].astype(bool) & ~df["pruned"].astype(bool)).cummax().ffill()
    return df


def shown(trial) -> str:
    return "none feasible" if trial is None else f"{trial.value:.2f}"


def result_line(best, reference: float | None, reference_design: str | None) -> str:
    """`best 12.30 (trial 7, feasible) vs reference planar -47.60`: the study's result in one line."""
    if best is None:
        head = "no feasible design evaluated"
    else:
        head = f"best {best.value:.2f} (trial {best.number}, feasible)"
    if reference is not None:
        head += f" vs reference {reference_design} {reference:.2f}"
    return head
