"""Shared fixtures: Hydra composition of the package's config tree (pkg://hexdesign.conf, as the apps find it),
and small airframes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

import hexdesign.conf
import hexdesign.options  # noqa: F401  (registers every schema)

CONF = str(Path(hexdesign.conf.__file__).parent)  # the tree's folder, for listing its files


def pytest_xdist_auto_num_workers(config):
    """`-n auto`: one worker per core this process may use (affinity and cgroup quota, hexdesign.threads), not
    per core the host has: a 2-core container on a 64-core node runs 2 workers."""
    from hexdesign.threads import usable_cpus

    return usable_cpus()


def hydra_configs():
    """Hydra initialized on the package's config tree, the way the apps' `config_path` names it."""
    return initialize_config_module(config_module="hexdesign.conf", version_base="1.3")


def compose_cfg(config_name: str, overrides=()):
    with hydra_configs():
        return compose(config_name, overrides=list(overrides))


def compose_obj(config_name: str, overrides=()):
    return OmegaConf.to_object(compose_cfg(config_name, overrides))


@pytest.fixture
def design_of():
    return lambda name, *ov: compose_obj("inspect", [f"design={name}", *ov]).design


@pytest.fixture
def constants():
    return compose_obj("inspect").airframe


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
