"""What every Hydra entry point shares: error reporting, the run directory, atomic JSON output."""

from __future__ import annotations

import functools
import json
import os
import sys
import tempfile
from pathlib import Path

import hexdesign.apps.help  # noqa: F401  (the resolver the apps' --help pages use)
from hexdesign.errors import ConfigError

# An absolute path: Hydra resolves a relative config_path against the module (not the file) when an
# app starts as a console script, and conf/ sits beside the package, not inside it.
CONF_DIR = str(Path(__file__).resolve().parents[2] / "conf")


def run_dir() -> Path:
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir)


def write_json(path: Path, data) -> Path:
    """Write via a temporary file and rename, so a reader never sees half a file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; the file gets the mode open() would give it
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=2, default=_jsonable)
    os.replace(tmp, path)
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _jsonable(x):
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


def user_errors_exit(fn):
    """Turn a ConfigError into one line on stderr and exit code 2 (no traceback)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)

    return wrapper
