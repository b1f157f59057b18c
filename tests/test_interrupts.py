"""Ctrl-C is never lost (hexdesign.interrupts): a KeyboardInterrupt swallowed where Python ignores exceptions (a
`__del__` during garbage collection) is raised again at the next check of the study loop or training epoch."""

import gc
import os
import signal

import pytest

from hexdesign import interrupts


class RaisesOnCollect:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)  # the handler runs here, inside __del__: Python prints and ignores it


def test_a_sigint_swallowed_in_a_finalizer_is_raised_at_the_next_check():
    before = signal.getsignal(signal.SIGINT)
    try:
        interrupts.install()
        interrupts.check()  # nothing requested yet
        RaisesOnCollect()
        gc.collect()  # the KeyboardInterrupt of the signal was raised inside __del__ and ignored
        with pytest.raises(KeyboardInterrupt):
            interrupts.check()
        interrupts.install()  # the next app run starts afresh
        interrupts.check()
    finally:
        signal.signal(signal.SIGINT, before)


def test_the_study_loop_stops_on_a_swallowed_interrupt(tmp_path):
    from hexdesign.optimize.config import OptimizerConfig, StageConfig
    from hexdesign.optimize.objective import AnalyticObjective
    from hexdesign.optimize.study import StudyRunner

    class SwallowedAtThird(AnalyticObjective):
        n = 0

        def evaluate(self, xs, names=None):
            type(self).n += 1
            if type(self).n == 3:
                RaisesOnCollect()
                gc.collect()
            return super().evaluate(xs)

    before = signal.getsignal(signal.SIGINT)
    try:
        interrupts.install()
        cfg = OptimizerConfig(stages=[StageConfig(name="r", kind="random", budget=20)], storage=f"sqlite:///{tmp_path}/s.db", study_name="s")
        r = StudyRunner(SwallowedAtThird(dim=3), cfg, 3, heartbeat_s=1)
        with pytest.raises(KeyboardInterrupt):
            r.run()
        assert len(r.counted("r")) == 3  # the third finished, then the loop stopped
    finally:
        interrupts.install()
        signal.signal(signal.SIGINT, before)


# the app run as `python -m`, with a Ctrl-C sent to itself in the middle of `import torch`: just after torch registered
# its atexit records (torch._subclasses.fake_tensor's cache statistics, logged at INFO) and before torch set its loggers
CTRL_C_IN_TORCHS_IMPORT = """
import os, runpy, signal, sys

class CtrlCInTorchsImport:
    def find_spec(self, name, path=None, target=None):
        if hasattr(sys.modules.get("torch._subclasses.fake_tensor"), "dump_cache_stats"):
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None

sys.meta_path.insert(0, CtrlCInTorchsImport())
sys.argv = ["hexdesign-" + sys.argv[1], *sys.argv[2:]]
runpy.run_module("hexdesign.apps." + sys.argv[0].removeprefix("hexdesign-"), run_name="__main__", alter_sys=True)
"""


def test_ctrl_c_during_torchs_import_leaves_no_torch_records_on_the_console(tmp_path):
    """A newcomer's trial: after Ctrl-C of hexdesign-optimize, `[torch._subclasses.fake_tensor][INFO] - FakeTensor cache
    stats: ...` lines followed the interrupted message (torch's atexit logging, through Hydra's root logger at INFO:
    torch's import, cut short, had not yet set its own loggers to WARNING). The apps' logging config keeps torch's at
    WARNING; the interrupted line is the last thing said, on the console and in the job log."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": f"{root}:{root / 'plugins'}", "OMP_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-c", CTRL_C_IN_TORCHS_IMPORT, "evaluate", "evaluation=smoke", "tracking=none",
                        f"hydra.run.dir={tmp_path}/run"], capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)
    assert r.returncode == 130, r.stderr[-3000:]
    assert "FakeTensor" not in r.stdout + r.stderr and "[torch" not in r.stdout + r.stderr, r.stdout[-3000:] + r.stderr[-3000:]
    assert r.stderr.strip().splitlines()[-1].startswith("interrupted: "), r.stderr[-3000:]
    assert "FakeTensor" not in (tmp_path / "run" / "evaluate.log").read_text()
