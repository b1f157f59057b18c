"""One option of a config group (`design=planar`, `task=task_b`, `ppo=smooth`) as its dataclass.

The library looks options up by name (a comparison's baselines and tasks, a study's reference design,
a benchmark's designs): composed alone from the group, through the running app's Hydra (its search
path holds the user's config directories) or, called from plain Python, through the packaged configs.
"""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

import hexdesign.config  # noqa: F401  (the schemas the option files extend)

# An absolute path: Hydra resolves a relative config_path against the module (not the file) when an
# app starts as a console script, and conf/ sits beside the package, not inside it.
CONF_DIR = str(Path(__file__).resolve().parents[1] / "conf")


def load_option(group: str, name: str, overrides=()):
    """The dataclass of `group=name`, with `overrides` ("field=value") of that group applied."""
    ov = [f"+{group}={name}", *(f"{group}.{o}" for o in overrides)]
    if GlobalHydra.instance().is_initialized():
        return OmegaConf.to_object(compose(overrides=ov)[group])
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        return OmegaConf.to_object(compose(overrides=ov)[group])
