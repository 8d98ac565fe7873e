"""The fast path's guarantees: results that do not depend on the number of threads,
a resumed run that continues bit for bit, and a benchmark that runs.

(Speed itself is measured by `toystar bench`, never by a test.)
"""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numba
import numpy as np
import pytest
from scenes import assert_resume_from_snapshot_is_bit_for_bit, scene

from toystar.cli import main
from toystar.io.snapshots import load_snapshot
from toystar.simulation.driver import run_scene
from toystar.simulation.initial import make_initial_state
from toystar.simulation.run import Run
from toystar.simulation.scene import dump_toml, parse_scene

# the bench is the source repository's, beside the package (benchmarks/), not in it
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from bench_measurements import scaled_h  # noqa: E402

two_threads = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                                 reason="needs numba to have at least 2 threads")


def evolve(n, steps, threads):
    """`steps` leapfrog steps of the Table-1 physics from the N-particle ball (h scaled
    as the benchmark scales it), on `threads` numba threads."""
    s = scene(initial={"N": n, "seed": 7})
    s["effects"]["pressure"]["h"] = scaled_h(n)
    parsed = parse_scene(tomllib.loads(dump_toml(s)), "<test>")
    state = make_initial_state(parsed)
    run = Run(parsed, "", ".")
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        run.system.accelerate(state)
        for _ in range(steps):
            run.integrator(state, run.system, parsed.time["dt"])
            state.step += 1
    finally:
        numba.set_num_threads(before)
    return state, run.system.scheme.verlet.builds


@two_threads
@pytest.mark.parametrize("n, steps", [(1500, 40), (50_000, 3)])
def test_results_do_not_depend_on_the_thread_count(n, steps):
    """Bit for bit the same with 1 and 2 threads: N = 1500 over several list rebuilds
    (parallel sums and list builds); N = 50000 also takes the parallel bucket ids,
    gather, kicks, scatter and moments, and rebuilds in one pass into the room the
    previous build's counts give each chunk."""
    one, builds = evolve(n, steps, 1)
    two, _ = evolve(n, steps, 2)
    assert builds >= 2
    for name in ("x", "v", "a"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
    for name in ("density", "pressure", "sound_speed"):
        assert np.array_equal(one.fields[name], two.fields[name]), name


@pytest.mark.parametrize("skin, h", [(0.25, 0.2), ("auto", 0.2), ("auto", "adaptive")])
def test_resumed_run_continues_bit_for_bit(tmp_path, skin, h):
    """Resume from a snapshot taken between two list rebuilds: the restored neighbour
    list (from the reference positions, skin and build step the snapshot stores) must
    be the same list, or the sums would be added in another order and the runs would
    drift apart. Adaptive, the first guess of each H (from the step before's, which the
    snapshot stores too) must be the same, or the solve would stop elsewhere within its
    tolerance."""
    s = scene(initial={"N": 400, "seed": 3}, time={"t_end": 3.0},
              output={"snapshot_interval": 0.25})
    s["effects"]["pressure"].update(skin=skin, h=h)
    full = run_scene(s, outdir=tmp_path / "full")
    snaps = sorted((tmp_path / "full").glob("snapshot_*.hdf5"))[1:-1]
    between = [p for p in snaps if not np.array_equal(
        load_snapshot(p).restart["neighbour_reference_positions"], load_snapshot(p)["Coordinates"])]
    assert between, "no snapshot falls between two rebuilds"
    assert_resume_from_snapshot_is_bit_for_bit(full, tmp_path / "full", tmp_path / "part", between[0].name)


def test_bench_quick_runs_and_writes_its_figures(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--no-process", "--no-memory", "--sizes", "1000,3000",
                 "--out", str(out), "--plot", str(tmp_path / "scaling.png")]) == 0
    figures = json.loads(out.read_text())
    assert figures["production"]["speedup"] > 0
    assert [s["N"] for s in figures["scaling"]] == [1000, 3000]
    for s in figures["scaling"]:
        assert s["step"]["median"] > 0 and 10 < s["neighbours_per_particle"] < 40
    assert (tmp_path / "scaling.png").read_bytes()[:4] == b"\x89PNG"
    assert figures["scene_cost"]["ratio"] > 0 and figures["adaptive_cost"]["ratio"] > 0
    loaded = figures["loaded_machine"]
    assert loaded["ratio"] > 0 and loaded["busy_processes"] >= 1 and loaded["busy_left_running"] == 0
    printed = capsys.readouterr().out
    assert "honest baseline" in printed and "cost follows the scene" in printed and "busy processes" in printed


@pytest.mark.slow
def test_the_fixed_costs_benchmark_runs_against_a_base_checkout(capsys):
    """benchmarks/fixed_costs.py: the whole process, its time loop and the difference,
    for this checkout beside another (here the same one), one short round."""
    from fixed_costs import main as fixed_costs

    root = Path(__file__).resolve().parent.parent
    runs = fixed_costs(["--checkout", str(root), "--base", str(root), "--rounds", "1", "--set", "time.t_end=0.1"])
    for label in ("now", "base"):
        (run,) = runs[label]
        assert run["whole"] > run["loop"] > 0 and run["outside"] == run["whole"] - run["loop"]
    assert "outside the loop, now / base" in capsys.readouterr().out


def test_the_pysph_peer_is_skipped_where_pysph_is_missing(capsys):
    """benchmarks/pysph_peer.py is optional: without PySPH it says how to get the row and
    runs nothing (CI has no PySPH; the bench's report then has no peer section)."""
    from pysph_peer import has_pysph
    from pysph_peer import main as pysph_peer

    if has_pysph(sys.executable):
        pytest.skip("PySPH is installed here")
    assert pysph_peer(["--rounds", "1"]) is None
    assert "PySPH is not installed" in capsys.readouterr().out


@pytest.mark.slow
def test_the_affine_mode_benchmark_takes_a_quadrupole_apart(tmp_path, capsys):
    """benchmarks/affine_mode.py on a small, short quadrupole: two maxima of I's largest
    eigenvalue, a period near the ODE's (omega^2 = 2 lambda), most of the amplitude kept."""
    from affine_mode import main as affine_mode

    figures = affine_mode(["600", "-o", str(tmp_path), "--t-end", "3.5", "--relax-time", "1"])
    assert abs(figures["period_error"]) < 0.02 and min(figures["amplitude_kept"]) > 0.9
    assert 0 < figures["non_affine_energy_fraction"] < 0.2 and figures["max_eigenvalue_error"] < 0.05
    assert "period" in capsys.readouterr().out


def test_bench_without_the_source_repository_says_where_it_lives(tmp_path):
    """Installed from a wheel (the package without the repository's benchmarks/ beside
    it), `toystar bench` says in one line where the bench lives and how to run it,
    exit 2, nothing written."""
    package = Path(__file__).resolve().parent.parent / "toystar"
    site = tmp_path / "site-packages"
    shutil.copytree(package, site / "toystar", ignore=shutil.ignore_patterns("__pycache__"))
    done = subprocess.run([sys.executable, "-m", "toystar", "bench", "--quick"], cwd=tmp_path, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(site)}, timeout=300)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("toystar: error: "), done.stderr
    assert "source repository's benchmarks/" in done.stderr and "python benchmarks/bench.py --quick" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site-packages"]


@pytest.mark.slow
def test_the_side_by_side_cost_benchmarks_run(capsys, monkeypatch):
    """benchmarks/viscosity_side_by_side.py and gravity_side_by_side.py, this checkout
    against itself, one round: the same code costs the same to within the machine's
    noise (a factor of two either way), and viscosity and self-gravity cost more than
    their absence."""
    import gravity_side_by_side
    from viscosity_side_by_side import main as viscosity_side

    root = str(Path(__file__).resolve().parent.parent)
    v = viscosity_side([root, root, "--rounds", "1"])
    assert v["now"]["with"] > v["now"]["without"] and 0.5 < v["now"]["with"] / v["base"]["with"] < 2
    monkeypatch.setattr(gravity_side_by_side, "SIZES", (2000, 4000))
    monkeypatch.setattr(gravity_side_by_side, "CHILD", gravity_side_by_side.CHILD.replace(
        "[10000, 100000]", "[2000, 4000]").replace("direct_max=10_000", "direct_max=2_000"))
    g = gravity_side_by_side.main([root, root, "--rounds", "1"])
    assert g["now/N4000"]["step_self_s"] > g["now/N4000"]["step_linear_s"]
    assert g["now/N2000"]["tree_rms_error"] < 0.005
    assert "self-gravity" in capsys.readouterr().out
