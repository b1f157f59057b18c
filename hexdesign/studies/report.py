"""One self-contained HTML page (and Markdown) of a design study, a comparison, or both."""

from __future__ import annotations

import base64
import html
import json
import os
import re
from pathlib import Path

import pandas as pd

from hexdesign.files import write_text
from hexdesign.studies.significance import NOTE as SIGNIFICANCE_NOTE
from hexdesign.studies.significance import for_display as significance_display
from hexdesign.studies.tables import PCT_NOTE, for_display

CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}table{border-collapse:collapse;font-size:13px}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f3f3f3}img{max-width:100%;margin:.5em 0}
figcaption{font-size:13px;color:#444}pre{background:#f7f7f7;padding:1em;overflow:auto;font-size:12px}h2{border-bottom:1px solid #ddd}"""

# figure stem (before any _<design>) -> what it shows, for the caption
CAPTIONS = {
    "bars": "Task performance per design (bar: mean over the repeated trainings, error bar: standard deviation), one panel per "
            "training task, evaluation task and PPO variant; above each bar its gap to the best design.",
    "sensitivity": "Median task performance when one task parameter is scaled up (0 % is the task as trained), one line per "
                   "design and PPO variant.",
    "trajectories": "One episode of each design's kept policy on the first task, seen from above, with the gates.",
    "envelopes": "Largest acceleration at zero torque in each coordinate plane (gravity included); a design that cannot hover "
                 "has none and is named as such.",
    "envelope": "Largest acceleration at zero torque in each coordinate plane (gravity included).",
    "render": "The airframe from three sides: cage, arms, propeller discs (blue CCW, green CW) and thrust directions.",
    "best_so_far": "Every evaluation of the design study in the order it finished (crosses: designs that cannot hover, scored 0 "
                   "untrained), the best feasible design so far, the optimizer's stages shaded and the reference design's score.",
}


POSES_NOTE = ("r: distance from the centre [m]; φ, θ: azimuth and elevation of the motor position; α: tilt of the thrust "
              "axis from vertical; γ: its azimuth (all degrees, φ and γ in [0, 360)).")


def caption(stem: str) -> str:
    kind, _, design = stem.partition("_")
    text = CAPTIONS.get(stem) or CAPTIONS.get(kind) or stem
    return f"{text} Design: {design}." if design and stem not in CAPTIONS else text


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return (f'<figure><img alt="{html.escape(caption(path.stem))}" src="data:image/png;base64,{data}">'
            f"<figcaption><b>{html.escape(path.name)}</b>: {html.escape(caption(path.stem))}</figcaption></figure>")


def study_sentence(st: dict) -> str:
    """`best 12.30 (trial 7, feasible) vs reference planar -47.60`, or why there is no result."""
    ref = st.get("reference") or {}
    if st.get("best_task_performance") is None:
        head = "no feasible design evaluated"
    else:
        head = f"best {st['best_task_performance']:.2f} (trial {st['best_trial']}, feasible)"
    if ref.get("task_performance") is not None:
        head += f" vs reference {ref['design']} {ref['task_performance']:.2f}"
    return head


def study_section(study_dir: Path) -> tuple[list[str], list[str]]:
    """A design study's part of the page (HTML parts, Markdown lines): its result, what it measured, cost and software,
    the best-so-far curve, its best evaluations, and the best design (poses, where it pushes, render and envelope) when
    its trial folder is in the run directory (a study run by several workers keeps each trial's files with its worker);
    else one sentence why not (a stand-in objective builds no airframe) and the hexdesign-inspect command that shows it."""
    from hexdesign.studies.study_page import best_design, cost_sentence, leaders, settings_sentence

    st = json.loads((study_dir / "summary.json").read_text())
    line = study_sentence(st)
    head = (f"study {st['study']}: {line}; evaluations {json.dumps(st['n_evaluations'])}, {st.get('n_infeasible', 0)} of them cannot "
            f"hover, {sum((st.get('n_pruned') or {}).values())} stopped at a halving boundary, "
            f"{sum((st.get('n_rejected') or {}).values())} draws rejected before training")
    if st.get("paused"):  # a worker's time budget ran out with stages unfinished (stop_after_s)
        head = "unfinished (paused at a worker's time budget; the same command resumes): " + head
    parts, md = ["<h2>Study</h2>", f"<p>{html.escape(head)}</p>"], ["## Study", "", head, ""]
    settings = settings_sentence(study_dir, st)
    if settings:
        parts.append(f"<p>{html.escape(settings)}</p>")
        md += [settings, ""]
    cost = cost_sentence(st)
    if cost:
        parts.append(f"<p>{html.escape(cost)}</p>")
        md += [cost, ""]
    if (study_dir / "best_so_far.png").exists():
        parts.append(_img(study_dir / "best_so_far.png"))
        md += ["![best so far](best_so_far.png)", "", caption("best_so_far"), ""]
    if (study_dir / "history.csv").exists():
        top = leaders(pd.read_csv(study_dir / "history.csv"))
        if len(top):
            parts += ["<h3>Best evaluations</h3>", top.to_html(index=False, float_format=lambda v: f"{v:.2f}", na_rep="")]
            md += ["### Best evaluations", "", top.to_markdown(index=False, floatfmt=".2f"), ""]
    best = best_design(study_dir, st)
    if isinstance(best, str):  # a best trial whose airframe the page cannot show: said, not left out
        parts += [f"<h3>The best design (trial {st['best_trial']})</h3>", f"<p>{html.escape(best)}</p>"]
        md += [f"### The best design (trial {st['best_trial']})", "", best, ""]
    elif best is not None:
        parts += [f"<h3>The best design (trial {st['best_trial']})</h3>", f"<p>{html.escape(best.directions)}</p>",
                  best.poses.to_html(index=False), *[_img(f) for f in best.figures]]
        md += [f"### The best design (trial {st['best_trial']})", "", best.directions, "", best.poses.to_markdown(index=False), "",
               *[f"![{f.stem}]({f.relative_to(study_dir)})" for f in best.figures], ""]
    sw = st.get("software")
    if sw:
        text = "software: " + ", ".join(f"{k} {v}" for k, v in sw.items())
        parts.append(f"<p><small>{html.escape(text)}</small></p>")
        md += [text, ""]
    return parts, md


def comparison_section(compare_dir: Path) -> tuple[list[str], list[str]]:
    """A comparison's part of the page (HTML parts, Markdown lines): its table, significance, poses and figures."""
    table = pd.read_csv(compare_dir / "summary.csv")
    table["field"] = table["field"].fillna("")  # "" is the unscaled task (CSV reads it back as missing)
    summary = for_display(table)
    designs = json.loads((compare_dir / "designs.json").read_text())
    figures = sorted((compare_dir / "figures").glob("*.png"))
    parts: list[str] = []
    md: list[str] = []
    name = designs.get("optimized_name", next(iter(designs["poses"])))
    source = designs.get("optimized_source", "")
    parts += ["<h2>Comparison</h2>", f"<p>Design <b>{html.escape(name)}</b>: {html.escape(source)}.</p>" if source else "",
              f"<p>{html.escape(PCT_NOTE)}</p>", summary.to_html(index=False, float_format=lambda v: f"{v:.2f}", na_rep="")]
    md += ["## Comparison", "", f"Design {name}: {source}." if source else "", "", PCT_NOTE, "",
           summary.to_markdown(index=False, floatfmt=".2f"), ""]
    sig_file = compare_dir / "significance.csv"
    if sig_file.exists() and sig_file.stat().st_size > 1:  # an empty table: no optimized design among the results
        sig = pd.read_csv(sig_file)
        sig["field"] = sig["field"].fillna("")
        sig = significance_display(sig)
        parts += ["<h3>Significance</h3>", f"<p>{html.escape(SIGNIFICANCE_NOTE)}</p>", sig.to_html(index=False)]
        md += ["### Significance", "", SIGNIFICANCE_NOTE, "", sig.to_markdown(index=False), ""]
    if (compare_dir / "smoothing.csv").exists():
        sm = for_display(pd.read_csv(compare_dir / "smoothing.csv"))
        parts += ["<h3>Action smoothing</h3>", sm.to_html(index=False, float_format=lambda v: f"{v:.2f}", na_rep="")]
        md += ["### Action smoothing", "", sm.to_markdown(index=False, floatfmt=".2f"), ""]
    poses = pd.DataFrame(designs["poses"][name])
    parts += [f"<h2>Motor poses of the {html.escape(name)} design</h2>", f"<p>{html.escape(POSES_NOTE)}</p>", poses.to_html(index=False),
              f"<p>xi = {html.escape(json.dumps([round(v, 4) for v in designs['optimized_xi']]))}; baselines matched to a mean arm length of "
              f"{designs['matched_arm_length_m']:.4f} m</p>"]
    md += [f"## Motor poses of the {name} design", "", poses.to_markdown(index=False), ""]
    directions = designs.get("thrust_directions", {})
    if directions:
        items = [f"<li><b>{html.escape(n)}</b>: {html.escape(d)}</li>" for n, d in directions.items()]
        parts += ["<h3>Where each design pushes</h3><ul>", *items, "</ul>"]
        md += ["### Where each design pushes", "", *[f"- {n}: {d}" for n, d in directions.items()], ""]
    parts.append("<h2>Figures</h2>")
    for f in figures:
        parts.append(_img(f))
        md += [f"![{f.stem}](figures/{f.name})", "", f"{f.name}: {caption(f.stem)}", ""]
    cfg = compare_dir / "compare_config.yaml"
    if cfg.exists():
        parts += ["<h2>Configuration</h2>", f"<pre>{html.escape(cfg.read_text())}</pre>"]
        md += ["", "## Configuration", "", "```yaml", cfg.read_text(), "```"]
    return parts, md


def _linked_from(line: str, src: Path, out_dir: Path) -> str:
    """A Markdown line's image links (relative to the run folder `src`) made relative to report.md's folder: they
    pointed into the report's own folder, where no figure is."""
    def relink(m: re.Match) -> str:
        target = Path(m.group(2))
        target = target if target.is_absolute() else Path(src).resolve() / target
        return f"![{m.group(1)}]({os.path.relpath(target, Path(out_dir).resolve())})"

    return re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", relink, line)


def build_report(compare_dir: Path | None, out_dir: Path, study_dir: Path | None = None, title: str = "hexdesign report") -> tuple[Path, Path]:
    """report.html (self-contained: figures inline) and report.md in out_dir, of a study, a comparison, or both."""
    parts = [f"<h1>{html.escape(title)}</h1>"]
    md = [f"# {title}", ""]
    for section, src in ((study_section, study_dir), (comparison_section, compare_dir)):
        if src is not None:
            p, m = section(src)
            parts += p
            md += [_linked_from(line, src, out_dir) for line in m]
    out_dir.mkdir(parents=True, exist_ok=True)
    page = out_dir / "report.html"
    write_text(page, f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{CSS}</style></head>"
                    f"<body>{''.join(parts)}</body></html>")
    text = out_dir / "report.md"
    write_text(text, "\n".join(md))
    return page, text
