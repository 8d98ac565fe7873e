"""The time loop: steps from the state's t to t_end, each checked by the watchdog, with
the diagnostics rows, the snapshots and the signal check between steps. A part of Run
(simulation/run.py)."""

import math
import signal

import numpy as np

from toystar.simulation.initial import MOST_STEPS
from toystar.simulation.timestep import choose_dt
from toystar.simulation.watchdog import Interrupted
from toystar.state import State


class TimeLoop:
    """Run's time loop (a mixin: it uses Run's effects, system, integrator, outputs and
    the Watchdog's checks)."""

    def evolve(self, state):
        """Advance state to t_end, writing snapshots every snapshot_interval."""
        t_end = self.scene.time["t_end"]
        interval = self.scene.output["snapshot_interval"]
        index = int(math.floor(state.t / interval + 1e-9)) + 1 if interval > 0 else None
        backup = State(x=state.x.copy(), v=state.v.copy(), m=state.m, ids=state.ids,
                       a=state.a.copy(), t=state.t, step=state.step,
                       h=None if state.h is None else state.h.copy())
        if self.diagnostics_every is None:
            self.set_diagnostics_every(state)
        handlers = self._install_signal_handlers()
        try:
            while state.t < t_end:
                try:
                    index = self._step(state, backup, index, interval, t_end)
                except (ArithmeticError, np.linalg.LinAlgError) as exc:  # an overflow numba or Python raised
                    self._numerical_failure(state, backup, -1, f"{exc.__class__.__name__} ({exc}) in the step",
                                            kind="overflow")
                self.threads_by_load.tick()
        finally:
            self.threads_by_load.restore()
            for signum, handler in handlers.items():
                signal.signal(signum, handler)

    def _step(self, state, backup, index, interval, t_end):
        """One step, its diagnostics, snapshot and signal check; returns the next snapshot's index."""
        snap_t = self._snapshot_time(index, interval, t_end)
        target = min(snap_t, t_end)
        dt = choose_dt(self.scene, self.effects, state)
        if not (0.0 < dt < math.inf) or (t_end - state.t) / dt > MOST_STEPS:
            self._time_step_failure(state, dt)
        # land exactly on the target when within round-off of one step (t accumulates
        # round-off over many steps, which must not cost a sliver of an extra step)
        landing = target - state.t <= dt * (1.0 + 1e-6)
        if landing:
            dt = target - state.t
        # the integrator copies x and v into the backup in its first pass (backup.a
        # is recomputed from x on a failure) and checks them in its last
        backup.t, backup.step = state.t, state.step
        bad = self.integrator(state, self.system, dt, backup)
        state.step += 1
        state.t = target if landing else state.t + dt
        if bad >= 0:
            self._numerical_failure(state, backup, bad)
        self.system.after_step(state, dt)
        if state.step % self.diagnostics_every == 0:
            self.record(state)
            self.check_energies(state, backup)
        if self.progress is not None:
            self.progress.update(state)
        if landing and index is not None and target == snap_t:
            # the history first: a run killed between the two resumes from the
            # previous snapshot and takes the rows up to it
            self.write_diagnostics()
            self.snapshot(state, f"snapshot_{index:04d}.hdf5")
            index += 1
        if self.stop_signal is not None:
            self.write_diagnostics()
            self.snapshot(state, "interrupted.hdf5")
            raise Interrupted(f"stopped by signal {signal.Signals(self.stop_signal).name} at "
                              f"t = {state.t:.6g} (step {state.step}); state saved to "
                              f"{self.outdir / 'interrupted.hdf5'}; continue with "
                              f"'toystar run --resume {self.outdir}'")
        return index

    @staticmethod
    def _snapshot_time(index, interval, t_end):
        """The time of snapshot `index` (inf without snapshots); one that misses t_end by
        round-off only (3 x 0.2 = 0.6000000000000001) is taken at t_end."""
        if index is None:
            return math.inf
        t = index * interval
        return t_end if abs(t - t_end) <= 1e-9 * interval else t

    def _dt_guess(self, state):
        dt = choose_dt(self.scene, self.effects, state)
        return dt if dt > 0 and math.isfinite(dt) else self.scene.time["t_end"] / 100
