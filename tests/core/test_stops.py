"""A stop (SIGINT, SIGTERM) is never lost, wherever in the interpreter it lands."""

import subprocess
import sys

_CALLBACK_STOPPED = """
import os, signal, time, weakref
from vservo_cli.core import interrupts

interrupts.install()


class Lock:
    pass


def released(_):  # as the import system's module locks are dropped: a weakref callback
    os.kill(os.getpid(), signal.SIGTERM)
    sum(range(10))  # the handler runs here, inside the callback, where Python drops what it raises


lock = Lock()
ref = weakref.ref(lock, released)
try:
    del lock
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        pass
    print("ran on")
except KeyboardInterrupt:
    print("stopped")
"""


def test_a_stop_landing_in_a_weakref_callback_still_stops_the_command():
    """SIGTERM handled while a weakref callback runs (as happened in CI during an import): Python
    drops the KeyboardInterrupt raised there, printing "Exception ignored"; it is raised again once
    the callback has returned, so the command stops, silently, within the second."""
    r = subprocess.run([sys.executable, "-c", _CALLBACK_STOPPED], capture_output=True, text=True, timeout=30)
    assert (r.stdout.strip(), r.stderr) == ("stopped", "")
