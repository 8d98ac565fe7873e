"""The accuracy-cost study: a sweep of resolution, time step, integrator and kernel,
each run timed and scored, so that a user sees what each step toward the analytic
star costs (``toystar study``).

A study file (``toystar/studies/default.toml`` is the built-in one) lists series of
runs. Four kinds of run answer four questions:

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
- ``[[affine]]``: the same for every linear deformation: the built-in ``quadrupole``
  scene (its lattice mapped by A(0), at rest, nu = 0), scored by the largest relative
  eigenvalue error of I(t) against the affine ODE over the run, its curve in time kept
  (:func:`toystar.analysis.affine.compare_affine` on diagnostics.csv's second moments).

The package, by concern: :mod:`.schema` (the study file, its checks and its runs),
:mod:`.runs` (one run in a worker, scored), :mod:`.scheduling` (the local pool, the Dask
cluster, and how a study stops), :mod:`.records` (the rows, the study's record of its
folder, the tables); here, the study as a whole (:func:`run_study`).

Every run is an ordinary toystar run (:func:`toystar.simulation.driver.run_scene`), made in a
process pool; a run the watchdog stops, or whose energy error reaches
``[undamped] unstable_error``, is recorded as unstable. The findings (fitted orders,
cheapest runs, the Pareto front) are computed in :mod:`toystar.analysis.study_findings` and
drawn by :mod:`toystar.figures.study_plots`.
"""

import json
import logging
from dataclasses import dataclass
from pathlib import Path

from toystar.errors import ConfigError
from toystar.tools.study.records import (
    _describe,
    _read_record,
    _run_key,
    _save_row,
    _saved_row,
    _write_record,
    _write_table_csv,
    _write_text,
    results_markdown,
)
from toystar.tools.study.runs import execute, execute_on_worker  # noqa: F401 - the study's API
from toystar.tools.study.scheduling import (  # noqa: F401 - (SchedulerError, StudyInterrupted: the API's)
    SchedulerError,
    StudyInterrupted,
    _interrupted,
    _run_locally,
    _run_on_cluster,
    _stop_on_signals,
    _Stopped,
    available_cpus,
    check_scheduler,
)
from toystar.tools.study.schema import (  # noqa: F401 - the study's API, for the command line and tests
    AXES,
    MOST_RUNS,
    ROW_FIELDS,
    RunSpec,
    Series,
    Study,
    builtin_study,
    check_scenes,
    expand,
    load_study,
)

log = logging.getLogger("toystar")


def _check_study_copy(outdir, study, record):
    """outdir/study.toml is the study's copy of its file: one the study did not write
    (the user's) is refused before anything runs, unless it is the study file itself."""
    path = outdir / "study.toml"
    if not (path.exists() or path.is_symlink()) or "study.toml" in record["files"]:
        return
    try:
        same = path.samefile(study.source) or path.read_text() == study.text
    except (OSError, UnicodeDecodeError):
        same = False
    if not same:
        raise ConfigError(f"{path}: a file the study did not write, where it copies its study file; move it or "
                          f"choose another folder (-o)")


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
    study cut short by Ctrl-C, SIGTERM or a lost scheduler goes on where it stopped;
    `fresh` runs everything again (it removes the rows it recorded in its folder's
    .toystar-study.json, and nothing else: a user's file under runs/ stays)."""
    from toystar.simulation.folder import check_outdir, prepare_outdir

    specs = sorted(expand(study, quick), key=RunSpec.cost_estimate, reverse=True)
    check_scenes(study, specs)
    outdir = Path(outdir or study.output["dir"])
    check_outdir(outdir)
    if scheduler is not None:  # (its refusal too comes before the folder is made)
        check_scheduler(scheduler)
    record = _read_record(outdir)
    _check_study_copy(outdir, study, record)
    outdir = prepare_outdir(outdir)
    args = (study.study["seed"], study.study["clock"], study.study["repeats"], study.study["repeat_below"],
            study.relax["settled_kinetic"], study.undamped["unstable_error"])
    runs = outdir / "runs"
    if fresh:  # the rows this study recorded, no other file: each run replaces its own files (its manifest's)
        for name in record["runs"]:
            if _saved_row(runs / name, None) is not None:
                (runs / name / "row.json").unlink(missing_ok=True)
    record["runs"] = sorted(set(record["runs"]) | {spec.name for spec in specs})
    _write_record(outdir, record)
    with _stop_on_signals():
        try:
            return _run_all(study, specs, outdir, runs, args, record, quick, jobs, scheduler)
        except _Stopped as exc:  # outside the runs (the pools say how many they finished)
            done = sum(_saved_row(runs / spec.name, _run_key(spec, args)) is not None for spec in specs)
            raise _interrupted(exc.signum, done, len(specs), runs) from None


def _run_all(study, specs, outdir, runs, args, record, quick, jobs, scheduler):
    from toystar.analysis.study_findings import compute_findings, findings_markdown
    from toystar.figures.study_plots import affine_plot, breathing_plot, convergence_plot, energy_plot, pareto_plot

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
    if not (outdir / "study.toml").exists() or not (outdir / "study.toml").samefile(study.source):
        record["files"] = sorted(set(record["files"]) | {"study.toml"})
        _write_record(outdir, record)
        _write_text(outdir / "study.toml", study.text)
    pareto_plot(outdir / "pareto.png", rows, findings)
    energy_plot(outdir / "energy.png", rows, findings)
    convergence_plot(outdir / "convergence.png", rows, findings)
    breathing_plot(outdir / "breathing.png", rows, findings)
    affine_plot(outdir / "affine.png", rows, findings)
    return StudyResult(rows, findings, outdir, text)
