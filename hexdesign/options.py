"""One option of a config group (`design=planar`, `task=task_b`, `ppo=smooth`) as its dataclass.

The library looks options up by name (a comparison's baselines and tasks, a study's reference design,
a benchmark's designs): composed alone from the group, through the running app's Hydra (its search
path holds the user's config directories) or, called from plain Python, through the packaged configs.
"""

from __future__ import annotations

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

import hexdesign.config  # noqa: F401  (the schemas the option files extend)

# The config tree ships inside the package (hexdesign/conf), so a checkout, an editable install and a
# wheel all find it the same way; users add their own directories through Hydra's search path.
CONF_MODULE = "hexdesign.conf"
CONFIG_PATH = f"pkg://{CONF_MODULE}"  # the apps' config_path


def load_option(group: str, name: str, overrides=()):
    """The dataclass of `group=name`, with `overrides` ("field=value") of that group applied."""
    ov = [f"+{group}={name}", *(f"{group}.{o}" for o in overrides)]
    if GlobalHydra.instance().is_initialized():
        return OmegaConf.to_object(compose(overrides=ov)[group])
    with initialize_config_module(config_module=CONF_MODULE, version_base="1.3"):
        return OmegaConf.to_object(compose(overrides=ov)[group])
