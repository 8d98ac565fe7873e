"""The accuracy-cost study: a sweep of resolution, time step, integrator and kernel,
each run timed and scored, so that a user sees what each step toward the analytic
star costs (``toystar study``).

A study file (``toystar/studies/default.toml`` is the built-in one) lists series of
runs. Three kinds of run answer three questions:

- ``[[density]]``: how close does the relaxed star get to the analytic profile?
  Table 1's star, relaxed with the stronger damping of ``[relax]``; scored by the
  rms and max of (rho_i - rho(r_i)) / rho(0) over r < 0.8 R.
- ``[[energy]]``: how well does the integrator follow the dynamics? Table 1's
  star without damping (nu = 0), scored by |E(t_end) - E(0)| / |E(0)|.
- ``[[breathing]]``: how well does the star follow an exact nonlinear solution? The
  built-in ``breathing`` scene (the analytic n = 1 profile stretched by 1.15, at rest,
  nu = 0, four periods), scored by max |R(t)/R0 - ODE| over the run
  (:func:`toystar.analysis.breathing.compare_breathing` on the rms radius of
  diagnostics.csv).

Every run is an ordinary toystar run (:func:`toystar.simulation.driver.run_scene`), made in a
process pool; a run the watchdog stops, or whose energy error reaches
``[undamped] unstable_error``, is recorded as unstable. The findings (fitted orders,
cheapest runs, the Pareto front) are computed in :mod:`toystar.analysis.study_findings` and
drawn by :mod:`toystar.figures.study_plots`.
"""

import csv
import itertools
import json
import logging
import math
import os
import shutil
import tempfile
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from importlib import resources
from multiprocessing import get_context
from pathlib import Path

from toystar.errors import ConfigError, NumericalError, ToystarError
from toystar.integrators import INTEGRATORS
from toystar.io.particles import atomic_write
from toystar.physics import KERNELS
from toystar.schema import Param, non_negative, one_of, positive, read_table
from toystar.simulation.scene import dump_toml, load_scene, parse_scene, read_toml, table_1

log = logging.getLogger("toystar")

# The sheet's Table 1 (the built-in toystar scene): every run starts from it.
_T1 = table_1()
TABLE_1_STAR = _T1["star"]
TABLE_1 = {"N": _T1["initial"]["N"], "h": _T1["effects"]["pressure"]["h"],
           "kernel": _T1["effects"]["pressure"]["kernel"], "integrator": _T1["time"]["integrator"],
           "dt": _T1["time"]["dt"], "courant": _T1["time"]["courant"], "nu": _T1["effects"]["damping"]["nu"],
           "t_end": _T1["time"]["t_end"], "gravity": "linear", "smoothing": "fixed",
           "viscosity": 0.0, "adaptive_eta": 2.2, "distribution": "ball"}
# The built-in breathing scene: the [[breathing]] runs' start, duration and step.
_BREATHING = load_scene("breathing").raw
BREATHING = {"t_end": _BREATHING["time"]["t_end"], "dt": _BREATHING["time"]["dt"],
             "distribution": _BREATHING["initial"]["distribution"], "stretch": _BREATHING["initial"]["stretch"]}
assert _BREATHING["star"] == TABLE_1_STAR, "the breathing scene's star is Table 1's"

STUDY = {
    "seed": Param("int", 42, "random seed of the initial ball", non_negative),
    "N0": Param("int", 1000, 'reference N of h = "scaled"', positive),
    "h0": Param("float", 0.2, 'h at N0 of h = "scaled"', positive),
    "repeats": Param("int", 3, "runs of a short configuration; its wall time is the best", positive),
    "clock": Param("str", "cpu", 'the time a run costs: "cpu" (its CPU time: on one numba '
                   'thread, the wall time it takes on an idle core, whatever else the machine '
                   'runs) or "wall" (wall-clock time)', one_of("cpu", "wall")),
    "repeat_below": Param("float", 1.0, "a run whose time loop took less than this many seconds "
                          "is repeated (the shortest runs are the noisiest)", non_negative),
}
OUTPUT = {"dir": Param("path", "study-output", "output folder")}
RELAX = {
    "nu": Param("float", 2.0, "damping of the density runs", non_negative),
    "t_end": Param("float", 6.0, "duration of the density runs", positive),
    "dt": Param(("float", "auto"), "auto", 'time step of the density runs, or "auto"', positive),
    "courant": Param("float", 0.3, 'Courant factor of dt = "auto"', positive),
    "settled_kinetic": Param("float", 1e-3, "a density run is settled when its final kinetic "
                             "energy is below this fraction of its total energy", positive),
}
UNDAMPED = {
    "t_end": Param("float", 1.0, "the fixed time of the energy error", positive),
    "unstable_error": Param("float", 0.1, "energy error from which a run counts as unstable",
                            positive),
}
FINDINGS = {  # lists of positive numbers: key -> default
    "density_targets": [0.05, 0.02, 0.01],   # rms density errors to reach
    "energy_targets": [1e-3, 1e-5, 1e-7],    # energy errors to reach
    "breathing_targets": [0.05, 0.02, 0.01],  # breathing errors (max |R/R0 - ODE|) to reach
}
# The axes a series may vary; a value not given is Table 1's (or [relax]'s).
AXES = {
    "N": Param("int", None, "number of particles", positive),
    "h": Param("float", None, 'smoothing length, or "scaled"', positive),
    "eta": Param("float", None, 'h = eta h0 (N/N0)^(-1/3) when h = "scaled"', positive),
    "kernel": Param("str", None, "kernel", one_of(*KERNELS)),
    "integrator": Param("str", None, "integrator", one_of(*INTEGRATORS)),
    "dt": Param(("float", "auto"), None, 'time step, or "auto"', positive),
    "courant": Param("float", None, 'Courant factor of dt = "auto"', positive),
    "nu": Param("float", None, "damping coefficient", non_negative),
    "t_end": Param("float", None, "duration of the run", positive),
    "gravity": Param("str", None, '"linear" (a = -lambda x, the sheet\'s) or "self" (self-gravity '
                     'by the tree, G = "auto": the same star in equilibrium)', one_of("linear", "self")),
    "smoothing": Param("str", None, '"fixed" (every H = h, the sheet\'s) or "adaptive" (H_i = adaptive_eta '
                       '(m_i/rho_i)^(1/3), grad-h terms; h still names the run)', one_of("fixed", "adaptive")),
    "adaptive_eta": Param("float", None, 'eta of smoothing = "adaptive": about 4 pi/3 eta^3 neighbours (2.2: 45)',
                          positive),
    "viscosity": Param("float", None, "alpha of the artificial viscosity (Monaghan 1997, beta = 2 alpha); 0: none, "
                       "the sheet's", non_negative),
    "distribution": Param("str", None, 'the initial particles: "ball" (uniform in the ball, the sheet\'s), "profile" '
                          '(a random sample of the analytic profile, the breathing scene\'s) or "lattice" (a '
                          'stretch-mapped fcc lattice on it)', one_of("ball", "profile", "lattice")),
}
SERIES_KEYS = {"name", "fit", "fit_range", "quick", "reference"}
KINDS = ("density", "energy", "breathing")
TOP = {"title", "study", "output", "relax", "undamped", "findings", *KINDS}

ROW_FIELDS = ["kind", "name", "series", "status", "N", "h", "eta", "kernel", "integrator", "dt",
              "courant", "nu", "t_end", "gravity", "smoothing", "adaptive_eta", "viscosity", "steps", "mean_dt",
              "force_passes", "time_s", "wall_s", "cpu_s", "pairs",
              "neighbours", "threads", "density_rms", "density_max", "density_bias", "kinetic_fraction",
              "energy_error", "energy_error_max", "distribution", "breathing_error", "breathing_min",
              "reference", "note"]


@dataclass
class Series:
    kind: str
    name: str
    axes: dict            # axis -> list of values
    fit: str | None = None
    fit_range: tuple | None = None
    quick: dict | bool = field(default_factory=dict)
    reference: bool = False


@dataclass
class Study:
    source: str
    text: str
    title: str
    study: dict
    output: dict
    relax: dict
    undamped: dict
    findings: dict
    series: list


@dataclass
class RunSpec:
    """One run: its kind, its resolved values (every axis), the series it belongs to."""

    kind: str
    values: dict
    series: list
    reference: bool = False

    @property
    def name(self):
        v = self.values
        dt = f"C{v['courant']:g}" if v["dt"] == "auto" else f"dt{v['dt']:g}"
        return (f"{self.kind}-N{v['N']}-h{v['h']:.4g}-{v['kernel']}-{v['integrator']}-{dt}"
                f"-nu{v['nu']:g}-t{v['t_end']:g}" + ("-selfgravity" if v["gravity"] == "self" else "")
                + (f"-adaptive{v['adaptive_eta']:g}" if v["smoothing"] == "adaptive" else "")
                + (f"-visc{v['viscosity']:g}" if v["viscosity"] > 0 else "")
                + (f"-{v['distribution']}" if v["distribution"] != "ball" else ""))

    def scene(self, seed):
        """The scene dict of this run: Table 1 with this run's values."""
        v = self.values
        effects = {"pressure": {"h": v["h"], "kernel": v["kernel"]}}
        if v["smoothing"] == "adaptive":
            effects["pressure"] = {"h": "adaptive", "eta": v["adaptive_eta"], "kernel": v["kernel"]}
        if v["gravity"] == "self":
            effects["self_gravity"] = {"G": "auto"}
        else:
            effects["linear_gravity"] = {"lambda": "auto"}
        if v["nu"] > 0:
            effects["damping"] = {"nu": v["nu"]}
        if v["viscosity"] > 0:
            effects["viscosity"] = {"alpha": v["viscosity"], "beta": 2.0 * v["viscosity"]}
        initial = {"N": v["N"], "seed": seed}
        if v["distribution"] != "ball":
            initial["distribution"] = v["distribution"]
        if self.kind == "breathing":
            initial["stretch"] = BREATHING["stretch"]
        return {"title": self.name, "star": dict(TABLE_1_STAR), "initial": initial,
                "time": {"t_end": v["t_end"], "dt": v["dt"], "courant": v["courant"],
                         "integrator": v["integrator"]},
                "output": {"dir": "output", "snapshot_interval": 0.0, "plot": False},
                "effects": effects}

    def cost_estimate(self):
        """Relative cost (pair terms ~ N neighbours steps), for scheduling only."""
        v = self.values
        R = TABLE_1_STAR["R"]
        neighbours = v["N"] * (v["h"] / R) ** 3 + 1.0
        dt = v["dt"] if v["dt"] != "auto" else v["courant"] * v["h"] / 0.7  # c ~ 0.7
        passes = 3 if v["integrator"] == "yoshida4" else 1
        return v["N"] * neighbours * passes * v["t_end"] / dt


# -- reading a study file ------------------------------------------------------------

def builtin_study():
    return Path(str(resources.files("toystar") / "studies" / "default.toml"))


def _check_floats(table, key, where, source):
    values = table.get(key)
    if values is None:
        return
    if not (isinstance(values, list) and values and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0 for x in values)):
        raise ConfigError(f"{source}: {where} {key} must be a list of positive numbers, got {values!r}")


def _read_axes(table, where, source):
    axes = {}
    for key, value in table.items():
        values = value if isinstance(value, list) else [value]
        if not values:
            raise ConfigError(f"{source}: {where} {key} is an empty list")
        checked = []
        for v in values:
            if key == "h" and v == "scaled":
                checked.append(v)
                continue
            checked.append(read_table({key: v}, {key: AXES[key]}, where, source)[key])
        axes[key] = checked
    return axes


def _read_series(kind, k, raw, source):
    where = f"[[{kind}]] #{k + 1}"
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: {where} must be a table")
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{source}: {where} needs a name (a string)")
    where = f"[[{kind}]] '{name}'"
    unknown = [key for key in raw if key not in AXES and key not in SERIES_KEYS]
    if unknown:
        raise ConfigError(f"{source}: {where} unknown key '{unknown[0]}' "
                          f"(valid: {', '.join(list(AXES) + sorted(SERIES_KEYS))})")
    if kind in ("energy", "breathing") and "nu" in raw:
        raise ConfigError(f"{source}: {where} nu: {kind} runs are undamped (nu = 0)")
    if kind == "breathing" and "gravity" in raw:
        raise ConfigError(f"{source}: {where} gravity: breathing runs are under linear gravity "
                          "(the breathing ODE's)")
    axes = _read_axes({key: v for key, v in raw.items() if key in AXES}, where, source)
    if "eta" in axes and axes.get("h", ["scaled"]) != ["scaled"]:
        raise ConfigError(f"{source}: {where} eta needs h = \"scaled\"")
    fit = raw.get("fit")
    if fit is not None and fit not in AXES:
        raise ConfigError(f"{source}: {where} fit must name an axis ({', '.join(AXES)}), got {fit!r}")
    if fit is not None and len(axes.get(fit, [])) < 2 and not (
            fit in ("h", "N") and "N" in axes and axes.get("h") == ["scaled"]):
        raise ConfigError(f"{source}: {where} fit = '{fit}' needs at least two values of {fit}")
    fit_range = raw.get("fit_range")
    if fit_range is not None:
        _check_floats(raw, "fit_range", where, source)
        if len(fit_range) != 2 or fit_range[0] >= fit_range[1]:
            raise ConfigError(f"{source}: {where} fit_range must be [low, high], got {fit_range!r}")
    quick = raw.get("quick", {})
    if quick is not False:
        if not isinstance(quick, dict):
            raise ConfigError(f"{source}: {where} quick must be a table of axes or false")
        bad = [key for key in quick if key not in axes]
        if bad:
            raise ConfigError(f"{source}: {where} quick.{bad[0]}: not an axis of this series")
        quick = _read_axes(quick, f"{where} quick", source)
    reference = raw.get("reference", False)
    if not isinstance(reference, bool):
        raise ConfigError(f"{source}: {where} reference must be true or false")
    return Series(kind, name, axes, fit, tuple(fit_range) if fit_range else None, quick, reference)


def load_study(path=None):
    """The study of a file (default: the built-in study), checked; ConfigError names
    the file and the key of the first problem."""
    path = Path(path) if path is not None else builtin_study()
    raw, text = read_toml(path, "study")
    source = str(path)
    unknown = [k for k in raw if k not in TOP]
    if unknown:
        raise ConfigError(f"{source}: unknown section or key '{unknown[0]}' (valid: {', '.join(sorted(TOP))})")
    if not isinstance(raw.get("title", ""), str):
        raise ConfigError(f"{source}: title must be a string")
    findings_raw = raw.get("findings", {})
    if not isinstance(findings_raw, dict):
        raise ConfigError(f"{source}: [findings] must be a table")
    unknown = [k for k in findings_raw if k not in FINDINGS]
    if unknown:
        raise ConfigError(f"{source}: [findings] unknown key '{unknown[0]}' (valid: {', '.join(FINDINGS)})")
    for key in FINDINGS:
        _check_floats(findings_raw, key, "[findings]", source)
    findings = {k: findings_raw.get(k, default) for k, default in FINDINGS.items()}
    series = []
    for kind in KINDS:
        raws = raw.get(kind, [])
        if not isinstance(raws, list):
            raise ConfigError(f"{source}: [[{kind}]] must be an array of tables")
        series += [_read_series(kind, k, r, source) for k, r in enumerate(raws)]
    if not series:
        raise ConfigError(f"{source}: no [[density]], [[energy]] or [[breathing]] series")
    names = [(s.kind, s.name) for s in series]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup:
        raise ConfigError(f"{source}: two [[{dup[0]}]] series are named '{dup[1]}'")
    return Study(source=source, text=text, title=raw.get("title", "toystar study"),
                 study=read_table(raw.get("study", {}), STUDY, "[study]", source),
                 output=read_table(raw.get("output", {}), OUTPUT, "[output]", source),
                 relax=read_table(raw.get("relax", {}), RELAX, "[relax]", source),
                 undamped=read_table(raw.get("undamped", {}), UNDAMPED, "[undamped]", source),
                 findings=findings, series=series)


# -- the runs of a study -----------------------------------------------------------

def _defaults(study, kind):
    base = dict(TABLE_1)
    if kind == "density":
        base.update(nu=study.relax["nu"], t_end=study.relax["t_end"], dt=study.relax["dt"],
                    courant=study.relax["courant"])
    elif kind == "breathing":
        base.update(nu=0.0, t_end=BREATHING["t_end"], dt=BREATHING["dt"], distribution=BREATHING["distribution"])
    else:
        base.update(nu=0.0, t_end=study.undamped["t_end"])
    return base


def _resolve(study, kind, combo):
    values = _defaults(study, kind)
    values["N"] = study.study["N0"]
    values["h"] = study.study["h0"]
    values.update({k: v for k, v in combo.items() if k != "eta"})
    scaled_h = study.study["h0"] * (values["N"] / study.study["N0"]) ** (-1.0 / 3.0)
    if values["h"] == "scaled":
        values["h"] = combo.get("eta", 1.0) * scaled_h
    values["h"] = float(f"{values['h']:.6g}")  # a name and a key that read the same everywhere
    values["eta"] = float(f"{values['h'] / scaled_h:.4g}")
    return values


def expand(study, quick=False):
    """The distinct runs of the study (a run named by several series is made once),
    each with the list of series it belongs to."""
    runs = {}
    for s in study.series:
        if quick and s.quick is False:
            continue
        axes = {**s.axes, **(s.quick if quick else {})}
        keys = list(axes)
        for combo in itertools.product(*(axes[k] for k in keys)):
            spec = RunSpec(s.kind, _resolve(study, s.kind, dict(zip(keys, combo))), [s.name], s.reference)
            if spec.name in runs:
                runs[spec.name].series.append(s.name)
                runs[spec.name].reference |= s.reference
            else:
                runs[spec.name] = spec
    return list(runs.values())


def check_scenes(study, specs):
    """Every run's scene as toystar checks it, before anything runs: a value the study
    allows but a scene does not (a Courant factor above 0.5, say) is a ConfigError
    naming the study file and the series."""
    for spec in specs:
        try:
            parse_scene(tomllib.loads(dump_toml(spec.scene(study.study["seed"]))),
                        f"[[{spec.kind}]] '{spec.series[0]}'")
        except ConfigError as exc:
            raise ConfigError(f"{study.source}: {exc}") from None


# -- one run (in a worker process) -------------------------------------------------

def _init_worker(threads):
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
    elif spec.kind == "energy":
        row["energy_error"], row["energy_error_max"] = _energy_errors(outdir, e["total"])
        unstable = not math.isfinite(row["energy_error"]) or row["energy_error"] >= unstable_error
        row["status"] = "unstable" if unstable else "ok"
        if unstable:
            row["note"] = f"energy error {row['energy_error']:.3g} >= {unstable_error:g}"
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
    """Keep each run's scene, summary and diagnostics; its snapshots would fill the disk."""
    from toystar.simulation.folder import Manifest

    manifest = Manifest.load(outdir)
    if manifest is None:
        return
    pruned = [name for name in manifest.names() if name.endswith(".hdf5") or name == "final.dat"]
    for name in pruned:
        (Path(outdir) / name).unlink(missing_ok=True)
    manifest.forget(pruned)


# -- the whole study ---------------------------------------------------------------

def available_cpus():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


class StudyInterrupted(ToystarError):
    """Ctrl-C (or SIGTERM) during a study: the pool is stopped, nothing summarised."""

    exit_code = 130


@dataclass
class StudyResult:
    rows: list
    findings: dict
    outdir: Path
    text: str


def run_study(study, outdir=None, quick=False, jobs=None, scheduler=None, fresh=False):
    """Run every run of the study, then write the tables, findings and figures. Runs go
    to a pool of `jobs` local processes (default: one per core, each with cores/jobs
    numba threads), or with `scheduler` (an address) to a Dask distributed cluster, one
    numba thread a run. A run finished earlier into the same folder with the same
    values, settings and code is reused (its row is kept in runs/NAME/row.json), so a
    study cut short by Ctrl-C or a lost scheduler goes on where it stopped; `fresh`
    runs everything again."""
    from toystar.analysis.study_findings import compute_findings, findings_markdown
    from toystar.figures.study_plots import breathing_plot, convergence_plot, energy_plot, pareto_plot
    from toystar.simulation.folder import prepare_outdir

    specs = sorted(expand(study, quick), key=RunSpec.cost_estimate, reverse=True)
    check_scenes(study, specs)
    outdir = prepare_outdir(outdir or study.output["dir"])
    args = (study.study["seed"], study.study["clock"], study.study["repeats"], study.study["repeat_below"],
            study.relax["settled_kinetic"], study.undamped["unstable_error"])
    runs = outdir / "runs"
    if fresh:
        shutil.rmtree(runs, ignore_errors=True)
    rows, todo = [], []
    for spec in specs:
        row = _saved_row(runs / spec.name, _run_key(spec, args))
        if row is None:
            todo.append(spec)
        else:  # the series a run belongs to are this study's
            rows.append({**row, "series": " | ".join(spec.series), "reference": spec.reference})
    if rows:
        log.info("%d of %d runs reused from %s (finished earlier with the same values and code; "
                 "--fresh runs them again)", len(rows), len(specs), runs)

    def finished(spec, row):
        _save_row(runs / spec.name, _run_key(spec, args), row)
        rows.append(row)
        log.info("[%d/%d] %s: %s", len(rows), len(specs), row["name"], _describe(row))

    if todo and scheduler is not None:
        _run_on_cluster(todo, scheduler, args, finished, len(specs) - len(todo), len(specs), runs)
    elif todo:
        _run_locally(todo, jobs, study, outdir, args, finished, len(specs), runs)
    order = {spec.name: k for k, spec in enumerate(sorted(specs, key=lambda s: (s.kind, s.name)))}
    rows.sort(key=lambda r: order[r["name"]])
    findings = compute_findings(rows, study, quick)
    text = findings_markdown(findings, study, quick)
    _write_table_csv(outdir / "results.csv", rows)
    _write_text(outdir / "results.json", json.dumps(rows, indent=1) + "\n")
    _write_text(outdir / "results.md", results_markdown(rows))
    _write_text(outdir / "findings.md", text)
    _write_text(outdir / "findings.json", json.dumps(findings, indent=2, default=float) + "\n")
    _write_text(outdir / "study.toml", study.text)
    pareto_plot(outdir / "pareto.png", rows, findings)
    energy_plot(outdir / "energy.png", rows, findings)
    convergence_plot(outdir / "convergence.png", rows, findings)
    breathing_plot(outdir / "breathing.png", rows, findings)
    return StudyResult(rows, findings, outdir, text)


def _run_key(spec, args):
    """What a run's row depends on: its values, the study's run settings, the code."""
    import hashlib

    from toystar.io.source import source_digest
    text = json.dumps({"values": spec.values, "kind": spec.kind, "settings": args, "code": source_digest()},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _saved_row(folder, key):
    try:
        saved = json.loads((folder / "row.json").read_text())
    except (OSError, ValueError):
        return None
    return saved.get("row") if isinstance(saved, dict) and saved.get("key") == key else None


def _save_row(folder, key, row):
    folder.mkdir(parents=True, exist_ok=True)
    _write_text(folder / "row.json", json.dumps({"key": key, "row": row}, indent=1) + "\n")


def _run_locally(specs, jobs, study, outdir, args, finished, total, runs):
    from toystar.simulation.driver import Interrupted

    cpus = available_cpus()
    jobs = max(1, min(jobs or cpus, len(specs)))
    threads = max(1, cpus // jobs)
    log.info("%s: %d runs in %d processes x %d numba threads, into %s/", study.title, len(specs), jobs,
             threads, outdir)
    if study.study["clock"] == "cpu" and threads > 1:
        log.warning("clock = \"cpu\" with %d numba threads per run: a run's time is the CPU time of "
                    "all its threads, more than its wall time", threads)
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn"),
                               initializer=_init_worker, initargs=(threads,))
    done = total - len(specs)
    try:
        futures = {pool.submit(execute, spec, outdir, *args): spec for spec in specs}
        for future in as_completed(futures):
            finished(futures[future], future.result())
            done += 1
    except (KeyboardInterrupt, Interrupted):  # Ctrl-C reaches the workers' runs too
        pool.shutdown(wait=False, cancel_futures=True)
        raise StudyInterrupted(f"study interrupted after {done} of {total} runs; no tables or figures "
                               f"written (the finished runs are kept in {runs}: run the study again "
                               f"to do the rest)") from None
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


class _TaskFailed(Exception):
    def __init__(self, error, trace):
        self.error, self.trace = error, trace


class SchedulerError(ToystarError):
    """The Dask scheduler could not be reached, or went away during the study."""


def _run_on_cluster(specs, address, args, finished, done, total, runs):
    """The runs on the Dask cluster at `address`, each a task of one numba thread (give
    the workers one thread each for CPU-time clocks); rows come back to this process,
    which keeps them as they arrive."""
    try:
        from distributed import Client
        from distributed import as_completed as completed
    except ImportError:
        raise ConfigError(f"--scheduler {address}: the cluster needs dask.distributed "
                          "(pip install 'toystar[cluster]')") from None
    # dask logs a lost connection with a traceback of its own: the one line below says it
    for name in ("distributed", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    try:
        client = Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else "no answer"
        raise SchedulerError(f"--scheduler {address}: cannot reach a Dask scheduler there "
                             f"({type(exc).__name__}: {why})") from None
    log.info("%d runs on the Dask cluster at %s (%d workers)", len(specs), address,
             len(client.scheduler_info().get("workers", {})))
    try:
        futures = {client.submit(execute_on_worker, spec, 1, *args, key=f"toystar-study-{spec.name}",
                                 pure=False): spec for spec in specs}
        for future in completed(list(futures), loop=client.loop):
            if future.status == "error":  # the run itself failed: its own error, not the cluster's
                raise _TaskFailed(future.exception(), future.traceback())
            finished(futures[future], future.result())
            done += 1
    except _TaskFailed as failed:
        raise failed.error.with_traceback(failed.trace) from None
    except KeyboardInterrupt:
        raise StudyInterrupted(f"study interrupted after {done} of {total} runs; the finished runs are kept "
                               f"in {runs}: run the study again to do the rest") from None
    except ToystarError:
        raise
    except Exception as exc:  # the scheduler or the connection went away: the tasks are lost
        raise SchedulerError(f"--scheduler {address}: the cluster went away after {done} of {total} runs "
                             f"({type(exc).__name__}); the finished runs are kept in {runs}: run the study "
                             f"again to do the rest") from None
    finally:
        try:
            client.close(timeout=5)
        except Exception:  # noqa: BLE001 - closing a client whose scheduler is gone
            pass


def _describe(row):
    if row["status"] == "unstable" and row.get("time_s") is None:
        return f"unstable ({row['note']})"
    text = f"{row['time_s']:.3g} s (wall {row['wall_s']:.3g} s), {row['status']}"
    if row["kind"] == "density":
        return text + f", rms {100 * row['density_rms']:.2f} %"
    if row["kind"] == "breathing":
        return text + f", max |R/R0 - ODE| {100 * row['breathing_error']:.2f} %"
    return text + f", |dE/E| {row['energy_error']:.2e}"


def _write_text(path, text):
    with atomic_write(path) as tmp:
        tmp.write_text(text)


def _write_table_csv(path, rows):
    with atomic_write(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=ROW_FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k, "") for k in ROW_FIELDS})


def _fmt(value, spec):
    return "" if value is None or value == "" else format(value, spec)


def results_markdown(rows):
    """Every run as a Markdown table, density runs first, then energy and breathing runs."""
    lines = []
    for kind, title, cols in (
            ("density", "Density error of the relaxed star (r < 0.8 R)",
             ("| N | h | eta | kernel | gravity | smoothing | integrator | dt | nu | t_end | steps | time s | wall s | "
              "pairs | rms % | max % | bias % | status | series |")),
            ("energy", "Energy error of the undamped scene",
             ("| N | h | kernel | integrator | dt | t_end | steps | time s | wall s | pairs | |dE/E| | "
              "max |dE/E| | status | series |")),
            ("breathing", "Breathing mode: largest distance of R(t)/R0 from the ODE's",
             ("| N | h | kernel | smoothing | distribution | integrator | dt | t_end | steps | time s | wall s | "
              "pairs | max \\|R/R0 − ODE\\| % | smallest R/R0 | \\|dE/E\\| | status | series |"))):
        sel = [r for r in rows if r["kind"] == kind]
        if not sel:
            continue
        lines += [f"## {title}", "", cols, "|" + " --- |" * (cols.count("|") - cols.count("\\|") - 1)]
        for r in sel:
            dt = f"auto C={r['courant']:g}" if r["dt"] == "auto" else f"{r['dt']:g}"
            common = [f"{r['N']}", f"{r['h']:.4g}"]
            cost = [_fmt(r.get("steps"), "d"), _fmt(r.get("time_s"), ".3g"), _fmt(r.get("wall_s"), ".3g"),
                    _fmt(r.get("pairs"), ".3g")]
            if kind == "density":
                cells = common + [f"{r['eta']:.3g}", r["kernel"], r.get("gravity") or "linear",
                                  r.get("smoothing") or "fixed", r["integrator"],
                                  dt, f"{r['nu']:g}",
                                  f"{r['t_end']:g}"] + cost + [
                    _fmt(r.get("density_rms") and 100 * r["density_rms"], ".3g"),
                    _fmt(r.get("density_max") and 100 * r["density_max"], ".3g"),
                    _fmt(r.get("density_bias") and 100 * r["density_bias"], "+.3g")]
            elif kind == "breathing":
                smoothing = r.get("smoothing") or "fixed"
                if smoothing == "adaptive":
                    smoothing = f"adaptive (eta {r['adaptive_eta']:g})"
                cells = common + [r["kernel"], smoothing, r.get("distribution") or "ball", r["integrator"], dt,
                                  f"{r['t_end']:g}"] + cost + [
                    _fmt(r.get("breathing_error") and 100 * r["breathing_error"], ".3g"),
                    _fmt(r.get("breathing_min"), ".4f"), _fmt(r.get("energy_error"), ".2e")]
            else:
                cells = common + [r["kernel"], r["integrator"], dt, f"{r['t_end']:g}"] + cost + [
                    _fmt(r.get("energy_error"), ".2e"), _fmt(r.get("energy_error_max"), ".2e")]
            cells += [r["status"], r["series"]]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)
