"""What every Hydra entry point shares: the checked config, error reporting, the run directory, atomic JSON output.

Bad input is refused before anything is written. `RefuseBadInput` (a Hydra callback every app's config
names) runs `load_config` on the composed config before Hydra creates the run directory; a refusal
found later inside an app (a damaged storage, an unreadable log) removes what Hydra created for the run
(its .hydra/ files, the log, the folders that did not exist before), so a refused run leaves nothing.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import json
import os
import sys
import tempfile
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict

import hexdesign.apps.help  # noqa: F401  (the resolver the apps' --help pages use)
from hexdesign.errors import ConfigError, NonFiniteError
from hexdesign.validation import join, validate_tree

# The config tree ships inside the package (hexdesign/conf), so a checkout, an editable install and a
# wheel all find it the same way; users add their own directories through Hydra's search path.
CONFIG_PATH = "pkg://hexdesign.conf"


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


def refuse_unknown_keys(node, prefix: str = "") -> None:
    """Refuse keys a schema does not have (added with `+`): OmegaConf.to_object would keep them silently."""
    if isinstance(node, ListConfig):
        if not node._is_none() and not node._is_missing():
            for i in range(len(node)):
                refuse_unknown_keys(node._get_node(i), f"{prefix}[{i}]")
        return
    if not isinstance(node, DictConfig) or node._is_none() or node._is_missing():
        return
    schema = node._metadata.object_type
    known = {f.name for f in dataclasses.fields(schema)} if dataclasses.is_dataclass(schema) else None
    for key in node.keys():
        if not prefix and key == "hydra":
            continue
        path = join(prefix, str(key))
        if known is not None and key not in known:
            near = difflib.get_close_matches(str(key), sorted(known), n=1)
            raise ConfigError(path, f"no such setting{f' (did you mean {join(prefix, near[0])}?)' if near else ''}: "
                                    f"{schema.__name__} has {', '.join(sorted(known))}")
        refuse_unknown_keys(node._get_node(key), path)


def device_fields(node, prefix: str = ""):
    """(dotted field, value) of every `device` setting in a tree of dataclasses."""
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        for f in dataclasses.fields(node):
            v, path = getattr(node, f.name), join(prefix, f.name)
            if f.name == "device" and isinstance(v, str):
                yield path, v
            else:
                yield from device_fields(v, path)
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from device_fields(v, join(prefix, str(k)))


def load_config(dcfg: DictConfig):
    """The app's config as dataclasses, refused (ConfigError) before any work: unknown keys, every device
    it names (can this machine run on it?), then every schema's own validate(). (The schemas live in the
    group schema/, so Hydra itself refuses a schema chosen as a design and never offers one.)"""
    from hexdesign.sim.devices import check_device

    refuse_unknown_keys(dcfg)
    node = dcfg
    if "hydra" in dcfg:
        node = dcfg.copy()
        with open_dict(node):
            del node["hydra"]
    cfg = OmegaConf.to_object(node)
    for path, device in device_fields(cfg):  # first: nothing else matters on a machine that cannot run
        check_device(path, device)
    validate_tree(cfg)
    return cfg


# directories of this run's hydra.run.dir that did not exist before Hydra made it (RefuseBadInput records them)
_CREATED_BY_RUN: list[Path] = []
HYDRA_FILES = (".hydra/config.yaml", ".hydra/hydra.yaml", ".hydra/overrides.yaml")


class RefuseBadInput(Callback):
    """Hydra callback: check the composed config before Hydra creates the run directory (single runs; a
    multirun's jobs are checked by their app's load_config in the job itself)."""

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        run = Path(os.path.abspath(str(OmegaConf.select(config, "hydra.run.dir"))))
        _CREATED_BY_RUN[:] = [p for p in [run, *run.parents] if not p.exists()]
        try:
            load_config(config)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)


def remove_hydra_files(run: Path | None) -> None:
    """Undo what Hydra wrote for a refused run: its own files, then the folders this run created while empty.
    Files the app wrote stay (and so does their folder): this only removes what Hydra made."""
    if run is None or not _CREATED_BY_RUN or Path(os.path.abspath(run)) != _CREATED_BY_RUN[0]:
        return
    from hydra.core.hydra_config import HydraConfig

    names = [*HYDRA_FILES, f"{HydraConfig.get().job.name}.log"]
    for name in names:
        (run / name).unlink(missing_ok=True)
    for d in [run / ".hydra", *_CREATED_BY_RUN]:
        try:
            d.rmdir()
        except FileNotFoundError:
            continue
        except OSError:  # not empty: the app wrote something, or the folder holds other runs
            return


def user_errors_exit(fn):
    """Turn a ConfigError into one line on stderr and exit code 2 (no traceback), leaving no run folder behind;
    an evaluation that went non-finite into one line and exit code 1 (and no result files)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            remove_hydra_files(_current_run_dir())
            sys.exit(2)
        except NonFiniteError as e:  # the run was valid but failed: its log stays, no result is written
            print(f"error: {e}", file=sys.stderr)
            sys.exit(1)

    return wrapper


def _current_run_dir() -> Path | None:
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return None
    return Path(HydraConfig.get().runtime.output_dir)
