"""The numba runtime a run uses: how many threads its parallel loops share out to
(``--threads``, ``toystar.run(threads=...)``, else by the machine's load:
ThreadsByLoad), and the notice printed before numba compiles, which only a first run
(or one after the source changed) does."""

import logging
import math
import os
import time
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
    global _threads_given
    before, given_before = numba.get_num_threads(), _threads_given
    numba.set_num_threads(check_threads(threads))
    _threads_given = True
    try:
        yield
    finally:
        numba.set_num_threads(before)
        _threads_given = given_before


_threads_given = False  # within numba_threads(N): the count is the user's, not the load's


PROC_STAT = "/proc/stat"  # (a module constant: the tests give it a file of their own)


def _load_sample():
    """(wall clock, the machine's idle CPU seconds over all its cores (idle + iowait),
    this process's CPU seconds over all its threads), or None where the load is
    unknown: /proc/stat cannot be read (not Linux) or does not hold the counts."""
    try:
        with open(PROC_STAT, "rb") as f:
            fields = f.readline().split()
        if len(fields) < 6 or fields[0] != b"cpu":
            return None
        idle = int(fields[4]) + int(fields[5])
    except (OSError, ValueError):
        return None
    if idle < 0:
        return None
    return time.perf_counter(), idle / _TICKS, time.process_time()


_TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def threads_for_free_cores(free, pool, spare=0.25):
    """The threads for a run that could have had `free` cores (idle ones plus its own
    use): one a core free to at least 1 - `spare`, at least 1, at most `pool`."""
    return max(1, min(pool, math.floor(free + spare)))


class ThreadsByLoad:
    """The thread count of a run's time loop, chosen by the machine's load, unless the
    user chose it (numba_threads): as many threads as there are cores this run can
    have (threads_for_free_cores: the cores idle plus those it uses itself, measured
    over the last CHECK_SECONDS), at most the pool it started with, so one when other
    processes keep the cores busy. A thread that must wait for a core stalls every
    parallel loop at its end: beside one busy process per core, the production run's
    loop took 2-4x its serial time on 2 threads (docs/performance.md). The count never
    changes a result (toystar/parallel.py). Where the load cannot be read (no
    /proc/stat), or the pool is one thread, nothing changes.

    Made with the run (so that its first steps have the set-up's measured load);
    ``tick()`` after each step; ``restore()`` at the end puts the pool's count back."""

    CHECK_SECONDS = 0.2  # /proc/stat counts in ticks of 10 ms: 40 ticks of 2 cores a window
    # the first choice sooner: a set-up shorter than this (a warm run in a notebook)
    # leaves the loop's first steps on all threads, 4x slower beside busy processes
    FIRST_CHECK_SECONDS = 0.05

    def __init__(self):
        self.threads = self.now = numba.get_num_threads()
        self.sample = None if _threads_given or self.threads < 2 else _load_sample()
        self.window = self.FIRST_CHECK_SECONDS
        self.steps = {}  # threads: steps taken with them

    def tick(self):
        if self.sample is None:
            return
        self.steps[self.now] = self.steps.get(self.now, 0) + 1
        if time.perf_counter() - self.sample[0] >= min(self.window, self.CHECK_SECONDS):
            self.window = self.CHECK_SECONDS
            sample = _load_sample()
            if sample is None:  # the load no longer known: the pool's count, as from the start
                self.choose(self.threads)
                self.sample = None
                return
            wall, idle, ours = (b - a for a, b in zip(self.sample, sample))
            self.sample = sample
            if wall > 0:
                self.choose(threads_for_free_cores((idle + ours) / wall, self.threads))

    def choose(self, threads):
        if threads != self.now:
            numba.set_num_threads(threads)
            self.now = threads

    def restore(self):
        if self.sample is not None:
            numba.set_num_threads(self.threads)
            if self.steps:
                log.debug("threads by the machine's load: %s", ", ".join(
                    f"{steps} steps on {threads}" for threads, steps in sorted(self.steps.items())))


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
