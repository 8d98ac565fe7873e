"""The run's watchdog and its signals: a NaN/Inf or an overflow in a step, an energy
that does not fit in a float, or a time step that cannot reach t_end stops the run
with the last good state written (NumericalError, exit 3); SIGINT/SIGTERM finish the
current step or final file and stop (Interrupted, exit 130). A part of Run
(simulation/run.py), which gives the outputs these methods write."""

import math
import signal

import numpy as np

from toystar.errors import NumericalError, ToystarError
from toystar.simulation.initial import MOST_STEPS
from toystar.simulation.timestep import time_scales


class Interrupted(ToystarError):
    """SIGINT or SIGTERM: the current state was saved."""

    exit_code = 130


class Watchdog:
    """Run's checks and its signal handling (a mixin: it uses Run's snapshot, record,
    write_diagnostics and diagnostics)."""

    def _on_signal(self, signum, frame):
        self.stop_signal = signum

    def stop_if_signalled(self, state, written):
        """Between two final outputs: a SIGINT/SIGTERM received stops here."""
        if self.stop_signal is not None:
            raise Interrupted(f"stopped by signal {signal.Signals(self.stop_signal).name} after the time loop "
                              f"reached t = {state.t:.6g}, while writing the final outputs ({written} written); "
                              f"complete them with 'toystar run --resume {self.outdir}'")

    def _install_signal_handlers(self):
        handlers = {}
        try:
            for signum in (signal.SIGINT, signal.SIGTERM):
                handlers[signum] = signal.signal(signum, self._on_signal)
        except ValueError:  # not the main thread: leave signals alone
            pass
        return handlers

    def _numerical_failure(self, state, backup, bad, what=None, recorded=False, kind="non-finite value (NaN/Inf)"):
        """Stop on a blow-up in the step just taken: particle `bad`'s x, v or a, or `what`
        (a non-finite energy); the state before the step is the last good one."""
        # the effects' fields belong to the failed step: recompute them for the good state
        # (an overflow that raised may raise again there: the snapshot then lacks them)
        try:
            self.system.accelerate(backup)
        except (ArithmeticError, np.linalg.LinAlgError):
            pass
        backup.fields = dict(backup.fields)
        self.snapshot(backup, "last_good.hdf5")
        if not recorded:
            try:
                self.record(state)  # the blow-up itself, for the record
            except (ArithmeticError, np.linalg.LinAlgError):
                pass
        self.write_diagnostics()
        where = (f"particle id {state.ids[bad]} (position {state.x[bad].tolist()})" if what is None
                 else what)
        if what is None and all(np.all(np.isfinite(q[bad])) for q in (state.x, state.v, state.a)):
            # the kick's check found a square past the float range: its energy overflowed
            kind = "overflowing value (x^2 or v^2 past the float range, so its energy)"
        raise NumericalError(
            f"{kind} at step {state.step}, t = {state.t:.6g}, {where}; last good state "
            f"(t = {backup.t:.6g}, step {backup.step}) saved to {self.outdir / 'last_good.hdf5'}")

    def check_energies(self, state, backup):
        """The watchdog on the energies of the row just recorded: a term that overflowed
        (finite positions and velocities whose squares or sums do not fit in a float)
        stops the run like a NaN in x; `backup` is the state before the last step (None
        after the time loop: the run's last snapshot is then the last good state)."""
        row = self.diagnostics.rows[-1]
        bad = [k for k, v in row.items() if k.startswith("E_") and not math.isfinite(v)]
        if not bad:
            return
        if backup is not None:
            self._numerical_failure(state, backup, -1, f"{bad[0]} = {row[bad[0]]} (every position, velocity and "
                                    f"acceleration finite)", recorded=True)
        self.write_diagnostics()
        raise NumericalError(f"non-finite value (NaN/Inf) at step {state.step}, t = {state.t:.6g}, "
                             f"{bad[0]} = {row[bad[0]]}; the last snapshot holds the last good state")

    def _time_step_failure(self, state, dt):
        """Stop when the time step is not a positive finite number, or so small that t_end
        is out of reach (a collapsing Courant step is a blow-up too): the current state is
        the last good one."""
        scales = time_scales(self.effects, state)
        term = min(scales, key=scales.get) if scales else "the scene's dt"
        self.snapshot(state, "last_good.hdf5")
        self.write_diagnostics()
        why = ("not a positive finite number" if not (0.0 < dt < math.inf) else
               f"{(self.scene.time['t_end'] - state.t) / dt:.3g} steps from t_end, more than {MOST_STEPS:.0e}")
        raise NumericalError(
            f"time step dt = {dt:g} at step {state.step}, t = {state.t:.6g}: {why} (set by {term}); "
            f"last good state saved to {self.outdir / 'last_good.hdf5'}")
