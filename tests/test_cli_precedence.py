"""A group chosen on the command line wins over an experiment preset's choice, for every preset and option."""

from pathlib import Path

import pytest
from hydra import compose
from omegaconf import DictConfig, OmegaConf

from tests.conftest import CONF, compose_cfg, hydra_configs

# fields a preset may set on top of any group choice: where its study is stored (not what is measured)
NAMING = {"optimizer": {"study_name", "storage"}}
# group options that are `@package _global_` presets themselves (they also choose task, ppo, sim)
GLOBAL_OPTIONS = {("evaluation", "smoke")}
GROUPS = ["design", "task", "motor", "sim", "ppo", "evaluation", "optimizer", "objective", "tracking"]
EXPERIMENTS = sorted(p.stem for p in (Path(CONF) / "experiment").glob("*.yaml"))


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (Path(CONF) / group).glob("*.yaml"))


def chosen_by(experiment: str) -> set[str]:
    """The groups a preset chooses an option of (`override /group: option` in its defaults): where a command
    line's choice must win over the preset's. (A group a preset leaves alone takes the command line's choice by
    Hydra's ordinary composition, which every other test composes.)"""
    body = OmegaConf.load(Path(CONF) / "experiment" / f"{experiment}.yaml")
    return {str(k).removeprefix("override /") for d in body.get("defaults", []) if isinstance(d, DictConfig) for k in d}


CASES = [(e, g, o) for e in EXPERIMENTS for g in GROUPS if g in chosen_by(e) for o in options(g) if (g, o) not in GLOBAL_OPTIONS]


def preset_choice(experiment: str, group: str) -> str:
    body = OmegaConf.load(Path(CONF) / "experiment" / f"{experiment}.yaml")
    return next(str(d[k]) for d in body.get("defaults", []) if isinstance(d, DictConfig) for k in d if k == f"override /{group}")


# CI's share (a Hydra composition is half a second): each preset x each group it chooses, with one option other than
# the preset's own (the rule is per preset and group; the full product is the slow test's)
PAIRS = sorted({(e, g) for e, g, _ in CASES})
CI_CASES = [next(c for c in reversed(CASES) if c[:2] == pair and c[2] != preset_choice(*pair)) for pair in PAIRS]


def group_of(cfg, group: str) -> dict:
    node = OmegaConf.to_container(cfg[group], resolve=True)
    return {k: v for k, v in node.items() if k not in NAMING.get(group, set())}


def wrongly_composed(cases) -> list[str]:
    """The cases whose group, composed under the preset with the command line's option, differs from that option alone."""
    wrong = []
    with hydra_configs():
        alone = {}
        for experiment, group, option in cases:
            extra = ["design.xi=null"] if group == "design" else []
            if (group, option) not in alone:
                alone[group, option] = group_of(compose("optimize", [f"{group}={option}", *extra]), group)
            chosen = group_of(compose("optimize", [f"experiment={experiment}", f"{group}={option}", *extra]), group)
            if chosen != alone[group, option]:
                diff = sorted(k for k in set(chosen) | set(alone[group, option]) if chosen.get(k) != alone[group, option].get(k))
                wrong.append(f"experiment={experiment} {group}={option}: {group}.{diff} differ")
    return wrong


def test_a_group_on_the_command_line_composes_to_that_option_whole():
    """Each preset x each group it chooses, one option (one Hydra context)."""
    assert {g for _, g, _ in CI_CASES} == {"objective", "tracking", "optimizer", "task", "evaluation", "sim", "ppo"}, CI_CASES
    assert {(e, g) for e, g, _ in CI_CASES} == set(PAIRS) and all(o != preset_choice(e, g) for e, g, o in CI_CASES)
    wrong = wrongly_composed(CI_CASES)
    assert not wrong, "\n".join(wrong)


@pytest.mark.slow  # about 100 compositions: 165 s in the suite on 2 cores
def test_every_option_on_the_command_line_composes_to_that_option_whole_under_every_preset():
    wrong = wrongly_composed(CASES)
    assert not wrong, "\n".join(wrong)


def test_smoke_evaluation_quick_is_quick_not_the_smoke_protocol():
    cfg = compose_cfg("optimize", ["experiment=smoke", "evaluation=quick"])
    assert cfg.evaluation.name == "quick" and cfg.evaluation.seeds == 4 and list(cfg.evaluation.epochs) == [1200]
    assert cfg.task.name == "smoke" and cfg.optimizer.study_name == "smoke"  # the rest of the preset stays


def test_the_presets_choose_groups_only():
    """A preset's body may name its study (and analytic's reference), never set fields of a group."""
    for e in EXPERIMENTS:
        body = OmegaConf.load(Path(CONF) / "experiment" / f"{e}.yaml")
        for key in body:
            if key == "defaults":
                continue
            if key == "reference_design":
                continue
            assert key in NAMING, f"experiment/{e}.yaml sets {key}"
            assert set(body[key]) <= NAMING[key], f"experiment/{e}.yaml sets {key}.{set(body[key]) - NAMING[key]}"
