"""Is the optimized design better than each baseline, or within the spread of repeated trainings? (issue 21)

The paper reports means over 8 repeats; with a handful of repeats per design a difference of a few points
can be noise (one design's `quick` score moves by about ±3 between seed sets, BENCHMARKS.md). So every
comparison table gets, per measurement (variant, training task, evaluation task, task variation), the
optimized design against each other design: Welch's t-test (unequal variances) and the Mann–Whitney U test
(no normality assumed; exact for small samples without ties), both two-sided, as scipy computes them.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
from scipy import stats

from hexdesign.studies.tables import percent_of

GROUP_KEYS = ["variant", "train_task", "eval_task", "field", "scale"]
NOTE = ("Optimized design against each other design, per measurement: difference of the mean task performance (and in "
        "percent of the other design's mean, where that is positive), Welch's t-test and the Mann-Whitney U test, both "
        "two-sided, over the repeated trainings; n/a where a design has fewer than 2 repeats. With R repeats each the "
        "smallest Mann-Whitney p-value possible is 2/C(2R, R): 0.33 for R = 2, 0.10 for R = 3, 0.029 for R = 4.")


def _tests(a: np.ndarray, b: np.ndarray) -> dict:
    """Welch's t and Mann-Whitney U of a against b (two-sided); NaN where a sample is too small to test."""
    out = dict(welch_t=np.nan, welch_df=np.nan, welch_p=np.nan, mannwhitney_u=np.nan, mannwhitney_p=np.nan)
    if len(a) < 2 or len(b) < 2:
        return out
    with warnings.catch_warnings():  # equal samples: scipy warns and returns NaN, which is what the table shows
        warnings.simplefilter("ignore", RuntimeWarning)
        w = stats.ttest_ind(a, b, equal_var=False)
        out.update(welch_t=float(w.statistic), welch_df=float(w.df), welch_p=float(w.pvalue))
        u = stats.mannwhitneyu(a, b, alternative="two-sided")
        out.update(mannwhitney_u=float(u.statistic), mannwhitney_p=float(u.pvalue))
    return out


def significance_table(results: pd.DataFrame, optimized: str) -> pd.DataFrame:
    """One row per measurement and other design: means, difference, p-values (see NOTE). Empty when the optimized
    design is not among the results."""
    rows = []
    if results.empty or optimized not in set(results["design"]):
        return pd.DataFrame(rows)
    for key, group in results.groupby(GROUP_KEYS, sort=False):
        perf = {d: g["task_performance"].to_numpy(float) for d, g in group.groupby("design", sort=False)}
        if optimized not in perf:
            continue
        a = perf[optimized]
        for design, b in perf.items():
            if design == optimized:
                continue
            diff = a.mean() - b.mean()
            rows.append({**dict(zip(GROUP_KEYS, key)), "optimized": optimized, "design": design, "n_optimized": len(a), "n_design": len(b),
                         "optimized_mean": a.mean(), "design_mean": b.mean(), "difference": diff,
                         "difference_pct": float(percent_of(diff, b.mean())), **_tests(a, b)})
    return pd.DataFrame(rows)


def for_display(table: pd.DataFrame) -> pd.DataFrame:
    """The table as readers see it: numbers to 3 significant digits (p-values to 2), untestable cells 'n/a'."""
    t = table.copy()
    for c in t.columns:
        if c in GROUP_KEYS or c in ("optimized", "design", "n_optimized", "n_design") or not pd.api.types.is_float_dtype(t[c]):
            continue
        fmt = "{:.2g}" if c.endswith("_p") else "{:.1f}" if c.endswith("_pct") else "{:.3g}"
        t[c] = [fmt.format(v) if np.isfinite(v) else "n/a" for v in t[c].astype(float)]
    return t
