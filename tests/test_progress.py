"""The progress bar: rates and ETA from the clock, silent where it should be."""

import io

from toystar.simulation.progress import ProgressBar, format_duration
from toystar.state import State


class Terminal(io.StringIO):
    def isatty(self):
        return True


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def _state(t):
    return State(x=[[0.0, 0.0, 0.0]], v=[[0.0, 0.0, 0.0]], m=[1.0], ids=[1], t=t)


def test_rates_and_eta_come_from_the_steps_after_the_first():
    """Steps of dt = 0.01 every 2 ms of wall time after a slow first step (compilation):
    500 steps/s, 5 simulated time units per second, so t = 8 of 20 leaves 2.4 s."""
    clock, out = Clock(), Terminal()
    bar = ProgressBar(out, delay=2.0, interval=0.25, clock=clock)
    bar.start(0.0, 20.0)
    clock.now += 1.5  # the first step compiles
    bar.update(_state(0.01))
    step = 1
    while step < 800:
        step += 1
        clock.now += 0.002
        bar.update(_state(0.01 * step))
    assert out.getvalue()  # past the 2 s delay: drawn
    steps_per_s, sim_per_s = bar.rates(clock.now)
    assert abs(steps_per_s - 500.0) < 1e-6 and abs(sim_per_s - 5.0) < 1e-6
    line = bar.line(clock.now)
    assert " 40%" in line and "500 steps/s" in line and "ETA 0:02" in line
    assert line.startswith("t =  8.00/20.00")
    bar.close()
    last = out.getvalue().split("\r")[-1]
    assert "done in 0:03" in last and last.endswith("\n")  # 1.5 s + 799 steps of 2 ms


def test_short_runs_print_nothing_and_redraws_are_throttled():
    clock, out = Clock(), Terminal()
    bar = ProgressBar(out, delay=2.0, interval=0.25, clock=clock)
    bar.start(0.0, 1.0)
    for step in range(1, 100):
        clock.now += 0.01  # 1 s in all: under the delay
        bar.update(_state(0.01 * step))
    bar.close()
    assert out.getvalue() == ""
    bar.start(0.0, 10.0)
    for step in range(1, 1001):
        clock.now += 0.01  # 10 s: drawn every 0.25 s after the first 2 s
        bar.update(_state(0.01 * step))
    assert 28 <= out.getvalue().count("\r") <= 34


def test_no_bar_off_a_terminal_or_when_quiet():
    assert ProgressBar.for_terminal(stream=io.StringIO()) is None
    assert ProgressBar.for_terminal(quiet=True, stream=Terminal()) is None
    assert isinstance(ProgressBar.for_terminal(stream=Terminal()), ProgressBar)


def test_durations():
    assert format_duration(59.6) == "1:00"
    assert format_duration(3725) == "1:02:05"
