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
