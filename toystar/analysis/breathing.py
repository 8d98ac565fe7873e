"""The breathing mode measured: the star's mass-weighted rms radius over a run, and its
comparison with the exact R(t)/R0 of the breathing ODE (physics.breathing;
docs/physics.md, "The breathing mode")."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from toystar.analysis.diagnostics import rms_radius
from toystar.errors import InputError
from toystar.io.diagnostics_file import NAME as DIAGNOSTICS
from toystar.io.diagnostics_file import read_columns
from toystar.io.snapshots import load_snapshot
from toystar.physics.breathing import breathing_radius, rms_radius_of_profile


def rms_radius_history(outdir):
    """(t, r_rms) of a run's output folder: the mass-weighted rms distance from the
    centre of mass, from diagnostics.csv's r_rms column (one value a diagnostics row),
    or, for a folder written before that column existed, from its snapshots."""
    outdir = Path(outdir)
    if (outdir / DIAGNOSTICS).is_file():
        columns = read_columns(outdir / DIAGNOSTICS)
        if "r_rms" in columns:
            return columns["t"], columns["r_rms"]
    snaps = sorted(outdir.glob("snapshot_*.hdf5"))
    if not snaps:
        raise InputError(f"{outdir}: neither an r_rms column in {DIAGNOSTICS} nor snapshots")
    t, r = [], []
    for path in snaps:
        s = load_snapshot(path)
        x, m = s["Coordinates"], s["Masses"]
        t.append(s.time)
        r.append(rms_radius(x, m, (m[:, None] * x).sum(axis=0) / m.sum()))
    return np.array(t), np.array(r)


@dataclass
class BreathingComparison:
    """A run's R(t)/R0 against the ODE's: t, measured (r_rms/r_rms of the analytic
    equilibrium), ode (started from measured[0], at rest), and their largest distance
    max_error (as a fraction of R0)."""

    t: np.ndarray
    measured: np.ndarray
    ode: np.ndarray
    max_error: float


def compare_breathing(t, r_rms, R0, lam, n, nu=0.0):
    """The run's radius as R(t)/R0 = r_rms(t) / sqrt(3 R0^2/(2n + 5)) (a homologous star
    keeps <r^2>_m = 3R^2/(2n + 5)) against the ODE started from the run's own initial
    ratio, at rest. Starting from the measured ratio, not the nominal stretch, takes
    out the random sample's error in its own rms radius (0.43 % rms at N = 4000), which
    would otherwise show as an error of the dynamics."""
    measured = np.asarray(r_rms) / rms_radius_of_profile(R0, n)
    ode, _ = breathing_radius(t, measured[0], lam, n, nu)
    return BreathingComparison(np.asarray(t), measured, ode, float(np.max(np.abs(measured - ode))))
