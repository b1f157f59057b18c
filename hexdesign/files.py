"""Result files: JSON written whole or not at all, and the list of what a run wrote (the last lines of every app)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path


def write_summary(out: Path, summary: dict) -> Path:
    """An app's `summary.json` in `out`, with the package set that produced it (`software`, hexdesign/provenance.py)
    unless the summary names it already: every app's result says what made it."""
    from hexdesign import provenance

    return write_json(Path(out) / "summary.json", {**summary, "software": summary.get("software") or provenance.software()})


def write_json(path: Path, data) -> Path:
    """Write via a temporary file and rename, so a reader never sees half a file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; the file gets the mode open() would give it
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2, default=_jsonable)
        os.replace(tmp, path)
    except BaseException:  # a value JSON cannot hold, Ctrl-C: no half-written temporary file stays behind
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def check_local_file(path: str, field: str = "data") -> Path:
    """A readable local file: no URL (pandas would fetch it), no directory."""
    from hexdesign.errors import ConfigError

    if "://" in str(path) or str(path).split(":", 1)[0] in ("http", "https", "ftp", "s3", "gs"):
        raise ConfigError(field, f"{path} is a URL: give a local file (download it first)")
    p = Path(path)
    if p.is_dir():
        raise ConfigError(field, f"{path} is a directory, not a CSV file")
    if not p.exists():
        raise ConfigError(field, f"no such file: {path}")
    return p


def check_policy_file(source: str, field: str) -> bool:
    """A policy given as a file (`.pt`, or a path with '/'; anything else is an MLflow run id): refused when it is not
    there, before the run as by `--help` (no torch needed). True when `source` names a file."""
    from hexdesign.errors import ConfigError

    if Path(source).is_dir():
        raise ConfigError(field, f"{source} is a folder, not a policy file (give the policy.pt in it)")
    if Path(source).exists():
        return True
    if Path(source).suffix == ".pt" or "/" in source:
        raise ConfigError(field, f"no such policy file: {source}")
    return False


def check_creatable(path: Path, field: str) -> None:
    """`path` is a writable folder, or can be created: its nearest existing ancestor is a folder we may write in.
    Checked before anything runs, so a bad location is a one-line error naming `field`, not a traceback later."""
    from hexdesign.errors import ConfigError

    path = Path(os.path.abspath(path))
    if path.exists():
        if not path.is_dir():
            raise ConfigError(field, f"{path} is a file, not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise ConfigError(field, f"cannot write in {path}")
        return
    parent = next(p for p in path.parents if p.exists())
    if not parent.is_dir():
        raise ConfigError(field, f"cannot create {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(field, f"cannot create {path}: {parent} is not writable")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _jsonable(x):
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


# Hydra's own bookkeeping in every run directory, not the app's output
HYDRA_FILES = {".hydra"}


def written_files(out: Path, depth: int = 2, since: float | None = None, before: bool = False) -> list[str]:
    """Files under `out` (relative), down to `depth` levels; deeper folders as 'dir/ (n files)'. With `since` (a
    time.time()), only those modified from then on, or with `before` only the older ones."""
    out = Path(out)
    lines = []

    def wanted(f: Path) -> bool:
        return since is None or (f.stat().st_mtime < since) == before

    def walk(d: Path, level: int):
        for p in sorted(d.iterdir()):
            if p.name in HYDRA_FILES or p.name.startswith(".") or (p.suffix == ".log" and d == out):
                continue
            if p.is_dir():
                if level < depth:
                    walk(p, level + 1)
                else:
                    n = sum(1 for f in p.rglob("*") if f.is_file() and wanted(f))
                    if n or since is None:
                        lines.append(f"{p.relative_to(out)}/ ({n} files)")
            elif wanted(p):
                lines.append(str(p.relative_to(out)))

    if out.is_dir():
        walk(out, 1)
    return lines


def run_started(out: Path) -> float | None:
    """When this run began in `out`: Hydra writes .hydra/config.yaml at each run's start (None: not a Hydra run)."""
    config = Path(out) / ".hydra" / "config.yaml"
    return config.stat().st_mtime - 1.0 if config.exists() else None  # a second's slack: file systems round times


def print_written(out: Path, extra=()) -> None:
    """`wrote <out>/:` then one file a line; `extra` names files written elsewhere (a study's storage). Files an
    earlier run left in the folder (a resumed run's checkpoints, another run's results) are named apart, never as
    this run's."""
    since = run_started(out)
    print(f"wrote {out}/:")
    for line in written_files(out, since=since):
        print(f"  {line}")
    for e in extra:
        print(f"  {e}")
    older = written_files(out, since=since, before=True) if since is not None else []
    if older:
        shown = ", ".join(older[:6]) + (f" and {len(older) - 6} more" if len(older) > 6 else "")
        print(f"  (left there by an earlier run in this folder, not written now: {shown})")
