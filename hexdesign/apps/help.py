"""`--help` of every app: its own page (hexdesign/conf/<app>.yaml, hydra.help.template) listing the options of
the groups it uses, read from the config search path so a new YAML file (or a user's config
directory) shows up, and Hydra's structured-config schemas (`*_schema`) never do."""

from __future__ import annotations

import functools
import sys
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


def render_help(config_name: str, overrides: list[str], check: bool = False) -> str:
    """The app's `--help` page (hydra.help.template) composed with the overrides given next to `--help`.
    Hydra's own `--help` renders the same template but first lists every config group of the search path
    for variables the pages do not use ($APP_CONFIG_GROUPS), deep-copying the config store ~170 times (5 s)."""
    import string

    from hydra import compose, initialize_config_module

    with initialize_config_module("hexdesign.conf", version_base="1.3"):
        cfg = compose(config_name, overrides=overrides, return_hydra_config=True)
        page = string.Template(str(cfg.hydra.help.template)).safe_substitute() + chosen_options(overrides)
        if check and overrides:  # the settings given next to --help, checked as a run would check them (but for the
            from hexdesign.checked_config import checked_config  # devices, and fields the page says to give)
            from hexdesign.errors import ConfigError, MissingSettingError

            try:
                checked_config(cfg, devices=False)
            except MissingSettingError:
                pass
            except ConfigError as e:
                raise HelpSettingError(page, e) from None
        return page


def chosen_options(overrides: list[str]) -> str:
    """What each `group=option` given with --help chose, in the first sentence of its YAML file's comment (a
    preset's page is otherwise the app's own): "experiment=paper_task_b: The paper's study for task B on a GPU: ...".
    Options from a user's config directory have no file here and are left out."""
    lines = []
    for arg in overrides:
        group, eq, option = arg.partition("=")
        if not eq or "." in group or group.startswith(("+", "~", "hydra")) or "," in option:
            continue
        f = resources.files("hexdesign.conf").joinpath(group, f"{option}.yaml")
        if not f.is_file():
            continue
        comment = []
        for line in f.read_text().splitlines():
            if not line.startswith("#"):
                break
            if not line.startswith("# @package"):
                comment.append(line.lstrip("# ").strip())
        text = " ".join(comment)
        if text:
            first = text.split(". ")[0].rstrip(".") + "."
            lines.append(f"  {group}={option}: {first}")
    return "\n".join(["", "", "Chosen here:", *lines]) if lines else ""


class HelpSettingError(Exception):
    """Overrides given with --help that compose but would be refused: the page, then why."""

    def __init__(self, page: str, error: Exception):
        super().__init__(str(error))
        self.page = page


def fast_help(config_name: str):
    """Decorate an app's Hydra main: `<app> --help [overrides]` prints render_help's page and exits 0; any
    other command line (and `--hydra-help`) goes to Hydra as before. Overrides that do not compose (`design=nosuch
    --help`) give the page without them, then one line saying why, and exit code 2 (Hydra's own `--help` fails there
    with a traceback)."""

    def decorate(hydra_main):
        @functools.wraps(hydra_main)
        def main(*args, **kwargs):
            argv = sys.argv[1:]
            if args or kwargs or not ({"--help", "-h"} & set(argv)) or "--hydra-help" in argv:
                return hydra_main(*args, **kwargs)
            overrides = [a for a in argv if not a.startswith("-")]
            try:
                page = render_help(config_name, overrides, check=True)
            except HelpSettingError as e:  # composes, but a run would refuse it: the page with them, then why, exit 2
                print(e.page)
                print(f"error: {e}", file=sys.stderr)
                sys.exit(2)
            except Exception as e:  # noqa: BLE001 - an override that does not compose: the plain page, then why, exit 2
                try:
                    page = render_help(config_name, [])
                except Exception:  # noqa: BLE001 - Hydra renders (or refuses) it with its own messages
                    return hydra_main(*args, **kwargs)
                print(page)
                from hexdesign.checked_config import mistyped_override, unknown_override

                known = unknown_override(e, config_name) or mistyped_override(e)  # the line a run would print
                reason = " ".join(str(e).split()).split(" Config search path")[0][:300] or type(e).__name__
                print(f"error: {known}" if known else f"error: {' '.join(overrides)}: {reason}", file=sys.stderr)
                sys.exit(2)
            print(page)
            sys.exit(0)

        return main

    return decorate
