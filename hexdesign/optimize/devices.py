"""Which device each evaluation job of a batch runs on: one job per device, or several per device when
one evaluation cannot fill a GPU (`jobs_per_device`)."""

from __future__ import annotations

from hexdesign.errors import ConfigError


def assign_devices(n_jobs: int, devices: list[str], jobs_per_device: int = 1, field: str = "hydra.sweeper.devices") -> list[str]:
    """Device of job i of a batch of n_jobs: jobs fill device 0 (up to jobs_per_device), then device 1, ...

    More jobs than devices x jobs_per_device is refused, so no device ever runs more jobs than configured."""
    if not devices:
        raise ConfigError(field, "needs at least one device, e.g. [cuda:0, cuda:1]")
    if len(set(devices)) != len(devices):
        raise ConfigError(field, f"lists a device twice: {devices}")
    if jobs_per_device < 1:
        raise ConfigError("hydra.sweeper.jobs_per_device", f"must be >= 1, got {jobs_per_device}")
    slots = len(devices) * jobs_per_device
    if n_jobs > slots:
        raise ConfigError("optimizer.batch_size", f"{n_jobs} jobs need more than the {slots} slots of {devices} x {jobs_per_device}")
    return [devices[i // jobs_per_device] for i in range(n_jobs)]
