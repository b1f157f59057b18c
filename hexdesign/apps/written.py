"""The last lines of every app: each file it wrote, so a user knows where to look."""

from __future__ import annotations

from pathlib import Path

# Hydra's own bookkeeping in every run directory, not the app's output
HYDRA_FILES = {".hydra"}


def written_files(out: Path, depth: int = 2) -> list[str]:
    """Files under `out` (relative), down to `depth` levels; deeper folders as 'dir/ (n files)'."""
    out = Path(out)
    lines = []

    def walk(d: Path, level: int):
        for p in sorted(d.iterdir()):
            if p.name in HYDRA_FILES or p.name.startswith(".") or (p.suffix == ".log" and d == out):
                continue
            if p.is_dir():
                if level < depth:
                    walk(p, level + 1)
                else:
                    n = sum(1 for f in p.rglob("*") if f.is_file())
                    lines.append(f"{p.relative_to(out)}/ ({n} files)")
            else:
                lines.append(str(p.relative_to(out)))

    if out.is_dir():
        walk(out, 1)
    return lines


def print_written(out: Path, extra=()) -> None:
    """`wrote <out>/:` then one file a line; `extra` names files written elsewhere (a study's storage)."""
    print(f"wrote {out}/:")
    for line in written_files(out):
        print(f"  {line}")
    for e in extra:
        print(f"  {e}")
