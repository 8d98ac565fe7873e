"""The accuracy-cost study: its quick sweep recovers the integrators' orders of
accuracy and the stability limit, follows the breathing mode, and a bad study file is
a one-line error."""

import json
import subprocess
import sys
from types import SimpleNamespace

import pytest


@pytest.fixture(scope="module")
def quick_study(tmp_path_factory):
    """`toystar study --quick`: the built-in study's quick sweep (about 30 runs, ~25 s
    on 2 cores), read back from the findings and results it writes."""
    out = tmp_path_factory.mktemp("study")
    done = subprocess.run([sys.executable, "-m", "toystar", "study", "--quick", "-o", str(out), "-j", "2"],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return SimpleNamespace(findings=json.loads((out / "findings.json").read_text()),
                           rows=json.loads((out / "results.json").read_text()), out=out)


def _energy_order(result, integrator):
    fits = [f for f in result.findings["fits"] if f["kind"] == "energy"
            and f["series"] == "integrators" and f["group"] == {"integrator": integrator}]
    assert len(fits) == 1 and fits[0]["points"] >= 3
    return fits[0]["order"]


@pytest.mark.slow
def test_quick_study_recovers_the_time_step_orders(quick_study):
    """The energy error of the undamped star at t = 1 falls as dt^p with p the order of
    the scheme: explicit Euler 1, kick-drift-kick leapfrog 2 (dt = 0.0025 ... 0.02,
    errors 1e-6 ... 1e-1, far above round-off)."""
    assert _energy_order(quick_study, "leapfrog") == pytest.approx(2.0, abs=0.3)
    assert _energy_order(quick_study, "euler") == pytest.approx(1.0, abs=0.3)


@pytest.mark.slow
def test_quick_study_records_steps_past_the_stability_limit(quick_study):
    """dt = 0.32 is past the leapfrog's stability limit (~0.17 for h = 0.2, from the
    sound crossing and the largest acceleration): the study records the run as
    unstable and goes on; dt = 0.02, well inside, conserves energy to < 1e-3."""
    leapfrog = {r["dt"]: r for r in quick_study.rows if r["kind"] == "energy"
                and r["integrator"] == "leapfrog" and r["kernel"] == "cubic_spline"}
    assert leapfrog[0.32]["status"] == "unstable"
    assert leapfrog[0.02]["status"] == "ok" and leapfrog[0.02]["energy_error"] < 1e-3


@pytest.mark.slow
def test_relaxed_star_beats_the_ringing_table_1_run(quick_study):
    """The study's relaxed star (nu = 2 for t = 6: 12 e-folds of damping) sits much
    closer to the analytic profile than Table 1's run (nu = 0.1 to t = 20: 2 e-folds,
    still ringing), and the latter is reported as not settled."""
    table1 = quick_study.findings["table1"]
    reference = table1["reference"]
    assert reference["status"] == "unsettled"
    relaxed = [r for r in quick_study.rows if r["kind"] == "density" and r["status"] == "ok"
               and r["N"] == 1000 and r["h"] == 0.2 and r["kernel"] == "cubic_spline" and r["smoothing"] == "fixed"]
    assert relaxed and all(r["density_rms"] < 0.5 * reference["density_rms"] for r in relaxed)
    assert table1["dominated_by"] >= 1


def _breathing(rows, **values):
    sel = [r for r in rows if r["kind"] == "breathing" and all(r[k] == v for k, v in values.items())]
    assert len(sel) == 1, sel
    return sel[0]


@pytest.mark.slow
def test_quick_study_follows_the_breathing_mode(quick_study):
    """The quick breathing runs (N = 500, four periods of the 15 % breathing mode): each
    follows the exact R(t)/R0 to within a few per cent of R0 (the star contracts to
    about 0.85 R0 and back), conserves energy, and the lattice start with adaptive h
    follows it more than 3x better than the same run from a random sample, whose noise
    heats the star (at N = 4000: 0.63 % against 9.3 %). The front is drawn."""
    rows = quick_study.rows
    fixed = _breathing(rows, N=500, smoothing="fixed", distribution="profile")
    sample = _breathing(rows, N=500, smoothing="adaptive", distribution="profile")
    lattice = _breathing(rows, N=500, smoothing="adaptive", distribution="lattice")
    for r in (fixed, sample, lattice):
        assert r["status"] == "ok" and 0.0 < r["breathing_error"] < 0.12
        assert r["energy_error"] < 1e-3 and r["time_s"] > 0
    assert 0.8 < lattice["breathing_min"] < 0.9  # the ODE's first contraction: 0.85
    assert lattice["breathing_error"] < 0.3 * sample["breathing_error"]
    front = quick_study.findings["breathing_pareto"]
    assert front and front[-1]["breathing_error"] == min(r["breathing_error"] for r in (fixed, sample, lattice))
    assert (quick_study.out / "breathing.png").stat().st_size > 10000
    assert "Breathing mode" in (quick_study.out / "findings.md").read_text()


@pytest.mark.slow
def test_an_affine_series_follows_the_ode_better_with_adaptive_h(tmp_path):
    """A tiny [[affine]] series (the quadrupole scene's lattice star at N = 500, half a
    period, fixed h against adaptive h at the same mean neighbour count, without and with
    a viscosity): every run follows the exact affine ODE's I(t) to within a few per cent,
    its error curve starting from 0 (the ODE starts from the run's own I(0)); adaptive h
    follows it better than fixed h; the viscosity in this flow without a shock dissipates
    energy that the inviscid runs conserve. The findings and the figure say so."""
    study = tmp_path / "study.toml"
    study.write_text('[study]\nrepeats = 1\n[[affine]]\nname = "tiny"\nN = 500\nh = 0.351\n'
                     'smoothing = ["fixed", "adaptive"]\nviscosity = [0.0, 1.0]\nt_end = 1.6\ndt = 0.01\n')
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "toystar", "study", str(study), "-o", str(out), "-j", "2"],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    rows = {(r["smoothing"], r["viscosity"]): r for r in json.loads((out / "results.json").read_text())}
    assert len(rows) == 4 and all(r["kind"] == "affine" and r["status"] == "ok" for r in rows.values())
    for r in rows.values():
        assert 0.0 < r["affine_error"] < 0.12 and r["affine_curve"][0] < 1e-9
        assert r["affine_t"][-1] == pytest.approx(1.6)
    assert rows["adaptive", 0.0]["affine_error"] < 0.75 * rows["fixed", 0.0]["affine_error"]
    for smoothing in ("fixed", "adaptive"):
        assert rows[smoothing, 0.0]["energy_error"] < 1e-4
        assert rows[smoothing, 1.0]["energy_error"] > 10 * rows[smoothing, 0.0]["energy_error"]
    findings = json.loads((out / "findings.json").read_text())["affine"]
    fixed = [e for e in findings if e["smoothing"] == "fixed" and e["viscosity"] == "no viscosity"]
    assert fixed and fixed[0]["fixed_over_adaptive"] > 1.3
    assert "fixed h's error is" in (out / "findings.md").read_text()
    assert (out / "affine.png").stat().st_size > 10000


def test_bad_study_file_is_a_one_line_error(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text('[[density]]\nname = "typo"\nN = [1000]\nkernal = "wendland_c2"\n')
    done = subprocess.run([sys.executable, "-m", "toystar", "study", str(study), "-o",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120,
                          check=False)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "kernal" in done.stderr and str(study) in done.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("line, words", [
    ('nu = 0.1', "breathing runs are undamped"),
    ('gravity = "self"', "breathing runs are under linear gravity"),
    ('distribution = "cube"', "distribution"),
    ('distribution = 3', "distribution"),
    ('stretch = 1.2', "unknown key 'stretch'"),
])
def test_bad_breathing_series_is_a_one_line_error(tmp_path, line, words):
    study = tmp_path / "study.toml"
    study.write_text(f'[[breathing]]\nname = "bad"\nN = [500]\n{line}\n')
    done = subprocess.run([sys.executable, "-m", "toystar", "study", str(study), "-o", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert words in done.stderr and "[[breathing]] 'bad'" in done.stderr and str(study) in done.stderr
    assert not (tmp_path / "out").exists()


# -- the study on a Dask cluster (issue 15) -----------------------------------------

TIMINGS = {"time_s", "wall_s", "cpu_s"}


def _csv_without_timings(path):
    import csv

    with open(path) as f:
        return [{k: v for k, v in row.items() if k not in TIMINGS} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as local:
        yield local


@pytest.mark.slow
def test_quick_study_on_a_local_cluster_equals_the_local_one(quick_study, cluster, tmp_path):
    """`toystar study --quick --scheduler ADDRESS` through a LocalCluster of two
    workers: the same results.csv as the local processes, timings aside.

    Open (issue 34, defect 10): the adaptive-h runs' results still depend on what a
    process compiled or loaded before them (two local studies of the same checkout
    differ in the breathing runs' pair counts, the cluster's affine runs by 3e-7 in
    the density error; the fixed-h runs agree bit for bit). Until that is found, a
    difference marks the test xfail, with the rows that differ; a cluster run that
    fails, or rows that do not match one to one, still fail it."""
    out = tmp_path / "on-cluster"
    done = subprocess.run([sys.executable, "-m", "toystar", "study", "--quick", "-o", str(out),
                           "--scheduler", cluster.scheduler_address], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "runs on the Dask cluster" in done.stderr
    on_cluster, local = _csv_without_timings(out / "results.csv"), _csv_without_timings(quick_study.out / "results.csv")
    assert [row["name"] for row in on_cluster] == [row["name"] for row in local]
    differ = [a["name"] for a, b in zip(on_cluster, local) if a != b]
    fixed_h = [name for name in differ if "adaptive" not in name]
    assert not fixed_h, fixed_h
    if differ:
        pytest.xfail(f"issue 34 (10), open: {len(differ)} adaptive-h rows differ, e.g. {differ[0]}")


def test_an_address_with_no_scheduler_is_a_one_line_error(tmp_path):
    done = subprocess.run([sys.executable, "-m", "toystar", "study", "--quick", "-o", str(tmp_path / "s"),
                           "--scheduler", "tcp://127.0.0.1:9"], capture_output=True, text=True, timeout=120)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0].startswith("toystar: error: --scheduler tcp://127.0.0.1:9: cannot reach a Dask scheduler")
    assert not list((tmp_path / "s").glob("results*"))


@pytest.mark.slow
def test_a_scheduler_that_goes_away_keeps_the_finished_runs(tmp_path):
    """The cluster is closed while the study runs: one line, exit 2, the runs finished
    so far kept; the study run again (locally) reuses them and does only the rest."""
    import threading
    import time

    distributed = pytest.importorskip("distributed")
    out = tmp_path / "study"
    local = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None)

    def close_after_three_runs():
        t0 = time.monotonic()
        while len(list(out.glob("runs/*/row.json"))) < 3 and time.monotonic() - t0 < 200:
            time.sleep(0.05)
        local.close()

    closer = threading.Thread(target=close_after_three_runs)
    closer.start()
    done = subprocess.run([sys.executable, "-m", "toystar", "study", "--quick", "-o", str(out),
                           "--scheduler", local.scheduler_address], capture_output=True, text=True, timeout=300)
    closer.join()
    lines = [line for line in done.stderr.strip().splitlines() if line.startswith("toystar: error:")]
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert "the cluster went away after" in lines[0] and "the finished runs are kept" in lines[0]
    assert "Traceback" not in done.stderr
    kept = len(list(out.glob("runs/*/row.json")))
    assert kept >= 3 and not (out / "results.csv").exists()
    again = subprocess.run([sys.executable, "-m", "toystar", "study", "--quick", "-o", str(out), "-j", "2"],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"{kept} of " in again.stderr and "runs reused" in again.stderr
    assert (out / "results.csv").exists()
