"""Is a device string well formed, and can this machine run on it? Checked before any work, so a run
on `cuda` without a usable GPU is one line instead of a traceback (or, in a study, a budget of failures)."""

from __future__ import annotations

import functools
import re

from hexdesign.errors import ConfigError


def check_device(field: str, device: str, usable: bool = True) -> None:
    """Refuse a device that is not 'cpu', 'cuda' or 'cuda:N' or, with usable, one this machine cannot run."""
    problem = _syntax_problem(device) or (_usability_problem(device) if usable else None)
    if problem:
        raise ConfigError(field, problem)


# torch.device's spelling of the two kinds we run on, as torch reads it back: no leading zeros (torch refuses them), an
# index torch keeps as given (it stores one byte: cuda:128 would become cuda:-128, cuda:255 plain cuda)
DEVICE_SYNTAX = re.compile(r"(cpu|cuda)(:(0|[1-9][0-9]?|1[01][0-9]|12[0-7]))?")


def _syntax_problem(device) -> str | None:
    """Checked without importing torch (seconds on a slow machine: a refusal or a --help page needs none)."""
    if not isinstance(device, str) or not DEVICE_SYNTAX.fullmatch(device):
        return f"must be 'cpu', 'cuda' or 'cuda:N', got {device!r}"
    return None


@functools.cache
def _usability_problem(device: str) -> str | None:
    """None when a tensor and a warp kernel's device can be made on `device` (cached: one probe per process)."""
    if device.startswith("cpu"):
        return None
    import torch

    d = torch.device(device)
    if not torch.cuda.is_available():
        return f"'{device}' asked for, but this machine has no usable CUDA GPU (torch.cuda.is_available() is False): use cpu"
    count = torch.cuda.device_count()
    if d.index is not None and d.index >= count:
        return f"'{device}' asked for, but this machine has {count} CUDA device(s) (cuda:0 .. cuda:{count - 1})"
    try:
        torch.zeros(1, device=d).add_(1).item()
        import warp as wp

        from hexdesign.sim.simulator import init_warp

        init_warp()
        wp.device_from_torch(d if d.index is not None else torch.device("cuda", torch.cuda.current_device()))
    except Exception as e:  # noqa: BLE001 - any failure to start on the device is the user's device setting
        return f"'{device}' cannot run here ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"
    return None


def device_name(device: str) -> str:
    """The GPU's model for a CUDA device ("NVIDIA H100 80GB HBM3"), "cpu" otherwise: what a result was measured on."""
    import torch

    return torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else "cpu"
