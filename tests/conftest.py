"""Shared fixtures: Hydra composition of the real conf/ tree, and small airframes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import hexdesign.config  # noqa: F401

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def compose_cfg(config_name: str, overrides=()):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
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
