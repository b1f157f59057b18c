"""One self-contained HTML page (and Markdown) of a comparison and, optionally, its study."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import pandas as pd

CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}table{border-collapse:collapse;font-size:13px}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f3f3f3}img{max-width:100%;margin:.5em 0}
pre{background:#f7f7f7;padding:1em;overflow:auto;font-size:12px}h2{border-bottom:1px solid #ddd}"""


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<figure><img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}"><figcaption>{html.escape(path.stem)}</figcaption></figure>'


def build_report(compare_dir: Path, out_dir: Path, study_dir: Path | None = None, title: str = "hexdesign report") -> tuple[Path, Path]:
    summary = pd.read_csv(compare_dir / "summary.csv").fillna("")
    designs = json.loads((compare_dir / "designs.json").read_text())
    figures = sorted((compare_dir / "figures").glob("*.png"))
    parts = [f"<h1>{html.escape(title)}</h1>"]
    md = [f"# {title}", ""]
    if study_dir is not None and (study_dir / "summary.json").exists():
        st = json.loads((study_dir / "summary.json").read_text())
        parts += ["<h2>Study</h2>", f"<p>study <b>{html.escape(str(st['study']))}</b>, best task performance "
                  f"{st['best_task_performance']}, evaluations {html.escape(json.dumps(st['n_evaluations']))}</p>"]
        md += ["## Study", "", f"best task performance {st['best_task_performance']}, evaluations {st['n_evaluations']}", ""]
        if (study_dir / "best_so_far.png").exists():
            parts.append(_img(study_dir / "best_so_far.png"))
            md.append("![best so far](best_so_far.png)")
    parts += ["<h2>Comparison</h2>", summary.to_html(index=False, float_format=lambda v: f"{v:.2f}")]
    md += ["## Comparison", "", summary.to_markdown(index=False, floatfmt=".2f"), ""]
    if (compare_dir / "smoothing.csv").exists():
        sm = pd.read_csv(compare_dir / "smoothing.csv")
        parts += ["<h3>Action smoothing</h3>", sm.to_html(index=False, float_format=lambda v: f"{v:.2f}")]
        md += ["### Action smoothing", "", sm.to_markdown(index=False, floatfmt=".2f"), ""]
    name = next(iter(designs["poses"]))
    poses = pd.DataFrame(designs["poses"][name])
    parts += [f"<h2>Motor poses of the {html.escape(name)} design</h2>", poses.to_html(index=False),
              f"<p>xi = {html.escape(json.dumps([round(v, 4) for v in designs['optimized_xi']]))}; baselines matched to a mean arm length of "
              f"{designs['matched_arm_length_m']:.4f} m</p>"]
    md += [f"## Motor poses of the {name} design", "", poses.to_markdown(index=False), ""]
    parts.append("<h2>Figures</h2>")
    for f in figures:
        parts.append(_img(f))
        md.append(f"![{f.stem}](figures/{f.name})")
    cfg = compare_dir / "compare_config.yaml"
    if cfg.exists():
        parts += ["<h2>Configuration</h2>", f"<pre>{html.escape(cfg.read_text())}</pre>"]
        md += ["", "## Configuration", "", "```yaml", cfg.read_text(), "```"]
    out_dir.mkdir(parents=True, exist_ok=True)
    page = out_dir / "report.html"
    page.write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{CSS}</style></head>"
                    f"<body>{''.join(parts)}</body></html>")
    text = out_dir / "report.md"
    text.write_text("\n".join(md))
    return page, text
