"""One run of a study, in a worker process (a local pool's or a Dask worker's): the
run itself (an ordinary toystar run) and its score, the row of the results table."""

import logging
import math
import signal
import tempfile
from pathlib import Path

from toystar.errors import NumericalError
from toystar.tools.study.schema import AXES, TABLE_1, TABLE_1_STAR, RunSpec


def _init_worker(threads):
    # the study's process stops the workers on Ctrl-C (the terminal sends it to the whole
    # process group): a worker ignores it, then takes the signals the study held back
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    import numba
    numba.set_num_threads(threads)
    logging.getLogger("toystar").setLevel(logging.ERROR)  # the study reports stability itself
    _warm_up()


_WORKER_READY = False


def execute_on_worker(spec, threads, *args):
    """execute() in a Dask worker: numba's thread count is per thread, so it is set in
    the task's own thread; the kernels are loaded once per worker process before the
    first timed run."""
    global _WORKER_READY
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    if not _WORKER_READY:
        logging.getLogger("toystar").setLevel(logging.ERROR)
        _warm_up()
        _WORKER_READY = True
    return execute(spec, None, *args)


def _warm_up():
    """Load (or compile) the numba kernels before anything is timed."""
    from toystar.simulation.driver import run_scene
    spec = RunSpec("density", {**TABLE_1, "N": 64, "t_end": 0.02, "eta": 1.0}, [])
    with tempfile.TemporaryDirectory() as tmp:
        run_scene(spec.scene(1), outdir=tmp)


def _energy_errors(outdir, final_total):
    from toystar.io.diagnostics_file import NAME, read_rows
    rows = read_rows(Path(outdir) / NAME)
    e0 = rows[0]["E_total"]
    totals = [r["E_total"] for r in rows] + [final_total]
    return abs(final_total - e0) / abs(e0), max(abs(e - e0) for e in totals) / abs(e0)


def _breathing_error(outdir, lam):
    """max |R(t)/R0 - ODE| of a breathing run (analysis.breathing, on diagnostics.csv's
    r_rms), and its smallest R/R0 (the depth of its first contraction)."""
    from toystar.analysis.breathing import compare_breathing, rms_radius_history
    c = compare_breathing(*rms_radius_history(outdir), TABLE_1_STAR["R"], lam, TABLE_1_STAR["n"])
    return c.max_error, float(c.measured.min())


# the times at which an affine run's error curve is kept in its row (every diagnostics
# row would be thousands of numbers a run; 321 keep the peaks of two periods)
AFFINE_CURVE_POINTS = 321


def _affine_errors(outdir, M):
    """I(t)'s largest relative eigenvalue error against the affine ODE (analysis.affine,
    on diagnostics.csv's second moments; the ODE of the run's own scene.toml): (its
    maximum over the run, its value at the end, the times and the errors of the curve,
    AFFINE_CURVE_POINTS of them)."""
    import numpy as np

    from toystar.analysis.affine import compare_affine, moments_history
    from toystar.io.diagnostics_file import NAME, read_rows
    from toystar.simulation.affine_start import affine_ode
    from toystar.simulation.scene import load_scene
    rows = read_rows(Path(outdir) / NAME)
    t, I, L = moments_history({k: np.array([row[k] for row in rows]) for k in rows[0]})
    done = compare_affine(t, I, L, M, *affine_ode(load_scene(Path(outdir) / "scene.toml")))
    keep = np.unique(np.linspace(0, len(t) - 1, AFFINE_CURVE_POINTS).round().astype(int))
    return (done.max_eigenvalue_error, float(done.eigenvalue_error[-1]), t[keep].tolist(),
            done.eigenvalue_error[keep].tolist())


def execute(spec, outroot, seed, clock, repeats, repeat_below, settled_kinetic, unstable_error):
    """Run spec into outroot/runs/NAME (a temporary folder where outroot is None: a run on
    a cluster's worker) and score it. Its time (time_s) is the time loop's CPU or
    wall-clock time (`clock`); a run shorter than repeat_below seconds is repeated up to
    `repeats` times and its best time kept (the runs are deterministic: only the time
    differs). Returns its row of the results table."""
    if outroot is None:
        with tempfile.TemporaryDirectory(prefix="toystar-study-") as tmp:
            return execute(spec, tmp, seed, clock, repeats, repeat_below, settled_kinetic, unstable_error)
    import numba

    from toystar.simulation.driver import run_scene
    outdir = Path(outroot) / "runs" / spec.name
    v = spec.values
    row = {**{k: v[k] for k in AXES}, "eta": v["eta"], "kind": spec.kind, "name": spec.name,
           "series": " | ".join(spec.series), "reference": spec.reference,
           "threads": numba.get_num_threads(), "note": ""}
    key = "compute_cpu_seconds" if clock == "cpu" else "compute_seconds"
    best = None
    try:
        for _ in range(repeats):
            result = run_scene(spec.scene(seed), outdir=outdir, plot=False, overwrite=True)
            if best is None or result.summary[key] < best.summary[key]:
                best = result
            if result.summary[key] >= repeat_below:
                break
    except NumericalError as exc:
        row.update(status="unstable", note=f"watchdog: {str(exc).split(';')[0]}")
        _prune(outdir)
        return row
    s = best.summary
    e = s["energy"]
    row.update(steps=s["steps"], mean_dt=v["t_end"] / s["steps"], force_passes=s["force_passes"],
               time_s=s[key], wall_s=s["compute_seconds"], cpu_s=s["compute_cpu_seconds"],
               pairs=s["pair_evaluations"],
               neighbours=s["pair_evaluations"] / (2 * s["N"] * s["force_passes"]),
               density_rms=s["density_rms_error"], density_max=s["density_max_error"],
               density_bias=_density_bias(best.state, best.summary),
               kinetic_fraction=e["kinetic"] / abs(e["total"]))
    if spec.kind == "breathing":
        row["energy_error"], row["energy_error_max"] = _energy_errors(outdir, e["total"])
        row["breathing_error"], row["breathing_min"] = _breathing_error(outdir, s["lambda"])
        unstable = not math.isfinite(row["breathing_error"])
        row["status"] = "unstable" if unstable else "ok"
        if unstable:
            row["note"] = "no finite breathing error"
    elif spec.kind == "affine":
        row["energy_error"], row["energy_error_max"] = _energy_errors(outdir, e["total"])
        (row["affine_error"], row["affine_end_error"], row["affine_t"],
         row["affine_curve"]) = _affine_errors(outdir, float(best.state.m.sum()))
        unstable = not math.isfinite(row["affine_error"])
        row["status"] = "unstable" if unstable else "ok"
        if unstable:
            row["note"] = "no finite affine error"
    elif spec.kind == "energy":
        row["energy_error"], row["energy_error_max"] = _energy_errors(outdir, e["total"])
        unstable = not math.isfinite(row["energy_error"]) or row["energy_error"] >= unstable_error
        row["status"] = "unstable" if unstable else "ok"
        if unstable:
            row["note"] = f"energy error {row['energy_error']:.3g} >= {unstable_error:g}"
    elif not math.isfinite(row["density_rms"]):  # (N = 1: no particle inside r < 0.8 R)
        row["status"] = "unscored"
        row["note"] = "no density error: no particle inside r < 0.8 R"
    else:
        settled = row["kinetic_fraction"] < settled_kinetic
        row["status"] = "ok" if settled else "unsettled"
        if not settled:
            row["note"] = f"E_kin/E = {row['kinetic_fraction']:.2g} >= {settled_kinetic:g}: still moving"
    _prune(outdir)
    return row


def _density_bias(state, summary):
    """Mean of (rho_i - rho(r_i)) / rho(0) over r < 0.8 R: the signed part of the error
    (positive: too few neighbours, the self term dominates; negative: smoothing)."""
    import numpy as np

    from toystar.analysis.diagnostics import density_residuals
    from toystar.effects import equilibrium_profile
    attributes = {k: summary[k] for k in ("lambda", "G") if summary.get(k) is not None}
    err = density_residuals(state.x, state.m, state.fields["density"], equilibrium_profile(TABLE_1_STAR, attributes),
                            summary["density_error_radius"])
    return float(np.mean(err))


def _prune(outdir):
    """Keep each run's scene, summary and diagnostics; its snapshots would fill the disk
    (and their XDMF sidecars go with them)."""
    from toystar.simulation.folder import Manifest

    manifest = Manifest.load(outdir)
    if manifest is None:
        return
    pruned = [name for name in manifest.names() if name.endswith((".hdf5", ".xmf")) or name == "final.dat"]
    for name in pruned:
        (Path(outdir) / name).unlink(missing_ok=True)
    manifest.forget(pruned)
