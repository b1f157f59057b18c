"""Result files: each written whole or not at all (a temporary file beside it, renamed over it), a write the machine
refuses as one WriteFailedError naming the file, and the list of what a run wrote (the last lines of every app)."""

from __future__ import annotations

import errno
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from hexdesign.errors import WriteFailedError


def write_summary(out: Path, summary: dict) -> Path:
    """An app's `summary.json` in `out`, with the package set that produced it (`software`, hexdesign/provenance.py)
    unless the summary names it already: every app's result says what made it."""
    from hexdesign import provenance

    return write_json(Path(out) / "summary.json", {**summary, "software": summary.get("software") or provenance.software()})


def write_json(path: Path, data) -> Path:
    """Write via a temporary file and rename, so a reader never sees half a file."""
    with atomic_write(path) as tmp, open(tmp, "w") as f:
        json.dump(data, f, indent=2, default=_jsonable)
    return Path(path)


@contextmanager
def atomic_write(path: Path):
    """Yields a temporary path beside `path` (hidden, same suffix: matplotlib and pandas read the format from it) to
    write into, renamed over `path` when the block ends. On any failure the temporary is removed, so neither half a
    file nor a stray temporary stays behind, and an OSError (a full disk, a file size limit, a read-only or vanished
    folder; also under torch's or PIL's own errors) becomes a WriteFailedError naming `path`, not the temporary."""
    path = Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; the file gets the mode open() would give it
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException as e:  # a value JSON cannot hold, Ctrl-C, a refused write: no half-written file stays behind
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        cause = os_error(e) if isinstance(e, Exception) else None  # Ctrl-C stays Ctrl-C
        if cause is None or isinstance(e, WriteFailedError):
            raise
        raise WriteFailedError(path, cause) from e


# errno of a write the machine refused, whatever wrote it: a full disk or quota, a file size limit, a read-only mount
REFUSED_WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS})


def machine_refused_write(e: BaseException) -> bool:
    """`e` is a write the machine refused (a WriteFailedError of atomic_write, or an OSError of REFUSED_WRITE_ERRNOS):
    the machine's failure, not a design's. Other OSErrors (a plugin objective's lost connection, a file it may not
    read) stay the design's failure, as any other exception."""
    return isinstance(e, WriteFailedError) or (isinstance(e, OSError) and e.errno in REFUSED_WRITE_ERRNOS)


def os_error(e: BaseException | None) -> OSError | None:
    """The OSError behind `e`: itself, or the one a library's own error was raised from or while handling (torch.save
    reports a refused write as `RuntimeError: unexpected pos`, PIL as an AttributeError over it)."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, OSError):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return None


# SQLite's words for a write the machine refused (full disk or `ulimit -f`, a read-only or vanished file or folder)
SQLITE_WRITE_FAILURES = ("disk I/O error", "database or disk is full", "attempt to write a readonly database",
                         "unable to open database file")


def refused_write(e: BaseException) -> str | None:
    """`e` in a few words when it is a write the machine refused: an OSError (a WriteFailedError names its file), or
    SQLite's error under optuna's, SQLAlchemy's or MLflow's own (optuna's says only "an exception is raised during the
    commit ... e.g. exceeding max length"); None for anything else."""
    if isinstance(e, OSError):
        return str(e) if isinstance(e, WriteFailedError) or not e.filename else f"{e.filename}: {e.strerror}"
    seen = set()
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if type(e).__module__ == "sqlite3" and str(e).startswith(SQLITE_WRITE_FAILURES):
            return str(e)
        e = e.__cause__ or e.__context__
    return None


def write_text(path: Path, text: str) -> Path:
    """Path.write_text, whole or not at all."""
    with atomic_write(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_csv(frame, path: Path) -> Path:
    """A pandas frame as CSV (no index), whole or not at all."""
    with atomic_write(path) as tmp:
        frame.to_csv(tmp, index=False)
    return Path(path)


def save_figure(fig, path: Path, **kw) -> Path:
    """matplotlib's savefig, whole or not at all (PIL leaves a cut PNG where a write fails)."""
    path = Path(path)
    with atomic_write(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or None, **kw)
    return path


def save_torch(obj, path: Path) -> Path:
    """torch.save, whole or not at all (a policy cut short would load as a zip error, or not at all). Through a file
    object: torch names the archive's records after a path's file name, which would be the temporary's."""
    import torch

    with atomic_write(path) as tmp, open(tmp, "wb") as f:
        torch.save(obj, f)
    return Path(path)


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


def _jsonable(x):
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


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
