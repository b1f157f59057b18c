"""docs/diagnostics/fidelity.py (issue 17's GPU fidelity measurement) on a tiny CPU protocol: every
design's result is appended as it is measured, a rerun resumes (evaluates nothing twice), and the
report gives Spearman's rho and each fidelity's spread over seed sets."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(out, *extra):
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'plugins'}", "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, str(ROOT / "docs/diagnostics/fidelity.py"), "--out", str(out), "--tiny", "--random", "1",
                           "--seed-sets", "2", "--batch", "5", "--fidelities", "800,paper", *extra],
                          capture_output=True, text=True, env=env, timeout=600, cwd=ROOT)


def test_fidelity_script_appends_resumes_and_reports(tmp_path):
    first = run(tmp_path)
    assert first.returncode == 0, first.stderr[-2000:]
    rows = [json.loads(x) for x in (tmp_path / "fidelity.jsonl").read_text().splitlines()]
    assert len(rows) == 5 * 2 * 2  # 4 baselines + 1 random design, 2 fidelities, 2 seed sets
    assert len({(r["design"], r["fidelity"], r["seed_set"]) for r in rows}) == len(rows) and all(r["hover_feasible"] for r in rows)
    again = run(tmp_path)
    assert again.returncode == 0 and "seed set 0," not in again.stdout  # all done: nothing trained again
    assert len((tmp_path / "fidelity.jsonl").read_text().splitlines()) == len(rows)
    table = (tmp_path / "fidelity.md").read_text()
    assert "Spearman" in table and "| 800 | 5 |" in table and "| paper | 5 |" in table
    bad = run(tmp_path, "--fidelities", "800,slow")
    assert bad.returncode == 2 and bad.stderr.strip().startswith("error: --fidelities")
