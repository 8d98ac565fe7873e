"""The Run: one simulation of a scene into an output folder, its effects, integrator
and outputs (the snapshots, the diagnostics rows); its time loop is in
simulation/time_loop.py, its watchdog and signals in simulation/watchdog.py."""

import math
import time as wallclock
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from toystar.analysis.diagnostics import energies, moments, second_moments
from toystar.effects import build_effects, equilibrium_profile
from toystar.effects.system import System
from toystar.errors import ConfigError
from toystar.integrators import integrator
from toystar.io.diagnostics_file import NAME as DIAGNOSTICS
from toystar.io.diagnostics_file import DiagnosticsFile
from toystar.io.particles import atomic_write
from toystar.io.snapshots import SnapshotWriter
from toystar.io.xdmf import SERIES, Entry, series_text, with_final
from toystar.simulation.folder import SNAPSHOT_NAME, Manifest, scene_digest
from toystar.simulation.initial import MOST_STEPS
from toystar.simulation.runtime import ThreadsByLoad
from toystar.simulation.time_loop import TimeLoop
from toystar.simulation.watchdog import Watchdog
from toystar.state import State


@dataclass
class RunResult:
    state: State
    outdir: Path
    summary: dict


def _output_timed(method):
    """A Run method whose wall time counts into run.output_seconds."""
    def timed(self, *args):
        t0 = wallclock.perf_counter()
        try:
            return method(self, *args)
        finally:
            self.output_seconds += wallclock.perf_counter() - t0
    timed.__doc__ = method.__doc__
    return timed


class Run(TimeLoop, Watchdog):
    """One simulation of a scene into an output folder."""

    def __init__(self, scene, scene_text, outdir, progress=None):
        self.scene = scene
        self.scene_text = scene_text
        self.outdir = Path(outdir)
        try:
            self.effects = build_effects(scene.effects, scene.star)
        except ConfigError as exc:  # a parameter the effect itself found out of range
            raise ConfigError(f"{scene.source}: {exc}") from None
        self.system = System(self.effects)
        self.integrator = integrator(scene.time["integrator"])
        self.progress = progress
        self.diagnostics = DiagnosticsFile(self.outdir / DIAGNOSTICS)
        self.diagnostics_every = None  # steps between diagnostics rows, fixed for the whole run
        self.stop_signal = None
        # what the effects say of the run, and the equilibrium to compare with, which
        # the effect that knows it gives (Effect.equilibrium)
        self.attributes = self.system.attributes()
        self.profile = equilibrium_profile(scene.star, self.attributes)
        self.writer = SnapshotWriter(scene, scene_text, self.attributes)
        self.output_seconds = 0.0  # wall time in snapshots and diagnostics (_output_timed)
        self.manifest = Manifest(self.outdir, scene_digest(scene_text))  # (a resume puts the folder's here)
        # the numbered snapshots written, as their XDMF sidecar describes them (a resume
        # puts the folder's here)
        self.series = []
        # from here, so that the loop's first steps already have a measured load
        self.threads_by_load = ThreadsByLoad()

    def _wrote(self, name):
        """Called right after each output file (`name`, in the output folder) is written
        and closed: an extension point, a no-op here. The fault-injection tests hook it
        (tests/fault_launcher.py) to stop the process at that chosen moment."""

    # -- outputs -----------------------------------------------------------------
    @_output_timed
    def snapshot(self, state, name):
        fields, restart = {}, {}
        for effect in self.effects:
            fields.update(effect.snapshot_fields(state))
            restart.update(effect.restart_data())
        if self.diagnostics_every is not None:
            restart["diagnostics_every"] = np.int64(self.diagnostics_every)
        self.manifest.add(name)
        arrays = self.writer.write(self.outdir / name, state, fields, restart)
        self._wrote(name)
        if SNAPSHOT_NAME.fullmatch(name):
            self.series.append(Entry.of(name, state.t, arrays))
            self.write_series()

    @_output_timed
    def write_series(self, final=None):
        """snapshot.xmf, the series of the snapshots written so far (with final.hdf5's
        Entry `final`, where its time is not the last snapshot's): written again whole
        after each snapshot, so that it is always complete, as SWIFT's is."""
        self.manifest.add(SERIES)
        with atomic_write(self.outdir / SERIES) as tmp:
            tmp.write_text(series_text(with_final(self.series, final)))
        self._wrote(SERIES)

    @_output_timed
    def record(self, state):
        with np.errstate(over="ignore", invalid="ignore"):  # a run blowing up records inf
            com, momentum, outer, kinetic, rms = moments(state, with_kinetic=True)
            e = energies(state, self.effects, kinetic)
        row = {"t": state.t, "step": state.step, **{f"E_{k}": v for k, v in e.items()},
               **{f"E_lost_{k}": v for k, v in self.system.losses().items()},
               "com_x": com[0], "com_y": com[1], "com_z": com[2],
               "p_x": momentum[0], "p_y": momentum[1], "p_z": momentum[2],
               "rho_max": float(np.max(state.fields["density"])) if "density" in state.fields else math.nan,
               "r_outer": outer, "r_rms": rms, **second_moments(state.x, state.v, state.m, com, momentum)}
        self.diagnostics.append(row)

    def set_diagnostics_every(self, state, saved=None):
        """[output] diagnostics_every, or about 400 diagnostics rows over the run; a resumed
        run keeps the saved cadence."""
        if saved is not None:
            self.diagnostics_every = int(saved)
        elif self.scene.output["diagnostics_every"] != "auto":
            self.diagnostics_every = self.scene.output["diagnostics_every"]
        else:
            t_end = self.scene.time["t_end"]
            # (a collapsing dt is the watchdog's to stop: the cadence stays a sane integer)
            self.diagnostics_every = max(1, min(MOST_STEPS, round(t_end / (self._dt_guess(state) * 400))))

    @_output_timed
    def write_diagnostics(self):
        self.manifest.add(DIAGNOSTICS)
        self.diagnostics.write()
        self._wrote(DIAGNOSTICS)
