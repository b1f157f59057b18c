"""A study's story in a table and a line: every evaluation in completion order with the best so far."""

from __future__ import annotations

import pandas as pd

COLUMNS = ["evaluation", "trial", "stage", "sampler", "task_performance", "feasible"]


def history_frame(runner) -> pd.DataFrame:
    """One row per finished evaluation of the study (a StudyRunner), and the best feasible value so far."""
    rows = [{"evaluation": i + 1, "trial": t.number, "stage": t.user_attrs.get("stage"), "sampler": t.user_attrs.get("sampler"),
             "task_performance": t.value, "feasible": t.user_attrs.get("feasible", True)}
            for i, t in enumerate(sorted(runner.trials(), key=lambda t: t.datetime_complete))]
    df = pd.DataFrame(rows, columns=COLUMNS)
    # the best feasible design so far (an infeasible design's 0 is not a result); empty before the first
    df["best_so_far"] = df["task_performance"].where(df["feasible"].astype(bool)).cummax().ffill()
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
