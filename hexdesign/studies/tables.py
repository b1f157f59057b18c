"""The comparison's tables as readers see them: per-design summaries, the smoothing table, percentages only where
they mean something. Pure pandas (no torch), so `hexdesign-report` builds a page without loading the trainer."""

from __future__ import annotations

import numpy as np
import pandas as pd

PCT_NOTE = ("gap_to_best: the best design's mean minus this design's, in task-performance units; gap_to_best_pct and "
            "drop_pct: in percent of the best (of the unsmoothed) mean, shown only where that mean is positive (n/a otherwise).")


def percent_of(delta, base):
    """100 * delta / base where base > 0, else NaN: a percentage of a zero or negative task performance
    means nothing (the paper's scores are positive; an untrained or crashing design's are not)."""
    delta, base = np.asarray(delta, float), np.asarray(base, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(base > 0, 100.0 * delta / base, np.nan)


def summary_table(df: pd.DataFrame) -> pd.DataFrame:
    """Mean, std, median per design within each (variant, training task, evaluation task, field, scale);
    the gap to the best design's mean in task-performance units (`gap_to_best`, always defined) and in
    percent of the best (`gap_to_best_pct`, as the paper's bar figure; only where the best is positive)."""
    keys = ["variant", "train_task", "eval_task", "field", "scale"]
    g = df.groupby(keys + ["design"], sort=False)["task_performance"]
    out = g.agg(mean="mean", std="std", median="median", n="count").reset_index()
    best = out.groupby(keys)["mean"].transform("max")
    out["gap_to_best"] = best - out["mean"]
    out["gap_to_best_pct"] = percent_of(out["gap_to_best"], best)
    return out


def smoothing_table(summary: pd.DataFrame, plain: str = "default", smooth: str = "smooth") -> pd.DataFrame:
    """The paper's table: task performance without and with action smoothing, and the relative drop."""
    s = summary[(summary["field"] == "") & (summary["train_task"] == summary["eval_task"])]
    p = s.pivot_table(index=["train_task", "design"], columns="variant", values="mean").reset_index()
    if plain not in p or smooth not in p:
        return pd.DataFrame()
    p["drop"] = p[plain] - p[smooth]
    p["drop_pct"] = percent_of(p["drop"], p[plain])
    return p


def for_display(table: pd.DataFrame) -> pd.DataFrame:
    """A table as shown to readers: columns undefined in every row left out (no all-NaN columns),
    a percentage undefined in some rows shown as 'n/a' (its base is not positive)."""
    t = table.dropna(axis=1, how="all").copy()
    for c in [c for c in t.columns if c.endswith("_pct")]:
        t[c] = [f"{v:.1f}" if np.isfinite(v) else "n/a" for v in t[c].astype(float)]
    return t
