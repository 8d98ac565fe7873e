"""The time loop's thread count chosen by the machine's load (simulation/runtime.py,
ThreadsByLoad): its rule, that the user's own count is left alone, and that a run whose
count changes from step to step ends bit for bit where a one-thread run does."""

import sys
from pathlib import Path

import numba
import numpy as np
import pytest
from scenes import scene

from toystar.simulation import runtime
from toystar.simulation.driver import run_scene
from toystar.simulation.runtime import ThreadsByLoad, numba_threads, threads_for_free_cores

two_threads = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                                 reason="needs numba to have at least 2 threads")


@pytest.mark.parametrize("free, pool, threads", [
    (2.0, 2, 2),    # a quiet 2-core machine: this run's thread and one idle core
    (1.8, 2, 2),    # a little noise from elsewhere
    (1.0, 2, 1),    # beside one busy process
    (0.6, 2, 1),    # beside one busy process per core: this run gets a share of one
    (0.0, 2, 1),
    (14.1, 16, 14),  # 16 cores, two kept busy elsewhere
    (16.0, 4, 4),   # never more than the pool
])
def test_as_many_threads_as_cores_this_run_can_have(free, pool, threads):
    assert threads_for_free_cores(free, pool) == threads


class FakeLoad:
    """runtime._load_sample: a second of wall time a sample, in which `idle` cores
    were idle and this process used `ours`."""

    def __init__(self, idle, ours):
        self.idle, self.ours, self.t = idle, ours, 0.0

    def __call__(self):
        self.t += 1.0
        return self.t, self.idle * self.t, self.ours * self.t


@two_threads
def test_a_loaded_machine_takes_one_thread_and_the_pool_comes_back(monkeypatch):
    before = numba.get_num_threads()
    load = FakeLoad(idle=0.0, ours=0.7)  # beside one busy process per core
    monkeypatch.setattr(runtime, "_load_sample", load)
    monkeypatch.setattr(ThreadsByLoad, "CHECK_SECONDS", 0.0)
    chooser = ThreadsByLoad()
    chooser.tick()
    assert numba.get_num_threads() == 1
    load.idle, load.ours = 1.0, 1.0  # the other processes ended: one core idle beside this run's
    chooser.tick()
    assert numba.get_num_threads() == 2
    load.idle, load.ours = 0.0, 1.3  # one busy process came back, sharing the cores with both threads
    chooser.tick()
    assert numba.get_num_threads() == 1
    chooser.restore()
    assert numba.get_num_threads() == before


@two_threads
def test_a_count_the_user_gave_is_kept(monkeypatch):
    monkeypatch.setattr(runtime, "_load_sample", FakeLoad(idle=0.0, ours=0.5))
    monkeypatch.setattr(ThreadsByLoad, "CHECK_SECONDS", 0.0)
    with numba_threads(2):
        chooser = ThreadsByLoad()
        for _ in range(3):
            chooser.tick()
        assert numba.get_num_threads() == 2
        chooser.restore()


@two_threads
def test_changing_the_count_every_check_changes_no_result(monkeypatch, tmp_path):
    """The production physics (N = 1500: parallel sums and list builds) for 60 steps,
    its thread count switched between 1 and 2 at every step, against the same run
    on one thread: the same bits."""
    s = scene(initial={"N": 1500, "seed": 7}, time={"t_end": 0.6},
              output={"snapshot_interval": 0.0, "plot": False})
    with numba_threads(1):
        one = run_scene({**s, "output": {**s["output"], "dir": str(tmp_path / "one")}})
    counts = []
    real_choose = ThreadsByLoad.choose

    def alternate(self, threads):
        real_choose(self, 1 if self.now == 2 else 2)
        counts.append(self.now)

    monkeypatch.setattr(ThreadsByLoad, "CHECK_SECONDS", 0.0)
    monkeypatch.setattr(ThreadsByLoad, "choose", alternate)
    switched = run_scene({**s, "output": {**s["output"], "dir": str(tmp_path / "switched")}})
    assert {1, 2} <= set(counts) and len(counts) >= 50
    assert switched.state.step == one.state.step == 60
    for name in ("x", "v", "a"):
        assert np.array_equal(getattr(switched.state, name), getattr(one.state, name)), name
    assert np.array_equal(switched.state.fields["density"], one.state.fields["density"])


def test_without_proc_stat_nothing_changes(monkeypatch):
    monkeypatch.setattr(runtime, "_load_sample", lambda: None)
    before = numba.get_num_threads()
    chooser = ThreadsByLoad()
    chooser.tick()
    chooser.restore()
    assert numba.get_num_threads() == before


def test_the_loaded_machine_section_of_the_bench_runs_and_leaves_no_process(tmp_path):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from bench_measurements import loaded_machine

    figures = loaded_machine(str(tmp_path), rounds=1, t_end=0.2)
    assert figures["default"]["all"] and figures["one thread"]["all"]
    assert figures["ratio"] > 0
    assert figures["busy_processes"] >= 1 and figures["busy_left_running"] == 0
