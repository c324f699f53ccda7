"""Ctrl-C: the first stops the work where it is, later ones never interrupt the clean-up.

The command installs `install` once. Worker processes are started with SIGINT blocked
(`workers_started`) and ignore it for good (`worker_init`): the terminal's Ctrl-C reaches the whole
process group, and it is the parent's to decide — it stops the pool, keeps what finished and exits.
"""

import contextlib
import os
import signal
import sys
import threading

_count = [0]
STOPS = (signal.SIGINT, signal.SIGTERM)  # what stops a command: Ctrl-C, and kill or a service manager


def _on_sigint(signum, frame) -> None:
    _count[0] += 1
    if _count[0] == 1:
        raise KeyboardInterrupt
    # a second Ctrl-C: the first is being handled (workers stopped, files closed); let it finish


_RETRY = getattr(signal, "SIGALRM", None)  # a stop lost where Python cannot raise comes again on it
_HANDLED = (*STOPS, _RETRY) if _RETRY is not None else STOPS
_unraisable = sys.unraisablehook


def _on_unraisable(u) -> None:
    """A stop raised where Python drops exceptions (a weakref callback, as the import system's
    module locks have, or a `__del__`: it would print "Exception ignored" and run on) is raised
    again a millisecond later, once that callback has returned."""
    if isinstance(u.exc_value, KeyboardInterrupt) and _count[0] == 1 and _RETRY is not None:
        _count[0] = 0
        signal.setitimer(signal.ITIMER_REAL, 0.001)
        return
    _unraisable(u)


def install() -> None:
    """The first SIGINT (or SIGTERM, as a service manager or `kill` sends it: handled alike) raises
    KeyboardInterrupt; the next ones are swallowed so the clean-up (terminating workers, removing
    temporary files) runs to its end."""
    if threading.current_thread() is threading.main_thread():
        _count[0] = 0
        for s in _HANDLED:
            signal.signal(s, _on_sigint)
        sys.unraisablehook = _on_unraisable


def finished() -> None:
    """The work is written: a Ctrl-C (or a SIGTERM) from now on interrupts nothing, so that what the
    command says (its summary, its exit code) is what it did, however late the signal comes; and the
    interpreter's own teardown is never cut by one (a Python handler then, or the default action
    once the handlers are gone, made exit -15 or a fatal error)."""
    if threading.current_thread() is threading.main_thread():
        if _RETRY is not None:
            signal.setitimer(signal.ITIMER_REAL, 0)
        for s in STOPS:
            signal.signal(s, signal.SIG_IGN)


def interrupted() -> bool:
    """Whether Ctrl-C was pressed in this process."""
    return _count[0] > 0


def worker_init() -> None:
    """In a worker process: Ctrl-C is the parent's business, and the worker dies with its parent
    (killed, it can clean nothing up: its workers would run on under pid 1); then let signals
    through again."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the parent's handler, inherited: a worker just ends
    _die_with_parent()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """Linux's parent-death signal: SIGKILL when the parent goes; elsewhere nothing to ask for."""
    import ctypes  # in a worker only

    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent went before the signal was asked for
        os._exit(1)


@contextlib.contextmanager
def workers_started():
    """Start processes inside this block: they are born with SIGINT blocked, so a Ctrl-C in the
    instant before `worker_init` (or, for Dask's processes, at any time) does not reach them."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def deferred():
    """A few steps that must not be cut in the middle (two renames): a Ctrl-C during them is
    raised once they are done."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending = []
    old = {s: signal.signal(s, lambda s, f: pending.append(s)) for s in _HANDLED}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        if pending and callable(old[pending[0]]):
            old[pending[0]](pending[0], None)


def kill_children() -> None:
    """Kill the worker processes this process started (a pool's, a local Dask cluster's workers),
    so that nothing at exit waits for a run in progress."""
    mp = sys.modules.get("multiprocessing")  # never imported: no child of it to kill
    children = mp.active_children() if mp else []
    for child in children:
        child.kill()
    for child in children:
        child.join(timeout=1)
