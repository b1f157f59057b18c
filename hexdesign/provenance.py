"""Which software produced a result: the library versions that decide a training's numbers, and the git commit.

A CPU run is bitwise deterministic only for the same package set: another torch, torchrl, warp or optuna
changes the last bits of a training (hence the learned policy and its score) or the designs a sampler draws.
So every summary.json, every MLflow run and every study records the set it ran with; a study resumed under
another set says which packages changed (`optimizer.on_software_change`: warn, or refuse), and each trial
names the set that evaluated it (history.csv's `software` column), so a week-long study that spanned an
upgrade can still be read apart.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata as md
import json
import platform
import subprocess
from pathlib import Path

import hexdesign

# the distributions whose version changes what a run computes (the sampler's draws, the simulator, the training)
PACKAGES = ("torch", "torchrl", "tensordict", "warp-lang", "numpy", "scipy", "optuna", "cma", "cmaes", "hydra-core", "python-fcl")


@functools.lru_cache(maxsize=1)
def software() -> dict[str, str]:
    """Python, hexdesign and every package of PACKAGES (absent ones left out) -> version; plus the git commit of a
    checkout (`git`, with `+dirty` when tracked files differ), which is shown but never compared (see versions)."""
    out = {"python": platform.python_version(), "hexdesign": hexdesign.__version__}
    for name in PACKAGES:
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            pass
    commit = git_commit()
    if commit:
        out["git"] = commit
    return out


def git_commit() -> str | None:
    """The commit of the checkout hexdesign runs from, `+dirty` when tracked files differ; None for a wheel."""
    root = Path(hexdesign.__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return None
    try:
        git = lambda *a: subprocess.run(["git", "-C", str(root), *a], capture_output=True, text=True, timeout=10)  # noqa: E731
        head = git("rev-parse", "HEAD").stdout.strip()
        if len(head) != 40:
            return None
        dirty = bool(git("status", "--porcelain", "--untracked-files=no").stdout.strip())
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def versions(sw: dict[str, str]) -> dict[str, str]:
    """The part of a software record that is compared: everything but the commit (a study spans commits as its
    code is developed; the hexdesign version and the libraries are what a user upgrades)."""
    return {k: v for k, v in sw.items() if k != "git"}


def software_id(sw: dict[str, str]) -> str:
    """A short, stable name for a package set (its versions only), e.g. for history.csv's `software` column."""
    return hashlib.sha1(json.dumps(versions(sw), sort_keys=True).encode()).hexdigest()[:8]


def differences(before: dict[str, str], now: dict[str, str]) -> list[str]:
    """'torch 2.13.0 -> 2.14.1' for every compared package whose version differs (added or removed ones too)."""
    a, b = versions(before), versions(now)
    return [f"{k} {a.get(k, '(absent)')} -> {b.get(k, '(absent)')}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
