"""A competing load for the benchmarks: one busy process per core, as on a shared
workstation or a CI runner where other jobs run.

    with busy_cores():
        ...   # timed beside the load

The processes are killed when the block ends, whether it returns, raises or is
interrupted (Ctrl-C), and are started in their own session so that a signal meant for
them never reaches the bench. An `atexit` hook kills any still there if the
interpreter exits in the block.
"""

import atexit
import os
import subprocess
import sys
import time
from contextlib import contextmanager

SPIN = "while True: pass"


def _kill(procs):
    for p in procs:
        if p.poll() is None:
            p.kill()
    for p in procs:
        p.wait()


@contextmanager
def busy_cores(count=None, settle=0.5):
    """One busy Python process per core (or `count`), for the duration of the block."""
    count = count or os.cpu_count() or 1
    procs = []
    atexit.register(_kill, procs)
    try:
        for _ in range(count):
            procs.append(subprocess.Popen([sys.executable, "-c", SPIN], stdin=subprocess.DEVNULL,
                                          start_new_session=True))
        time.sleep(settle)  # until they run
        yield procs
    finally:
        _kill(procs)
        atexit.unregister(_kill)
