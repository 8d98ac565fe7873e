"""Inputs that passed every check and then broke the run (issue 28, items 9, 17, 18):
an index n near 5 under self-gravity, a run larger than the memory the process may
use, a scene file whose name is not UTF-8."""

import os
import resource
import subprocess
import sys
import time

import h5py
import pytest

from toystar.physics.polytrope import lane_emden

SMALL = "[initial]\nN = {N}\n[time]\nt_end = 0.02\n[output]\nsnapshot_interval = 0.0\nplot = false\n"


def test_lane_emden_near_n_5_costs_seconds_not_hours():
    """xi_1 ~ 17.6/(5 - n) as n -> 5 (n = 4.9999: xi_1 = 1.8e5); the solver's step grows
    with xi beyond xi = 10, so its cost grows as ln xi_1 (it took 1.7e8 RK4 steps, 30 min
    and 11 GB), and xi_1 below 10 and the tabulated values are as before."""
    started = time.process_time()
    for n in (4.999, 4.9999, 4.99999):
        xi, theta, xi_1, slope = lane_emden(n)
        assert 17.0 < xi_1 * (5.0 - n) < 18.5 and slope > 0.0 and len(xi) < 200_000
    assert time.process_time() - started < 30.0
    _, _, xi_1, slope = lane_emden(4.5)
    assert xi_1 == pytest.approx(31.83646, abs=1e-5) and slope == pytest.approx(0.00171455, abs=1e-8)
    _, _, xi_1, _ = lane_emden(4.9)  # the uniform 1e-3 step's value (171,435 steps): 171.43345006
    assert xi_1 == pytest.approx(171.43345006, rel=1e-8)


@pytest.mark.slow
def test_a_run_past_the_memory_limit_is_one_line_and_writes_nothing(tmp_path):
    """N = 8e6 under an address-space limit of 3 GB (ulimit -v, as a cgroup would): one
    line saying it ran out of memory, exit 1, no output folder (it fails while setting
    up the run, before the first byte is written)."""
    (tmp_path / "s.toml").write_text(SMALL.format(N=8_000_000) + "[effects.pressure]\nh = 0.02\n"
                                     "[effects.linear_gravity]\n")

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3_000_000_000, 3_000_000_000))

    done = subprocess.run([sys.executable, "-m", "toystar", "run", "s.toml", "-o", "out"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, preexec_fn=limit)
    # (a first run on an empty numba cache says it compiles, before it gets that far)
    lines = [line for line in done.stderr.strip().splitlines() if "compiling the kernels" not in line]
    assert done.returncode == 1 and len(lines) == 1, done.stderr
    assert lines[0].startswith("toystar: error: out of memory")
    assert not (tmp_path / "out").exists()


def test_a_scene_file_whose_name_is_not_utf8_runs_and_resumes(tmp_path):
    """`toystar run $'sc\\xffene.toml'`: the run, its snapshots naming the file with the
    byte as \\xff (HDF5 text is UTF-8), and --resume reading them back."""
    name = os.fsdecode(b"sc\xffene.toml")
    (tmp_path / name).write_text(SMALL.format(N=100))
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "-q", name, "-o", "out"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    with h5py.File(tmp_path / "out" / "final.hdf5") as f:
        assert f["Parameters"].attrs["scene_source"] == "sc\\xffene.toml"
    again = subprocess.run([sys.executable, "-m", "toystar", "run", "--resume", "out"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "already reached t_end" in again.stderr
