"""hexdesign: task-specific multirotor design optimization guided by learned closed-loop performance."""

import os

__version__ = "0.1.0"

# Before torch loads OpenMP: threads waiting at a barrier sleep instead of spinning, so a CPU run beside
# another busy process slows in proportion instead of ten-fold (BENCHMARKS.md, "CPU threads"). Set
# OMP_WAIT_POLICY or GOMP_SPINCOUNT yourself to choose otherwise; hexdesign/threads.py sizes the pool.
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"

from hexdesign.quiet import quiet_optuna_greenlet_notice  # noqa: E402

quiet_optuna_greenlet_notice()
