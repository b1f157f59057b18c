"""Ctrl-C that is never lost.

Python turns SIGINT into a KeyboardInterrupt raised at whatever bytecode runs next; when that is a weakref
callback or a `__del__` (garbage collection inside SQLAlchemy, torch, ...), Python prints "Exception ignored"
and the interrupt is gone: the run goes on as if nothing had happened (found by the chaos benchmark with
`chaos_signal=int`: one worker in sixteen ran on for a minute). So the apps' SIGINT handler also records the
request, and the long loops (the study's claims, each training epoch) call `check()`, which raises it again.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

_requested = threading.Event()


def _handler(signum, frame):
    _requested.set()
    raise KeyboardInterrupt


def install() -> None:
    """Called by each app at its start (main thread): a fresh request flag and the handler."""
    _requested.clear()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _handler)


def check() -> None:
    """Raise KeyboardInterrupt if Ctrl-C was pressed, even when its first raise was swallowed."""
    if _requested.is_set():
        raise KeyboardInterrupt


@contextmanager
def deferred():
    """Bookkeeping that a Ctrl-C must not cut in half (a study's records after its run): inside the block SIGINT is
    only recorded; on leaving it, a recorded request (this one or an earlier swallowed one) raises KeyboardInterrupt."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: _requested.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    check()
