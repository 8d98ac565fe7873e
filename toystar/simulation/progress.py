"""A one-line progress bar for long runs on a terminal: simulated time, steps per
second and the estimated time left.

    t = 12.40/20.00 [############........]  62%  1830 steps/s  ETA 0:04

It appears only after ``delay`` seconds of wall time (short runs print nothing),
redraws at most every ``interval`` seconds, and is never created when stderr is not
a terminal or the user asked for quiet (``ProgressBar.for_terminal``). The driver
calls ``update`` after every step, so an update that does not redraw costs one
clock read.
"""

import shutil
import sys
import time


def format_duration(seconds):
    """'m:ss' below an hour, 'h:mm:ss' above."""
    seconds = round(max(seconds, 0.0))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressBar:
    """Progress of a run from t0 to t_end, drawn on ``stream`` with carriage returns.

    The rates are measured from the first step on (not from ``start``), so a first
    step that includes numba compilation does not spoil the estimate for long."""

    def __init__(self, stream=None, delay=2.0, interval=0.25, clock=time.perf_counter):
        self.stream = stream if stream is not None else sys.stderr
        self.delay = delay
        self.interval = interval
        self.clock = clock
        self.shown = False

    @classmethod
    def for_terminal(cls, quiet=False, stream=None, **kwargs):
        """A bar on stream (default stderr) if it is a terminal and not quiet, else None."""
        stream = stream if stream is not None else sys.stderr
        isatty = getattr(stream, "isatty", None)
        if quiet or isatty is None or not isatty():
            return None
        return cls(stream, **kwargs)

    def start(self, t0, t_end):
        self.t0, self.t_end = t0, t_end
        self.wall0 = self.clock()
        self.ref = None  # (wall, t, steps) at the first step: the rates' origin
        self.steps = 0
        self.t = t0
        self.next_draw = self.wall0 + self.delay
        self.shown = False

    def update(self, state):
        self.steps += 1
        self.t = state.t
        now = self.clock()
        if self.ref is None:
            self.ref = (now, state.t, self.steps)
            return
        if now < self.next_draw:
            return
        self.next_draw = now + self.interval
        self._draw(now)

    def rates(self, now):
        """(steps per wall second, simulated time per wall second) since the first step."""
        wall0, t_ref, steps_ref = self.ref
        elapsed = now - wall0
        if elapsed <= 0:
            return 0.0, 0.0
        return (self.steps - steps_ref) / elapsed, (self.t - t_ref) / elapsed

    def line(self, now, done=False):
        """The text of the bar at wall time `now`; `done` puts the total wall time in
        place of the ETA."""
        span = self.t_end - self.t0
        fraction = min(max((self.t - self.t0) / span, 0.0), 1.0) if span > 0 else 1.0
        steps_per_s, sim_per_s = self.rates(now)
        if done:
            tail = f"done in {format_duration(now - self.wall0)}"
        else:
            tail = f"ETA {format_duration((self.t_end - self.t) / sim_per_s) if sim_per_s > 0 else '?'}"
        end = f"{self.t_end:.2f}"
        width = 20
        filled = round(fraction * width)
        return (f"t = {self.t:{len(end)}.2f}/{end} [{'#' * filled}{'.' * (width - filled)}] "
                f"{100 * fraction:3.0f}%  {steps_per_s:.0f} steps/s  {tail}")

    def _draw(self, now, done=False, end=""):
        columns = shutil.get_terminal_size((80, 24)).columns
        text = self.line(now, done)[: max(columns - 1, 10)]
        self.stream.write("\r" + text + "\x1b[K" + end)  # \x1b[K: clear the rest of the line
        self.stream.flush()
        self.shown = True

    def close(self):
        """Finish the line (only if the bar was shown): the final state and the wall time."""
        if not self.shown:
            return
        now = self.clock()
        self._draw(now, done=True, end="\n")
        self.shown = False
