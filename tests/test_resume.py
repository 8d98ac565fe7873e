"""Nothing lost: atomic files, SIGTERM/SIGINT/SIGKILL mid-run, ``--resume`` to the same
final state bit for bit, and bit-identical outputs run after run (issue 6)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numba
import numpy as np
import pytest

from toystar.cli import main
from toystar.io.particles import atomic_write
from toystar.io.snapshots import load_snapshot
from toystar.simulation.driver import resume_run, run_scene

SCENE = """title = "resume-test"
[initial]
N = 300
seed = 3
[time]
t_end = 5.0
dt = {dt}
[output]
snapshot_interval = 0.1
plot = false
[effects.pressure]
h = 0.3
[effects.linear_gravity]
[effects.damping]
nu = 0.1
"""
# the wall and CPU times, and the thread count they were measured on: the only outputs
# that may differ between runs of a scene
TIMES = {"compute_seconds", "compute_cpu_seconds", "time_split", "set_up_seconds", "final_outputs_seconds",
         "threads"}
# and the per-process counters, between a resumed run and an uninterrupted one
RUN_LOCAL = TIMES | {"steps_this_run", "force_passes", "pair_evaluations", "neighbour_list_builds"}


def output_files(folder):
    return sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))


def assert_same_outputs(a, b, local=RUN_LOCAL):
    """Every output file byte for byte, summary.json but for the run-local entries."""
    assert output_files(a) == output_files(b)
    for name in output_files(a):
        if name == "summary.json":
            sa, sb = (json.loads((f / name).read_text()) for f in (a, b))
            assert {k: v for k, v in sa.items() if k not in local} == \
                   {k: v for k, v in sb.items() if k not in local}
        else:
            assert (a / name).read_bytes() == (b / name).read_bytes(), name
    fa, fb = load_snapshot(a / "final.hdf5"), load_snapshot(b / "final.hdf5")
    assert np.array_equal(fa["Coordinates"], fb["Coordinates"])
    assert np.array_equal(fa["Velocities"], fb["Velocities"])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run of SCENE (fixed dt) and its scene file."""
    root = tmp_path_factory.mktemp("reference")
    path = root / "s.toml"
    path.write_text(SCENE.format(dt=0.01))
    result = run_scene(str(path), outdir=root / "uninterrupted")
    assert result.state.step == 500
    return path, root / "uninterrupted"


def start_run(scene_path, outdir):
    return subprocess.Popen([sys.executable, "-m", "toystar", "run", str(scene_path), "-o", str(outdir)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(path, process, timeout=120):
    t0 = time.monotonic()
    while not path.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() - t0 < timeout
        time.sleep(0.002)


def test_atomic_write_leaves_the_old_file_when_the_writer_fails(in_tmp):
    target = in_tmp / "final.dat"
    target.write_text("the previous, complete file\n")
    with pytest.raises(RuntimeError), atomic_write(target) as tmp:
        tmp.write_text("half a fi")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "the previous, complete file\n"
    assert sorted(p.name for p in in_tmp.iterdir()) == ["final.dat"]


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_saves_the_state_exits_130_and_resume_is_bit_identical(reference, tmp_path, signum):
    scene_path, uninterrupted = reference
    out = tmp_path / "run"
    process = start_run(scene_path, out)
    wait_for(out / "snapshot_0002.hdf5", process)
    process.send_signal(signum)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert "Traceback" not in err
    assert last.startswith(f"toystar: error: stopped by signal {signum.name} at t = ")
    assert f"continue with 'toystar run --resume {out}'" in last
    saved = load_snapshot(out / "interrupted.hdf5")
    assert 0.2 <= saved.time < 5.0 and saved.step == round(saved.time / 0.01)
    assert not (out / "final.hdf5").exists()

    result = resume_run(out)
    assert result.state.t == 5.0 and not (out / "interrupted.hdf5").exists()
    assert_same_outputs(out, uninterrupted)


@pytest.mark.slow
def test_a_run_that_compiles_equals_a_run_from_the_cache(tmp_path):
    """The numba cache changes no result: a run in a fresh cache folder (it compiles
    every kernel) and a second one that loads them give identical files. (A resumed run
    loads what the interrupted one compiled: this is what bit-identical resume needs.)
    N = 1000: the SPH sums run in parallel there, serially below."""
    (tmp_path / "s.toml").write_text(SCENE.format(dt=0.01).replace("t_end = 5.0", "t_end = 0.5")
                                     .replace("N = 300", "N = 1000"))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    for out in ("cold", "warm"):
        subprocess.run([sys.executable, "-m", "toystar", "run", "-q", "s.toml", "-o", out], cwd=tmp_path,
                       env=env, check=True)
    assert_same_outputs(tmp_path / "cold", tmp_path / "warm", local=TIMES)


def test_killed_run_leaves_only_complete_files_and_resumes_bit_identically(reference, tmp_path):
    """SIGKILL cannot be caught: whatever the moment, every .hdf5 in the folder is a
    complete snapshot (files are written under a temporary name, then renamed), and
    --resume continues from the newest one to the uninterrupted run's outputs."""
    scene_path, uninterrupted = reference
    out = tmp_path / "run"
    process = start_run(scene_path, out)
    wait_for(out / "snapshot_0004.hdf5", process)
    process.kill()
    process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL
    snapshots = sorted(out.glob("*.hdf5"))
    assert len(snapshots) >= 5 and not (out / "final.hdf5").exists()
    for path in snapshots:
        with h5py.File(path, "r") as f:
            assert f["PartType0/Coordinates"].shape == (300, 3)
            assert np.all(np.isfinite(f["PartType0/Velocities"][()]))

    assert main(["run", "--resume", str(out), "-q"]) == 0
    assert not list(out.glob(".*tmp*"))  # half-written leftovers are cleared
    assert_same_outputs(out, uninterrupted)


@pytest.mark.parametrize("dt, gravity", [("0.01", "linear"), ('"auto"', "linear"), ('"auto"', "self")])
def test_resume_from_a_mid_run_snapshot_is_bit_identical(tmp_path, dt, gravity):
    """A run stopped right after snapshot 17 (everything later removed), resumed: the
    same final state and files bit for bit, with a fixed and with an adaptive step (the
    Verlet list and the diagnostics cadence are restored from the snapshot), and with
    self-gravity (its tree is rebuilt from the positions alone)."""
    path = tmp_path / "s.toml"
    text = SCENE.format(dt=dt).replace("t_end = 5.0", "t_end = 2.5")
    if gravity == "self":
        text = text.replace("[effects.linear_gravity]", '[effects.self_gravity]\nG = "auto"')
    path.write_text(text)
    whole = tmp_path / "whole"
    run_scene(str(path), outdir=whole)
    assert_resumed_after_snapshot_equals(whole, 17, tmp_path / "cut")


def assert_resumed_after_snapshot_equals(whole, k, cut):
    """The finished run in `whole` copied to `cut` as if stopped right after snapshot k
    (everything later removed), resumed: the same files bit for bit."""
    shutil.copytree(whole, cut)
    for name in output_files(cut):
        if name.startswith("snapshot_") and int(name[9:13]) > k or name.startswith(("final", "summary")):
            (cut / name).unlink()
    resume_run(cut)
    assert_same_outputs(cut, whole)


def test_resume_of_a_finished_run_is_refused(reference, capsys):
    _, uninterrupted = reference
    assert main(["run", "--resume", str(uninterrupted)]) == 2
    assert "already reached t_end = 5" in capsys.readouterr().err


def test_same_inputs_give_bit_identical_outputs_on_any_thread_count(reference, tmp_path):
    """Run after run, and with one thread instead of all: the same bytes in every file
    (the wall time in summary.json aside)."""
    scene_path, uninterrupted = reference
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        run_scene(str(scene_path), outdir=tmp_path / "again")
    finally:
        numba.set_num_threads(threads)
    assert_same_outputs(tmp_path / "again", uninterrupted, local=TIMES)


def test_a_second_writer_is_refused_while_a_run_owns_its_folder(tmp_path):
    """While a run writes into its folder, a second run into it and a --resume of it are
    refused with one line naming the holder's PID (exit 2), and the first run goes on;
    once it has ended (here: SIGKILL, which drops the lock with the process), the folder
    is free again."""
    from toystar.simulation.folder import FolderLock

    scene_path = tmp_path / "long.toml"
    scene_path.write_text(SCENE.format(dt=0.01).replace("t_end = 5.0", "t_end = 1000.0"))
    out = tmp_path / "out"
    first = start_run(scene_path, out)
    try:
        wait_for(out / "snapshot_0003.hdf5", first)
        for argv in (["run", str(scene_path), "-o", str(out)], ["run", "--resume", str(out)]):
            done = subprocess.run([sys.executable, "-m", "toystar", *argv], capture_output=True, text=True)
            lines = done.stderr.strip().splitlines()
            assert done.returncode == 2 and len(lines) == 1, done.stderr
            assert lines[0] == (f"toystar: error: {out}: output folder in use by another toystar run "
                                f"(PID {first.pid}); wait for it to end, or choose another folder (-o)")
        assert first.poll() is None  # the first run goes on
        assert not (out / "summary.json").exists()
    finally:
        first.kill()
        first.wait()
    with FolderLock(out):  # the kernel dropped the killed run's lock
        pass
