"""Structured-config schemas: the library's own dataclasses, registered in Hydra's ConfigStore.

Each YAML file in conf/<group>/ extends one of these schemas (`defaults: [<name>_schema]`), so
Hydra type-checks every override and `OmegaConf.to_object` hands the library plain dataclasses.
A plugin adds a design encoding, task or motor model by registering its dataclass here (or in its
own module via `register`) and dropping a YAML file into the group.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from hexdesign.design.airframe import AirframeConstants
from hexdesign.design.baselines import BaselineDesign
from hexdesign.design.encoding import MirroredEncoding


@dataclass
class InspectConfig:
    """`hexdesign-inspect`: build one airframe and report its geometry and capabilities."""

    design: Any = MISSING
    airframe: AirframeConstants = field(default_factory=AirframeConstants)
    repair_seed: int = 0  # seeds differential evolution in the repair
    envelope_directions: int = 72  # directions per plane in envelope.png


def register(group: str | None, name: str, node) -> None:
    ConfigStore.instance().store(group=group, name=name, node=node)


def register_schemas() -> None:
    register("design", "encoding_schema", MirroredEncoding)
    register("design", "baseline_schema", BaselineDesign)
    register("airframe", "airframe_schema", AirframeConstants)
    register(None, "inspect_schema", InspectConfig)


register_schemas()
