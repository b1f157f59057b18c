"""What a lab's own tests call: every option of its config folder composed and checked as an app would check it.

A config that no test composes breaks silently (lightning-hydra-template's habit, which tests/test_compose_all.py
keeps for the shipped configs). A plugin's folder gets the same in one line of its own test suite:

    def test_every_option_of_the_lab_composes():
        assert check_every_option(Path(__file__).parents[1] / "conf") == {}
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

# the values an app takes from its command line (??? in its schema), given so that its options can compose
REQUIRED = {"export": ["run=policy.pt"], "fit_motor": ["data=flight_log.csv"], "play": ["policy=policy.pt"]}


def apps() -> list[str]:
    """The apps' primary configs (hexdesign/conf/<app>.yaml)."""
    return sorted(p.name.removesuffix(".yaml") for p in resources.files("hexdesign.conf").iterdir() if p.name.endswith(".yaml"))


def apps_using(group: str) -> list[str]:
    """The apps whose defaults list chooses an option of `group` (the group's schema is the same in every app)."""
    from hexdesign.options import app_groups

    return [app for app in apps() if group in app_groups(app)]


def check_option(app: str, group: str, option: str, config_dirs=()) -> None:
    """Compose `group=option` for `app` (with the folders `config_dirs` on the search path) into the app's dataclasses
    and run every schema's validate(), as a run would before any work (devices left out: a GPU option on a CPU
    machine is no config mistake). Raises ConfigError, or Hydra's error for what it cannot compose."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import ConfigCompositionException

    from hexdesign.checked_config import checked_config, composition_refusal
    from hexdesign.options import CONF_MODULE

    search = [f"hydra.searchpath=[{','.join(f'file://{Path(d).resolve()}' for d in config_dirs)}]"] if config_dirs else []
    overrides = [*REQUIRED.get(app, []), *search, f"{group}={option}"]
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=CONF_MODULE, version_base="1.3"):
        try:
            cfg = compose(app, overrides=overrides, return_hydra_config=True)  # (its choices name the option in a refusal)
        except ConfigCompositionException as e:
            raise composition_refusal(e, app, overrides) or e from None
        checked_config(cfg, devices=False, overrides=overrides)


def check_every_option(config_dir, groups=None) -> dict[str, str]:
    """Every `<config_dir>/<group>/<option>.yaml` checked by `check_option`: {"group=option": "why"} for each that no
    app using its group accepts (an encoding is an optimizer's, a fixed design an evaluation's), the first app's reason;
    empty: all compose. A group no app uses is reported too."""
    config_dir = Path(config_dir)
    failed: dict[str, str] = {}
    for folder in sorted(p for p in config_dir.iterdir() if p.is_dir() and (groups is None or p.name in groups)):
        users = apps_using(folder.name)
        for f in sorted(folder.rglob("*.yaml")):  # an option in a subfolder is chosen as design=variants/wide
            option = f.relative_to(folder).with_suffix("").as_posix()
            name = f"{folder.name}={option}"
            if not users:
                failed[name] = f"no app uses the group '{folder.name}' (the apps' groups: hexdesign.options.app_groups)"
                continue
            reasons = []
            for app in users:
                try:
                    check_option(app, folder.name, option, [config_dir])
                    break
                except Exception as e:  # noqa: BLE001 - ConfigError or Hydra's: reported, the other apps still tried
                    reasons.append(f"{type(e).__name__}: {e}".splitlines()[0])
            else:
                failed[name] = reasons[0]
    return failed
