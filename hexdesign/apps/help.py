"""`--help` of every app: its own page (hexdesign/conf/<app>.yaml, hydra.help.template) listing the options of
the groups it uses, read from the config search path so a new YAML file (or a user's config
directory) shows up, and Hydra's structured-config schemas (`*_schema`) never do."""

from __future__ import annotations

import functools
import os
import sys
from importlib import resources
from pathlib import Path

from omegaconf import OmegaConf

_USER_DIRS: list[Path] = []  # a page's `--config-dir` and `hydra.searchpath` folders, while render_help composes it


def group_options(group: str) -> list[str]:
    """The options a user may pick in `group` (schemas left out), the user's config folders' included."""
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
    names |= {p.stem for d in _USER_DIRS if (d / group).is_dir() for p in (d / group).glob("*.yaml")}
    return sorted(n for n in names if not n.endswith("_schema"))


def _options_line(group: str) -> str:
    return ", ".join(group_options(group))


def _stage_kinds_line() -> str:
    from hexdesign.optimize.stages import STAGE_KINDS

    return ", ".join(STAGE_KINDS.names())


if not OmegaConf.has_resolver("hexdesign_options"):
    OmegaConf.register_new_resolver("hexdesign_options", _options_line)
if not OmegaConf.has_resolver("hexdesign_stage_kinds"):
    OmegaConf.register_new_resolver("hexdesign_stage_kinds", _stage_kinds_line)


def user_config_dirs(overrides: list[str], config_dir: str | None) -> tuple[list[str], list[Path]]:
    """The overrides with `--config-dir`'s folder joined to `hydra.searchpath` (as Hydra's run puts it first), and the
    local folders of that search path, for the page's option lists and comments."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from hexdesign.errors import ConfigError

    given = next((o for o in overrides if o.lstrip("+").startswith("hydra.searchpath=")), None)
    paths = list(OverridesParser.create().parse_override(given).value() or []) if given else []
    if config_dir is not None:
        folder = os.path.abspath(config_dir)
        if not os.path.isdir(folder):
            raise ConfigError("--config-dir", f"'{folder}' is not a folder")
        paths.insert(0, f"file://{folder}")
    if not paths:
        return overrides, []
    rest = [o for o in overrides if o is not given]
    return [*rest, f"hydra.searchpath=[{','.join(paths)}]"], [Path(str(p).removeprefix("file://")) for p in paths if "://" not in str(p)
                                                               or str(p).startswith("file://")]  # a bare path is a folder too


def render_help(config_name: str, overrides: list[str], check: bool = False, config_dir: str | None = None) -> str:
    """The app's `--help` page (hydra.help.template) composed with the overrides given next to `--help` (and the
    user's `--config-dir`). Hydra's own `--help` renders the same template but first lists every config group of the
    search path for variables the pages do not use ($APP_CONFIG_GROUPS), deep-copying the config store ~170 times (5 s)."""
    import string

    from hydra import compose, initialize_config_module

    overrides, _USER_DIRS[:] = user_config_dirs(overrides, config_dir)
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
    An option the package lacks comes from the user's config folders (`--config-dir`, `hydra.searchpath`), as in the
    composition (Hydra searches the package first: a lab file of a shipped option's name is not the one used)."""
    lines = []
    for arg in overrides:
        group, eq, option = arg.partition("=")
        if not eq or "." in group or group.startswith(("+", "~", "hydra")) or "," in option:
            continue
        f = resources.files("hexdesign.conf").joinpath(group, f"{option}.yaml")  # the package's first, as Hydra searches
        if not f.is_file():
            f = next((d / group / f"{option}.yaml" for d in _USER_DIRS if (d / group / f"{option}.yaml").is_file()), f)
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
        self.page, self.error = page, error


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
            config_dir, argv = config_dir_of(argv)
            if any(a.split("=")[0] in _VALUED_FLAGS for a in argv):  # another primary config, --cfg ...: Hydra's own help
                return hydra_main(*args, **kwargs)
            overrides = [a for a in argv if not a.startswith("-")]
            if {"-m", "--multirun"} & set(argv):  # a sweep's page: each job's is the app's; the swept values are left out
                overrides = [a for a in overrides if not _swept(a)]
            try:
                page = render_help(config_name, overrides, check=True, config_dir=config_dir)
            except HelpSettingError as e:  # composes, but a run would refuse it: the page with them, then why, exit 2
                print(e.page)
                print(f"error: {e}", file=sys.stderr)
                sys.exit(2)
            except Exception as e:  # noqa: BLE001 - an override that does not compose: the plain page, then why, exit 2
                if getattr(e, "field", None) == "--config-dir":
                    print(f"error: {e}", file=sys.stderr)
                    sys.exit(2)
                try:
                    page = render_help(config_name, [], config_dir=config_dir)
                except Exception:  # noqa: BLE001 - Hydra renders (or refuses) it with its own messages
                    return hydra_main(*args, **kwargs)
                print(page)
                from hexdesign.checked_config import composition_refusal

                known = composition_refusal(e, config_name)  # the line a run would print
                reason = " ".join(str(e).split()).split(" Config search path")[0][:300] or type(e).__name__
                print(f"error: {known}" if known else f"error: {' '.join(overrides)}: {reason}", file=sys.stderr)
                sys.exit(2)
            if {"-m", "--multirun"} & set(argv):
                refused = refused_sweep_job(config_name, [a for a in argv if not a.startswith("-")], config_dir)
                if refused:  # the page of the values every job shares, then the line the sweep would stop with
                    print(page)
                    print(f"error: {refused}", file=sys.stderr)
                    sys.exit(2)
            print(page)
            sys.exit(0)

        return main

    return decorate


_VALUED_FLAGS = {"--config-path", "-cp", "--config-name", "-cn", "--cfg", "-c", "--package", "-p", "--info", "--experimental-rerun"}


def config_dir_of(argv: list[str]) -> tuple[str | None, list[str]]:
    """Hydra's `--config-dir DIR` (`-cd DIR`, `--config-dir=DIR`) taken out of the command line: its folder, the rest."""
    rest, folder, i = [], None, 0
    while i < len(argv):
        flag, eq, value = argv[i].partition("=")
        if flag in ("--config-dir", "-cd"):
            folder = value if eq else (argv[i + 1] if i + 1 < len(argv) else "")
            i += 1 if eq else 2
            continue
        rest.append(argv[i])
        i += 1
    return folder, rest


def refused_sweep_job(config_name: str, overrides: list[str], config_dir: str | None, most: int = 50) -> str | None:
    """`-m design=planr,franchi --help`: the refusal a run of the sweep would stop with, for its first job that a run
    refuses (the page itself leaves the swept values out). Discrete sweeps of the command line, up to `most` jobs."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from hexdesign.apps.common import which_jobs
    from hexdesign.checked_config import composition_refusal
    from hexdesign.errors import ConfigError

    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except Exception:  # noqa: BLE001 - not overrides Hydra reads: the run says so
        return None
    if not any(o.is_sweep_override() for o in parsed) or any(o.is_sweep_override() and not o.is_discrete_sweep() for o in parsed):
        return None
    jobs = [list(job) for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]
    for i, job in enumerate(jobs[:most]):
        try:
            render_help(config_name, job, check=True, config_dir=config_dir)
        except HelpSettingError as e:
            refused = e.error
        except Exception as e:  # noqa: BLE001 - does not compose: the line a run prints, where it is the user's
            refused = composition_refusal(e, config_name, job)
            if refused is None:
                refused = ConfigError(" ".join(job), " ".join(str(e).split()).split(" Config search path")[0][:300])
        else:
            continue
        return f"{refused}{which_jobs(refused, i, jobs)}"
    return None


def _swept(override: str) -> bool:
    """`design=planar,franchi` (or a sweep function): a value of a sweep, not of one run."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        return OverridesParser.create().parse_override(override).is_sweep_override()
    except Exception:  # noqa: BLE001 - not an override Hydra reads: kept, and refused as a run would refuse it
        return False
