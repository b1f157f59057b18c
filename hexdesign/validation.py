"""Checks that the schemas' `validate()` methods share, and the walk that calls every one of them.

Each dataclass of the config tree validates its own fields (one place per schema); `validate_tree`
calls them all, children first, with the dotted path of each node as the field prefix, so a refusal
names the field exactly as the user typed it (`airframe.k_f`, `optimizer.stages[1].budget`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from hexdesign.errors import ConfigError

FLOAT32_MAX = 3.4028234663852886e38  # the simulator and the policy run in float32: a larger value becomes inf there


def _real(field: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(field, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(field, f"must be finite, got {value}")
    return float(value)


def _number(field: str, value) -> float:
    if abs(_real(field, value)) > FLOAT32_MAX:
        raise ConfigError(field, f"must be finite in float32 (at most 3.4e38 in size, what the simulator computes in), got {value}")
    return float(value)


def at_most(field: str, value, high: float, why: str) -> float:
    """A typo guard: value <= high, with the reason for the bound in the message (before float32's own limit)."""
    if _real(field, value) > high:
        limit = f"{int(high):,}" if float(high).is_integer() and high >= 10_000 else f"{high:g}"  # 2,147,483,647, not 2.14748e+09
        raise ConfigError(field, f"must be at most {limit} ({why}), got {value}")
    return _number(field, value)


def finite(field: str, value) -> float:
    return _number(field, value)


def positive(field: str, value) -> float:
    v = _number(field, value)
    if v <= 0:
        raise ConfigError(field, f"must be positive, got {value}")
    return v


def non_negative(field: str, value) -> float:
    v = _number(field, value)
    if v < 0:
        raise ConfigError(field, f"must be >= 0, got {value}")
    return v


def in_range(field: str, value, low: float, high: float, low_open: bool = False, high_open: bool = False) -> float:
    """low <= value <= high (an open end excludes it); the message shows the interval in the usual notation."""
    v = _number(field, value)
    if (v <= low if low_open else v < low) or (v >= high if high_open else v > high):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ConfigError(field, f"must be in {interval}, got {value}")
    return v


def at_least(field: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(field, f"must be an integer, got {value!r}")
    if value < low:
        raise ConfigError(field, f"must be at least {low}, got {value}")
    return value


def check_episode_steps(task, sim) -> None:
    """An episode of at least one simulation step (task.episode_s against sim.dt_s)."""
    if task.episode_s / sim.dt_s < 1:
        raise ConfigError("sim.dt_s", f"{sim.dt_s} s is longer than the episode (task.episode_s = {task.episode_s} s)")
    steps = int(task.episode_s / sim.dt_s)
    if sim.latency_slots > steps:  # every action would reach the motors after the episode ended
        raise ConfigError("sim.action_latency_steps", f"{sim.action_latency_steps} steps (+ up to {sim.randomization.latency_extra_steps[1]} "
                                                      f"randomized) is not below the episode's {steps} steps, got {sim.latency_slots - 1}")


def vector(field: str, value, length: int, check=finite) -> list[float]:
    """A list of exactly `length` numbers, each passing `check`."""
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ConfigError(field, f"must be {length} numbers, got {value!r}")
    return [check(f"{field}[{i}]", v) for i, v in enumerate(value)]


def folder_name(field: str, value, why: str) -> str:
    """A name that becomes one folder's name as it is: not empty, no path separator ('/', '\\'), no control character
    (NUL, a newline), not '.' or '..', at most 255 bytes (the longest name a file system takes)."""
    name = str(value)
    if not name.strip():
        raise ConfigError(field, f"must not be empty ({why}), got {value!r}")
    bad = sorted({c for c in name if c in "/\\" or ord(c) < 32 or ord(c) == 127})
    if bad:
        shown = ", ".join(repr(c) for c in bad)
        raise ConfigError(field, f"must be a name a folder can take, without {shown} ({why}), got {value!r}")
    if name in (".", ".."):
        raise ConfigError(field, f"must be a name a folder can take, not '.' or '..' ({why}), got {value!r}")
    size = len(name.encode("utf-8", "surrogateescape"))
    if size > 255:
        raise ConfigError(field, f"must be at most 255 bytes long, a folder name's limit ({why}), got {size} bytes")
    return name


def one_of(field: str, value, choices) -> Any:
    if value not in choices:
        raise ConfigError(field, f"must be one of {list(choices)}, got {value!r}")
    return value


def validate_tree(node, prefix: str = "") -> None:
    """Call `validate(prefix)` on every dataclass in a config tree (dataclasses, lists, dicts), children first."""
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        for f in dataclasses.fields(node):
            validate_tree(getattr(node, f.name), f"{prefix}.{f.name}" if prefix else f.name)
        if hasattr(node, "validate"):
            node.validate(prefix) if prefix else node.validate()
    elif isinstance(node, dict):
        for k, v in node.items():
            validate_tree(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            validate_tree(v, f"{prefix}[{i}]")


def join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name
