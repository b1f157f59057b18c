"""Print the override set of the `learn` run folder whose seeds did best (median final task performance).

Used by `docs/gpu_session.sh best`: each folder holds summary.json and the overrides.txt the learn stage
wrote. Exits 1 when no folder has a seed above 0 (nothing learned: the paper protocol would measure hovering).
"""

import json
import statistics
import sys
from pathlib import Path


def score(folder: Path) -> tuple[float, float]:
    seeds = json.loads((folder / "summary.json").read_text())["seeds"]
    finals = [s["task_performance"][-1] for s in seeds]
    return statistics.median(finals), max(finals)


def main(folders: list[str]) -> int:
    scored = []
    for f in map(Path, folders):
        if (f / "summary.json").exists() and (f / "overrides.txt").exists():
            med, best = score(f)
            print(f"{f}: median {med:.2f}, best {best:.2f}: {(f / 'overrides.txt').read_text().strip()}", file=sys.stderr)
            scored.append((med, best, (f / "overrides.txt").read_text().strip()))
    if not scored or max(s[1] for s in scored) <= 0:
        print("no learn run has a seed above task performance 0", file=sys.stderr)
        return 1
    print(max(scored)[2])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
