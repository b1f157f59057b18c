"""Start-up notices that say nothing on a CPU run, kept off the console at their source (never a
global warnings filter): warp's banner and its 'no CUDA driver' notice on a machine without one,
and optuna's note that the optional greenlet package would batch the GP sampler's L-BFGS-B."""

from __future__ import annotations

import ctypes
import logging
import os
import sys
import tempfile

WARP_NO_DRIVER = "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver"
OPTUNA_GREENLET = "The 'greenlet' package is unavailable"


class _DropMessage(logging.Filter):
    def __init__(self, prefix: str):
        super().__init__()
        self.prefix = prefix

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(self.prefix)


def quiet_optuna_greenlet_notice() -> None:
    """The one record optuna logs when greenlet is missing (the GP sampler then runs its restarts one by one)."""
    logger = logging.getLogger("optuna._gp.batched_lbfgsb")
    if not any(isinstance(f, _DropMessage) for f in logger.filters):
        logger.addFilter(_DropMessage(OPTUNA_GREENLET))


def _cuda_driver_loads() -> bool:
    for name in ("libcuda.so", "libcuda.so.1"):
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            continue
    return False


def init_warp_quietly() -> None:
    """wp.init() without the banner; without a CUDA driver, without warp's notice that there is none
    (written by its native library to the stderr descriptor; any other output passes through)."""
    import warp as wp

    wp.config.quiet = True  # warp < 1.10
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING  # warp >= 1.10: the banner is an info message
    if _cuda_driver_loads():
        wp.init()
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            rest = [line for line in tmp.read().decode(errors="replace").splitlines(keepends=True) if not line.startswith(WARP_NO_DRIVER)]
            if rest:
                sys.stderr.write("".join(rest))
