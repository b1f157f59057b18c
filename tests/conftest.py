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


# (layout, constants, seed, maxiter, popsize) pickled -> the repair's result, for this worker's tests
_REPAIRS: dict = {}


@pytest.fixture(autouse=True)
def repairs_computed_once(monkeypatch):
    """The collision repair's result for inputs it has already seen in this worker (a copy of it).

    The repair is a pure function of its inputs (a seeded differential evolution on the layout and the airframe
    constants), and franchi alone takes 7-30 s of it on 2 shared cores: the suite built it some twenty times in
    process (build_airframe calls it whatever the test is about). tests/test_design_repair.py and the repair
    benchmark hold the function itself (imported before this fixture replaces the module's name), so what they
    time and compare is the search; a repair that fails is never remembered (it raises again)."""
    import copy
    import pickle

    import hexdesign.bench.repair  # noqa: F401  (binds the search itself: its timings are the point)
    from hexdesign.design import repair as module

    search = module.repair

    def remembered(layout, c, seed=0, maxiter=300, popsize=8):
        try:
            key = pickle.dumps((layout, c, seed, maxiter, popsize))
        except (pickle.PicklingError, TypeError, AttributeError):  # a plugin's layout of its own: searched each time
            return search(layout, c, seed=seed, maxiter=maxiter, popsize=popsize)
        if key not in _REPAIRS:
            _REPAIRS[key] = search(layout, c, seed=seed, maxiter=maxiter, popsize=popsize)
        return copy.deepcopy(_REPAIRS[key])

    monkeypatch.setattr(module, "repair", remembered)
