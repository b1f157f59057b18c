"""Every figure type, rendered from small fixtures and read back as matplotlib objects: a title, labelled
axes with units, a legend naming every mark, no overlapping tick labels, a size that reads at A4 width."""

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from hexdesign.design.build import build_airframe
from hexdesign.design.hover_diagnosis import hover_reasons
from hexdesign.studies.tables import summary_table
from hexdesign.viz.airframe import plot_envelopes, render_airframe
from hexdesign.viz.compare import plot_bars, plot_sensitivity, plot_trajectories
from hexdesign.viz.study import plot_best_so_far
from hexdesign.viz.training import plot_training_curves

A4_MAX_IN = 12.5  # wider figures shrink below a readable font on an A4 page
INFEASIBLE_XI = "design.xi=[0.5,0.5,0.5,0.5,0.5,0.2,0.5,0.5,0.6,0.1,0.7,0.3,0.5,0.4,0.9]"  # the README's hex15 example


@pytest.fixture
def captured(monkeypatch):
    """The figures the plot functions close, kept open for inspection."""
    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    yield figs
    monkeypatch.undo()
    for f in figs:
        plt.close(f)


def texts(fig) -> list[str]:
    out = [fig._suptitle.get_text()] if fig._suptitle else []
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()] + [t.get_text() for t in ax.texts]
    for leg in fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend()]:
        out += [t.get_text() for t in leg.get_texts()]
    return [t for t in out if t]


def legend_labels(fig) -> list[str]:
    legs = fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    return [t.get_text() for leg in legs for t in leg.get_texts()]


def overlapping_ticks(fig) -> list[str]:
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    bad = []
    for k, ax in enumerate(fig.axes):
        if not ax.get_visible():
            continue
        axes = [ax.xaxis, ax.yaxis] + ([ax.zaxis] if hasattr(ax, "zaxis") else [])
        for axis in axes:
            boxes = [t.get_window_extent(r) for t in axis.get_ticklabels() if t.get_visible() and t.get_text()]
            for i in range(len(boxes) - 1):
                if boxes[i].overlaps(boxes[i + 1]):
                    bad.append(f"axes {k} {axis.axis_name}: {axis.get_ticklabels()[i].get_text()!r}")
    return bad


def check(fig, n_axes=None):
    assert fig._suptitle is not None or all(ax.get_title() for ax in fig.axes if ax.get_visible()), "untitled"
    w, h = fig.get_size_inches()
    assert w <= A4_MAX_IN and w / h <= 3.2, f"{w} x {h} in does not read at A4 width"
    for ax in fig.axes:
        if ax.get_visible():
            shared = ax.get_shared_x_axes().get_siblings(ax)  # stacked panels: the bottom one labels the shared axis
            assert any(a.get_xlabel() for a in shared) or ax.name == "3d", "x axis without a label"
            assert ax.get_ylabel() or ax.name == "3d"
    assert not overlapping_ticks(fig), overlapping_ticks(fig)
    assert legend_labels(fig), "no legend"


def summary_fixture(negative=False):
    rng = np.random.default_rng(0)
    rows = []
    for variant in ("default", "smooth"):
        for e in ("task_b", "task_a", "smoke", "x"):
            for d, mu in (("fixed_xi", 5.0), ("planar", 3.0), ("franchi", 4.0)):
                for f, sc in (("", 1.0), ("jump_probability", 1.25), ("jump_lateral_m", 1.25)):
                    if f and e != "task_b":
                        continue
                    for r in range(2):
                        rows.append({"design": d, "variant": variant, "train_task": "task_b", "eval_task": e, "field": f, "scale": sc,
                                     "repeat": r, "task_performance": (mu - 10 if negative else mu) + rng.normal()})
    return summary_table(pd.DataFrame(rows))


def test_bars_are_a_grid_with_a_legend_and_gaps_for_negative_bests(tmp_path, captured):
    plot_bars(summary_fixture(negative=True), tmp_path / "bars")
    fig = captured[-1]
    check(fig)
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 8 and fig.get_size_inches()[0] <= A4_MAX_IN  # 8 panels: 3 x 3, not one row
    labels = [t.get_text() for ax in visible for t in ax.texts]
    assert "best" in labels and not any("%" in t for t in labels)  # negative bests: gaps in units, no percentages
    assert any(t.startswith("best -") for t in labels)
    assert all(ax.get_ylabel() == "task performance" for ax in visible)


@pytest.mark.parametrize("rounding", [0.0, 2e-15])
def test_bars_mark_every_design_tied_for_the_best_mean(tmp_path, captured, rounding):
    """Two designs of the same mean (up to the last bits a sum's order leaves: one read '-0%') are both the best: each is
    marked 'tied best', none is picked; the others keep their gap."""
    rows = [{"design": d, "variant": "default", "train_task": "task_b", "eval_task": "task_b", "field": "", "scale": 1.0,
             "repeat": r, "task_performance": v} for d, vs in (("fixed_xi", [2.0, 4.0]), ("planar", [4.0, 2.0 + rounding]),
                                                              ("franchi", [1.0, 2.0])) for r, v in enumerate(vs)]
    summary = summary_table(pd.DataFrame(rows))
    assert (summary["gap_to_best"].iloc[:2] > 0).any() == (rounding > 0)  # the rounding the figure must not decide by
    plot_bars(summary, tmp_path / "bars")
    fig = captured[-1]
    check(fig)
    (ax,) = [ax for ax in fig.axes if ax.get_visible()]
    assert [t.get_text() for t in ax.texts] == ["tied best", "tied best", "-50%"]
    plot_bars(summary[summary["design"] != "planar"], tmp_path / "one")
    assert [t.get_text() for t in captured[-1].axes[0].texts] == ["best", "-50%"]  # a best alone is not a tie


def test_sensitivity_draws_one_line_per_design_and_variant(tmp_path, captured):
    plot_sensitivity(summary_fixture(), tmp_path / "sens")
    fig = captured[-1]
    check(fig)
    for ax in fig.axes:
        if ax.get_visible():
            assert len(ax.lines) == 6  # 3 designs x 2 variants, never a line across variants
            assert all(len(line.get_xdata()) == 2 for line in ax.lines)
            assert "[%]" in ax.get_xlabel()


def test_sensitivity_of_a_comparison_on_two_tasks_names_its_task_and_takes_its_zero_from_it(tmp_path, captured):
    """compare=paper trains on task_a and task_b and scales task_b's fields: the panels were titled with the first
    row's task (task_a) and each line had two 0 % points, task_a's unscaled score merged in."""
    rows = []
    for train in ("task_a", "task_b"):
        for d, mu in (("planar", 3.0), ("franchi", 4.0)):
            for f, sc in (("", 1.0), ("jump_probability", 1.25)):
                if f and train != "task_b":
                    continue
                rows += [{"design": d, "variant": "default", "train_task": train, "eval_task": train, "field": f, "scale": sc,
                          "repeat": r, "task_performance": mu + (10.0 if train == "task_a" else 0.0) + r} for r in range(2)]
    plot_sensitivity(summary_table(pd.DataFrame(rows)), tmp_path / "sens")
    fig = captured[-1]
    check(fig)
    (ax,) = [ax for ax in fig.axes if ax.get_visible()]
    assert "task_b" in ax.get_title() and "task_a" not in ax.get_title()
    for line in ax.lines:  # one 0 % point, task_b's (task_a's scores are 10 higher)
        x, y = list(line.get_xdata()), list(line.get_ydata())
        assert x == [0.0, 25.0] and max(y) < 10.0, (x, y)


def test_render_views_have_no_overlapping_ticks_and_a_legend_of_marks(tmp_path, captured, design_of, constants):
    af = build_airframe(design_of("franchi"), constants).airframe
    render_airframe(af, constants.cage_size_m, constants.propeller_radius_m, tmp_path / "r.png")
    fig = captured[-1]
    check(fig)
    assert {"propeller disc, CCW", "propeller disc, CW", "thrust direction", "cage", "arm"} <= set(legend_labels(fig))
    assert "hovers" in fig._suptitle.get_text()


def test_the_render_of_a_design_that_cannot_hover_says_why(tmp_path, captured, design_of, constants):
    """It pointed to hexdesign-inspect, also when hexdesign-inspect drew it: the title gives the diagnosis's first reason."""
    af = build_airframe(design_of("hex15", INFEASIBLE_XI), constants).airframe
    render_airframe(af, constants.cage_size_m, constants.propeller_radius_m, tmp_path / "r.png")
    title = captured[-1]._suptitle.get_text()
    check(captured[-1])
    assert "cannot hover\n" in title and "hexdesign-inspect" not in title
    assert title.split("\n")[1][:40] == hover_reasons(af)[0][:40]


def test_envelope_of_an_infeasible_design_says_why(tmp_path, captured, design_of, constants):
    d = design_of("hex15", INFEASIBLE_XI)
    af = build_airframe(d, constants).airframe
    plot_envelopes({"hex15": af}, tmp_path / "env.png", 12)
    fig = captured[-1]
    check(fig)
    assert any("cannot hover" in t for t in texts(fig))
    assert any("[m/s²]" in ax.get_xlabel() for ax in fig.axes)


def test_envelope_of_feasible_designs(tmp_path, captured, design_of, constants):
    afs = {n: build_airframe(design_of(n), constants).airframe for n in ("planar", "franchi")}
    plot_envelopes(afs, tmp_path / "env.png", 12)
    fig = captured[-1]
    check(fig)
    assert {"planar", "franchi"} <= set(legend_labels(fig))


def test_envelope_of_the_planar_design_shows_its_point_and_segments(tmp_path, captured, design_of, constants):
    """All the planar hexarotor's thrust is along z: its x-y envelope is the point 0 (an empty panel of ±0.05 m/s² before)
    and its x-z and y-z envelopes segments along z (drawn on an x axis 1e-15 wide, its ticks piled up). The point is
    marked and said in words, the segments drawn at the figure's scale across."""
    plot_envelopes({"planar": build_airframe(design_of("planar"), constants).airframe}, tmp_path / "env.png", 12)
    fig = captured[-1]
    check(fig)
    xy, xz, yz = fig.axes
    assert "planar: no acceleration at level attitude" in xy.get_title() and "must tilt" in xy.get_title()
    assert any(line.get_marker() == "o" and list(line.get_xdata()) == [0] for line in xy.lines)  # the point, marked
    for ax in (xy, xz, yz):
        assert ax.get_xlim()[1] - ax.get_xlim()[0] > 40 and ax.get_ylim()[1] - ax.get_ylim()[0] > 40, ax.get_title()
    assert xz.get_title() == "x-z plane" and "no acceleration" not in yz.get_title()  # segments: drawn, nothing to say


def test_best_so_far_marks_infeasible_evaluations_and_the_reference(tmp_path, captured):
    hist = pd.DataFrame({"evaluation": [1, 2, 3, 4], "stage": ["bo", "bo", "cmaes", "cmaes"], "task_performance": [0.0, -40.0, -20.0, 0.0],
                         "feasible": [False, True, True, False]})
    hist["best_so_far"] = hist["task_performance"].where(hist["feasible"]).cummax()
    plot_best_so_far(hist, tmp_path / "best.png", -47.6, "planar")
    fig = captured[-1]
    check(fig)
    labels = legend_labels(fig)
    assert "cannot hover (scores 0, untrained)" in labels and any(t.startswith("reference planar") for t in labels)


def test_trajectories_and_training_curves(tmp_path, captured):
    tr = {"opt": {"pos": np.c_[np.linspace(-1, 1, 20), np.zeros(20), np.zeros(20)], "gates": np.zeros((20, 3))}}
    plot_trajectories(tr, 0.5, tmp_path / "traj")
    check(captured[-1])
    curves = {s: [{"epoch": e, "reward": 0.1 * e, "crossed": 1.0, "missed": 0.5, "lr": 1e-3} for e in range(1, 6)] for s in (0, 1)}
    plot_training_curves(curves, [3, 5], 1, tmp_path / "tc.png", "planar on smoke")
    fig = captured[-1]
    check(fig)
    assert "seed 1 (kept)" in legend_labels(fig) and "end of a halving stage" in legend_labels(fig)


def test_training_curves_tell_the_evaluations_result(tmp_path, captured):
    """The figure alone tells the result: the task performance the evaluation reports in the title, the kept policy's
    measured gates marked at the last epoch."""
    from hexdesign.evaluation.halving import EvaluationResult

    curves = {s: [{"epoch": e, "reward": 0.1 * e, "crossed": 1.0, "missed": 0.5, "lr": 1e-3} for e in range(1, 6)] for s in (0, 1)}
    result = EvaluationResult(task_performance=259.83, gates_crossed_mean=264.71, gates_missed_mean=0.49)
    plot_training_curves(curves, [3, 5], 1, tmp_path / "tc.png", "planar on smoke", result)
    fig = captured[-1]
    check(fig)
    assert "task performance 259.83" in fig._suptitle.get_text() and "kept seed 1" in fig._suptitle.get_text()
    gates = fig.axes[1]
    marks = {line.get_label(): (list(line.get_xdata()), list(line.get_ydata())) for line in gates.lines if line.get_marker() in ("*", "X")}
    assert marks == {"measured, kept policy: crossed": ([5], [264.71]), "measured, kept policy: missed": ([5], [0.49])}
    assert "measured, kept policy: crossed" in legend_labels(fig)


def test_pose_angles_are_in_their_canonical_range():
    from hexdesign.studies.poses import canonical_deg

    assert canonical_deg(359.97) == 0.0 and canonical_deg(-0.01) == 0.0 and canonical_deg(-90) == 270.0 and canonical_deg(720.5) == 0.5
