"""One option of a config group (`design=planar`, `task=task_b`, `ppo=smooth`) as its dataclass.

The library looks options up by name (a comparison's baselines and tasks, a study's reference design,
a benchmark's designs): composed alone from the group, through the running app's Hydra (its search
path holds the user's config directories) or, called from plain Python, through the packaged configs.
"""

from __future__ import annotations

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, OmegaConf

from hexdesign.config import register_schemas

# Every schema in Hydra's ConfigStore before anything composes (the apps, app_config and load_option all come
# through here). Not at the end of hexdesign.config: the app schemas' modules import it, whichever loads first.
register_schemas()

# The config tree ships inside the package (hexdesign/conf), so a checkout, an editable install and a
# wheel all find it the same way; users add their own directories through Hydra's search path.
CONF_MODULE = "hexdesign.conf"
CONFIG_PATH = f"pkg://{CONF_MODULE}"  # the apps' config_path


def load_option(group: str, name: str, overrides=()):
    """The dataclass of `group=name`, with `overrides` ("field=value") of that group applied; an option a run would
    refuse (a mistake in its file, no schema or another group's) is the same ConfigError here (a comparison's
    baselines and tasks, a study's reference design are looked up by name)."""
    from hydra.errors import ConfigCompositionException

    from hexdesign.checked_config import check_option_schema, composition_refusal

    ov = [f"+{group}={name}", *(f"{group}.{o}" for o in overrides)]

    def load():
        try:
            value = OmegaConf.to_object(compose(overrides=ov)[group])
        except ConfigCompositionException as e:
            err = composition_refusal(e)
            if err is None:
                raise
            raise err from None
        check_option_schema(group, value, name)
        return value

    if GlobalHydra.instance().is_initialized():
        return load()
    with initialize_config_module(config_module=CONF_MODULE, version_base="1.3"):
        return load()


def app_option(config_name: str, group: str, name: str):
    """Option `name` of `group` as the app `config_name` composes it, unchecked, as its dataclass; None where the group
    has no such option. A `_global_` preset (evaluation=smoke overrides task and ppo) composes only inside an app's
    config, where load_option's group alone cannot place it."""
    def load():
        if name not in GlobalHydra.instance().config_loader().get_group_options(group):
            return None
        return OmegaConf.to_object(compose(config_name, overrides=[f"{group}={name}"])[group])

    if GlobalHydra.instance().is_initialized():
        return load()
    with initialize_config_module(config_module=CONF_MODULE, version_base="1.3"):
        return load()


def option_names(group: str) -> list[str]:
    """The options of `group` (packaged and the user's directories), to check names before any work."""
    def names() -> list[str]:
        return sorted(GlobalHydra.instance().config_loader().get_group_options(group))

    if GlobalHydra.instance().is_initialized():
        return names()
    with initialize_config_module(config_module=CONF_MODULE, version_base="1.3"):
        return names()


def app_groups(config_name: str) -> list[str]:
    """The config groups an app chooses an option of (its primary config's defaults list)."""
    from importlib import resources

    primary = OmegaConf.load(resources.files("hexdesign.conf").joinpath(f"{config_name}.yaml"))
    return [str(k) for d in primary.get("defaults", []) if isinstance(d, DictConfig) for k in d if not str(k).startswith("override")]
