"""The optimized-versus-baseline significance table (issue 21): Welch's t and Mann-Whitney U against
references written out here (the Welch-Satterthwaite formula; the exact U distribution by enumerating every
assignment of ranks), and its degenerate cases."""

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from hexdesign.studies.significance import for_display, significance_table


def results(samples: dict, **group) -> pd.DataFrame:
    key = dict(variant="default", train_task="task_b", eval_task="task_b", field="", scale=1.0) | group
    return pd.DataFrame([{**key, "design": d, "repeat": r, "task_performance": v} for d, vs in samples.items() for r, v in enumerate(vs)])


def welch_reference(a, b):
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    t = (np.mean(a) - np.mean(b)) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    return t, df, 2 * stats.t.sf(abs(t), df)


def mann_whitney_exact_reference(a, b):
    """U of a and the two-sided exact p-value: the share of all C(n, len(a)) splits of the pooled ranks whose U is
    at least as far from its mean as the observed one (no ties)."""
    pooled = np.concatenate([a, b])
    ranks = pooled.argsort().argsort() + 1.0
    na, nb = len(a), len(b)
    u = lambda idx: sum(ranks[list(idx)]) - na * (na + 1) / 2
    observed, centre = u(range(na)), na * nb / 2
    splits = list(itertools.combinations(range(na + nb), na))
    extreme = sum(abs(u(s) - centre) >= abs(observed - centre) - 1e-12 for s in splits)
    return observed, extreme / len(splits)


@pytest.mark.parametrize("seed", range(6))
def test_p_values_against_the_formulas_written_out(seed):
    rng = np.random.default_rng(seed)
    n_opt, n_other = int(rng.integers(2, 7)), int(rng.integers(2, 7))
    opt, other = rng.normal(30, 3, n_opt), rng.normal(27, 1.5, n_other)
    row = significance_table(results({"optimized": opt, "planar": other}), "optimized").iloc[0]
    t, df, p = welch_reference(opt, other)
    assert row.welch_t == pytest.approx(t, rel=1e-10) and row.welch_df == pytest.approx(df, rel=1e-10)
    assert row.welch_p == pytest.approx(p, rel=1e-8)
    u, p_exact = mann_whitney_exact_reference(opt, other)
    assert row.mannwhitney_u == u and row.mannwhitney_p == pytest.approx(p_exact, rel=1e-10)
    assert row.difference == pytest.approx(opt.mean() - other.mean())
    assert row.difference_pct == pytest.approx(100 * (opt.mean() - other.mean()) / other.mean())
    assert (row.n_optimized, row.n_design) == (n_opt, n_other)


def test_four_repeats_separated_reach_the_smallest_possible_p_and_each_baseline_gets_a_row():
    table = significance_table(results({"planar": [20, 21, 22, 23], "optimized": [30, 31, 32, 33], "franchi": [31, 29, 32, 28]}), "optimized")
    assert list(table.design) == ["planar", "franchi"]
    planar, franchi = table.iloc[0], table.iloc[1]
    assert planar.mannwhitney_p == pytest.approx(2 / math.comb(8, 4)) and planar.welch_p < 1e-4
    assert franchi.mannwhitney_p > 0.2 and franchi.welch_p > 0.2  # overlapping samples (with ties): no evidence


def test_each_measurement_is_tested_on_its_own():
    df = pd.concat([results({"optimized": [1, 2], "planar": [3, 4]}), results({"optimized": [9, 8], "planar": [1, 2]}, eval_task="task_a")])
    table = significance_table(df, "optimized").set_index("eval_task")
    assert table.loc["task_b", "difference"] == -2 and table.loc["task_a", "difference"] == 7


def test_too_few_repeats_or_identical_samples_are_n_a_not_a_number_or_an_error():
    one = significance_table(results({"optimized": [5.0], "planar": [3.0, 4.0]}), "optimized").iloc[0]
    assert np.isnan(one.welch_p) and np.isnan(one.mannwhitney_p) and one.difference == 1.5
    same = significance_table(results({"optimized": [0.0, 0.0], "planar": [0.0, 0.0]}), "optimized")
    shown = for_display(same)
    assert shown.welch_p.iloc[0] == "n/a" and "nan" not in shown.to_markdown().lower()
    assert shown.difference_pct.iloc[0] == "n/a"  # a percentage of a zero score means nothing


def test_no_optimized_design_gives_an_empty_table():
    assert significance_table(results({"planar": [1, 2], "franchi": [2, 3]}), "optimized").empty
