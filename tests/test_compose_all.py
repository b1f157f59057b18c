"""Every YAML file of every config group composes into the typed schema of an app that uses its group; and
every command the README shows composes as written (lightning-hydra-template's habit: a config that no test
composes is a config that breaks silently)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import yaml
from hydra import compose
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

import hexdesign.options  # noqa: F401  (registers every schema, the apps' included)
from tests.conftest import CONF as _CONF
from tests.conftest import hydra_configs

ROOT = Path(__file__).resolve().parents[1]
CONF = Path(_CONF)
APPS = sorted(p.stem for p in CONF.glob("*.yaml"))
GROUPS = sorted(p.name for p in CONF.iterdir() if p.is_dir())


def _groups_of(app: str) -> set[str]:
    """The config groups an app's primary config lists in its defaults."""
    out = set()
    for entry in yaml.safe_load((CONF / f"{app}.yaml").read_text()).get("defaults", []):
        if isinstance(entry, dict):
            for key in entry:
                key = key.removeprefix("override ").lstrip("/").split("@")[0]
                out.add(key)
    return out


from hexdesign.testing import REQUIRED  # noqa: E402  (mandatory values an app takes from its command line)


def _compose(app: str, overrides: list[str], config_dirs: tuple[Path, ...] = ()):
    GlobalHydra.instance().clear()
    given = {o.split("=")[0] for o in overrides}
    overrides = [r for r in REQUIRED.get(app, []) if r.split("=")[0] not in given] + overrides
    extra = [f"hydra.searchpath=[{','.join(f'file://{d}' for d in config_dirs)}]"] if config_dirs else []
    with hydra_configs():
        cfg = compose(app, overrides=overrides + extra)
    return OmegaConf.to_object(cfg)  # the structured conversion type-checks every field


# each option with the first app that uses its group (the schema is the group's, whichever app composes it)
CASES = [(next(app for app in APPS if group in _groups_of(app)), group, p.stem) for group in GROUPS
         for p in sorted((CONF / group).glob("*.yaml")) if any(group in _groups_of(app) for app in APPS)]


def test_every_group_option_is_used_by_some_app():
    used = {(g, o) for _, g, o in CASES}
    every = {(g, p.stem) for g in GROUPS for p in (CONF / g).glob("*.yaml")}
    assert every - used == set(), "config files that no app's defaults can select"


@pytest.mark.parametrize("app", APPS)
def test_every_app_config_composes(app):
    assert _compose(app, []) is not None


@pytest.mark.parametrize("app,group,option", CASES, ids=[f"{a}-{g}={o}" for a, g, o in CASES])
def test_every_group_option_composes(app, group, option):
    if group == "design" and app == "optimize" and option in _fixed_designs():
        pytest.skip("the optimizer takes encodings only (refused with a one-line error, tested in test_optimize)")
    assert _compose(app, [f"{group}={option}"]) is not None


def _fixed_designs() -> set[str]:
    return {p.stem for p in (CONF / "design").glob("*.yaml") if "pairs" not in p.read_text()}


def _code_blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced code block, each fence at the start of its line."""
    return re.findall(r"^```(\w*)\n(.*?)^```", text, flags=re.S | re.M)


README_TEXT = (ROOT / "README.md").read_text()


def _readme_commands() -> list[tuple[str, list[str], str]]:
    """(app, overrides, line) of every `hexdesign-<app> ...` line in the README's shell code blocks."""
    out = []
    for lang, block in _code_blocks(README_TEXT):
        if lang not in ("", "bash", "sh"):
            continue
        for line in re.sub(r"\\\n\s*", " ", block).splitlines():  # a command continued over lines is one line
            cmd = line.split("  #")[0].split(" # ")[0].strip()
            m = re.match(r"^(?:python -m hexdesign\.apps\.(\w+)|hexdesign-([\w-]+))\s*(.*)$", cmd)
            if not m:
                continue
            app = (m.group(1) or m.group(2)).replace("-", "_")
            out.append((app, shlex.split(m.group(3)), line))
    return out


README = _readme_commands()


@pytest.fixture(scope="module")
def readme_config_files(tmp_path_factory) -> Path:
    """A folder holding the config files the README shows (YAML blocks headed `# <path>.yaml`), at their paths."""
    root = tmp_path_factory.mktemp("readme")
    for lang, block in _code_blocks(README_TEXT):
        m = re.match(r"# (\S+\.yaml)\b", block)
        if lang == "yaml" and m:
            (root / m.group(1)).parent.mkdir(parents=True, exist_ok=True)
            (root / m.group(1)).write_text(block)
    return root


def _placeholder(tokens: list[str]) -> bool:
    return any("<" in t or "..." in t for t in tokens)


def test_the_readme_shows_commands_that_this_test_composes():
    composable = [c for c in README if not _placeholder(c[1])]
    assert len(composable) >= 15, f"only {len(composable)} README commands found: the README's code blocks changed shape"
    assert any("--config-dir" in c[1] and "hydra.searchpath" not in c[2] for c in composable)
    assert any(t.startswith("hydra.searchpath=") for c in composable for t in c[1])


@pytest.mark.parametrize("app,tokens,line", README, ids=[c[2].strip()[:80] for c in README])
def test_every_readme_command_composes(app, tokens, line, readme_config_files):
    """As written, with the config folders it names: the checkout's (sweeps/) or the README's own example files."""
    if _placeholder(tokens):
        pytest.skip("a placeholder for the user's own value (a run id, a design vector)")
    if app not in APPS:
        pytest.skip(f"{app} has no config of its own")
    in_checkout_or_readme = lambda d: ROOT / d if (ROOT / d).is_dir() else readme_config_files / d  # noqa: E731
    overrides, dirs, it = [], [], iter(tokens)
    for t in it:
        if t == "-m" or t.startswith("--"):
            if t == "--config-dir":
                dirs.append(in_checkout_or_readme(next(it)))
            continue
        if t.startswith("hydra.searchpath="):
            for entry in t.split("=", 1)[1].strip("[]").split(","):
                dirs.append(in_checkout_or_readme(entry.removeprefix("file://").removeprefix("$PWD/")))
            continue
        if t.startswith("hydra.") or t.startswith("hydra/"):
            continue  # launcher and sweeper choices need a multirun; their files are composed below
        overrides.append(t)
    assert all(d.is_dir() for d in dirs), dirs
    assert _compose(app, overrides, tuple(dirs)) is not None


SWEEPS = sorted(p.stem for p in (ROOT / "sweeps" / "sweep").glob("*.yaml"))


@pytest.mark.parametrize("sweep", SWEEPS)
def test_every_sweep_preset_composes_with_its_launcher(sweep):
    text = (ROOT / "sweeps" / "sweep" / f"{sweep}.yaml").read_text()
    app = "evaluate" if "baselines" in sweep else "optimize"
    GlobalHydra.instance().clear()
    with hydra_configs():
        cfg = compose(app, overrides=[f"hydra.searchpath=[file://{ROOT / 'sweeps'}]", f"+sweep={sweep}"], return_hydra_config=True)
    assert cfg.hydra.launcher is not None and "_target_" in cfg.hydra.launcher, text[:200]


def test_ci_runs_exactly_the_readmes_test_command():
    """`.ci/run` calls the README's second quick-start command, so what CI passes is what a user runs."""
    quick_start = next(block for lang, block in _code_blocks(README_TEXT) if "pip install -e" in block)
    readme_test = next(line for line in quick_start.splitlines() if "pytest" in line).split("&&")[-1].strip()
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines() if line.strip().startswith("python -m pytest")]
    assert ci_lines == [readme_test]
