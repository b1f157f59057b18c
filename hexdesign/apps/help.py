"""`--help` of every app: its own page (hexdesign/conf/<app>.yaml, hydra.help.template) listing the options of
the groups it uses, read from the config search path so a new YAML file (or a user's config
directory) shows up, and Hydra's structured-config schemas (`*_schema`) never do."""

from __future__ import annotations

from importlib import resources

from omegaconf import OmegaConf


def group_options(group: str) -> list[str]:
    """The options a user may pick in `group` (schemas left out)."""
    names: set[str] = set()
    try:
        from hydra.core.global_hydra import GlobalHydra

        if GlobalHydra.instance().is_initialized():
            names = set(GlobalHydra.instance().config_loader().get_group_options(group))
    except Exception:  # noqa: BLE001 - help must render even where Hydra's loader is not at hand
        names = set()
    if not names:
        folder = resources.files("hexdesign.conf").joinpath(group)
        names = {p.name.removesuffix(".yaml") for p in folder.iterdir() if p.name.endswith(".yaml")} if folder.is_dir() else set()
    return sorted(n for n in names if not n.endswith("_schema"))


def _options_line(group: str) -> str:
    return ", ".join(group_options(group))


if not OmegaConf.has_resolver("hexdesign_options"):
    OmegaConf.register_new_resolver("hexdesign_options", _options_line)
