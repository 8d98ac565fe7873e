"""The numba runtime a run uses: how many threads its parallel loops share out to
(``--threads``, ``toystar.run(threads=...)``), and the notice printed before numba
compiles, which only a first run (or one after the source changed) does."""

import logging
from contextlib import contextmanager

import numba
from numba.core import event

from toystar.errors import ConfigError

log = logging.getLogger("toystar")

COMPILE_NOTICE = "compiling the kernels: first run only, about 20 s"


def most_threads():
    """The most threads a run may use: numba's pool, one a core unless NUMBA_NUM_THREADS
    says fewer (numba cannot grow its pool after it started)."""
    return numba.config.NUMBA_NUM_THREADS


def check_threads(threads, name="threads"):
    """`threads` as an int in 1..most_threads(), else a one-line ConfigError naming it
    as the caller knows it (`name`: the API's threads=, the command line's --threads)."""
    if isinstance(threads, bool) or not isinstance(threads, int):
        raise ConfigError(f"{name} must be a whole number, got {threads!r}")
    if not 1 <= threads <= most_threads():
        raise ConfigError(f"{name} must be in 1..{most_threads()} (this machine's cores, or "
                          f"NUMBA_NUM_THREADS), got {threads}")
    return threads


@contextmanager
def numba_threads(threads=None):
    """Run the block with `threads` numba threads (None: as they are), then put the
    count back, so that a notebook's next run is not changed by this one."""
    if threads is None:
        yield
        return
    before = numba.get_num_threads()
    numba.set_num_threads(check_threads(threads))
    try:
        yield
    finally:
        numba.set_num_threads(before)


class _FirstCompile(event.Listener):
    """Says COMPILE_NOTICE once, when numba starts its first compile: numba fires the
    "numba:compile" event only where no cached machine code could be loaded."""

    def __init__(self, say):
        self.say = say
        self.said = False

    def on_start(self, ev):
        if not self.said:
            self.said = True
            self.say(COMPILE_NOTICE)

    def on_end(self, ev):
        pass


@contextmanager
def announce_compiles(say=log.info):
    """Within the block, call say(COMPILE_NOTICE) before the first compile (a cache miss), if any."""
    listener = _FirstCompile(say)
    with event.install_listener("numba:compile", listener):
        yield listener
