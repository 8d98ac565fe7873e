"""Fault injection (issue 16): signals at chosen moments, the final writes included; two
writers; a folder holding another run; a full disk; malformed files of toystar's own;
values that pass validation and overflow later; a read-only install. Each must end in
exit 0, 2 or 3 (1 for the machine's disk, 130 for a signal), one line and no traceback,
and leave a folder that ``--resume`` completes bit for bit."""

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
from contextlib import nullcontext
from pathlib import Path

import h5py
import numpy as np
import pytest
from fault_launcher import command as fault_command
from fault_launcher import fault as injected
from test_resume import assert_same_outputs

from toystar.cli import main
from toystar.io.snapshots import load_snapshot
from toystar.simulation.folder import FolderLock
from toystar.simulation.run_folder import RunFolder

SCENE = """title = "fault-test"
[initial]
N = 200
seed = 5
[time]
t_end = 0.5
dt = 0.01
[output]
snapshot_interval = 0.1
plot = true
[effects.pressure]
h = 0.3
[effects.linear_gravity]
[effects.damping]
nu = 0.1
"""
ENV = {**os.environ, "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "1")}


def tree(root):
    """{relative path: bytes} of every file under root."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(Path(root).rglob("*")) if p.is_file()}


def one_line_error(err, *expected):
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith("toystar: error: "), err
    for text in expected:
        assert text in lines[0], lines[0]
    return lines[0]


def cli(capsys, *argv):
    """main(argv) in this process: (exit code, stderr)."""
    capsys.readouterr()
    code = main(list(argv))
    return code, capsys.readouterr().err


def toystar_process(*argv, fault=None, cwd=None):
    """`toystar ARGV` in a process of its own; with `fault` ("KILL@final.dat"), through
    tests/fault_launcher.py: the process sends itself the signal right after writing the file."""
    args = fault_command(fault, *argv) if fault else [sys.executable, "-m", "toystar", *argv]
    return subprocess.run(args, capture_output=True, text=True, env=ENV, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run of SCENE, figures included."""
    root = tmp_path_factory.mktemp("faults")
    (root / "s.toml").write_text(SCENE)
    assert main(["run", str(root / "s.toml"), "-q", "-o", str(root / "whole")]) == 0
    return root / "s.toml", root / "whole"


# -- signals at chosen moments -------------------------------------------------------

@pytest.mark.parametrize("fault", [
    "KILL@snapshot_0000.hdf5", "KILL@snapshot_0002.hdf5", "KILL@snapshot.xmf", "TERM@snapshot_0003.hdf5",
    "INT@diagnostics.csv", "KILL@final.hdf5", "KILL@final.xmf", "TERM@final.xmf", "TERM@final.hdf5",
    "KILL@final.dat", "INT@final.dat", "KILL@radial_density.png",
    "INT@radial_density.png", "TERM@diagnostics.png", "KILL@summary.json"])
def test_a_signal_at_any_moment_leaves_a_folder_that_resume_completes_bit_for_bit(reference, tmp_path, capsys,
                                                                                fault):
    """The process sends itself the signal right after writing the named file
    (tests/fault_launcher.py): in the time loop, and at each step of the final writes."""
    scene_path, whole = reference
    out = tmp_path / "out"
    done = toystar_process("run", str(scene_path), "-q", "-o", str(out), fault=fault)
    name, written = fault.split("@")
    if name == "KILL":
        assert done.returncode == -signal.SIGKILL and done.stderr == ""
    else:
        assert done.returncode == 130
        line = one_line_error(done.stderr, f"stopped by signal SIG{name}", f"'toystar run --resume {out}'")
        if written not in ("snapshot_0002.hdf5", "snapshot_0003.hdf5", "diagnostics.csv"):
            assert "while writing the final outputs" in line
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["phase"] != "done"
    assert not (out / "summary.json").exists() or manifest["phase"] == "finishing"
    # a folder interrupted anywhere is not a finished run to the tools
    code, err = cli(capsys, "bundle", str(out), "--allow-changed-source")
    assert code == 2 and "the run has not finished (continue it with 'toystar run --resume" in err
    code, err = cli(capsys, "run", "--resume", str(out), "-q")
    assert code == 0, err
    assert_same_outputs(out, whole)
    assert json.loads((out / "manifest.json").read_text())["phase"] == "done"
    code, err = cli(capsys, "run", "--resume", str(out))
    assert code == 2 and "already reached t_end = 0.5 and wrote its outputs; nothing to resume" in err


def test_resume_of_a_finished_run_without_snapshots_is_refused_not_rerun(in_tmp, capsys):
    """snapshot_interval = 0: only snapshot_0000 and final.hdf5; --resume reran the whole
    run from snapshot_0000 (final.hdf5 was not a snapshot to it)."""
    (in_tmp / "s.toml").write_text(SCENE.replace("snapshot_interval = 0.1", "snapshot_interval = 0")
                                   .replace("plot = true", "plot = false"))
    assert main(["run", "s.toml", "-q", "-o", "out"]) == 0
    before = tree(in_tmp / "out")
    code, err = cli(capsys, "run", "--resume", "out")
    assert code == 2
    one_line_error(err, "out: the run already reached t_end = 0.5 and wrote its outputs; nothing to resume")
    assert tree(in_tmp / "out") == before


# -- two writers -----------------------------------------------------------------------

def test_a_second_writer_and_a_tool_are_refused_while_the_folder_is_held(reference, tmp_path, capsys):
    """flock locks are per open file: this process holding the lock stands for a run still
    writing. A run, a --resume and animate (which lists its movie in the manifest) are
    refused naming the holder's PID, and write nothing."""
    scene_path, whole = reference
    out = tmp_path / "out"
    shutil.copytree(whole, out)
    before = tree(out)
    with FolderLock(out):
        for argv in (["run", str(scene_path), "-o", str(out), "--overwrite"], ["run", "--resume", str(out)],
                     ["animate", str(out)]):
            code, err = cli(capsys, *argv)
            assert code == 2
            one_line_error(err, f"{out}: output folder in use by another toystar run (PID {os.getpid()})")
        assert tree(out) == before


# -- a folder holding another run ---------------------------------------------------------

def test_a_folder_holding_another_run_is_refused_or_replaced_with_overwrite(in_tmp, capsys):
    """A longer run in out/, a file of the user's beside it; a shorter run into out/ is
    refused (even the same scene: a rerun is another run) unless --overwrite, which
    removes the old run's files, so that no later snapshot of it is left for animate,
    and never the user's."""
    long_scene = SCENE.replace("t_end = 0.5", "t_end = 1.0").replace("plot = true", "plot = false")
    (in_tmp / "long.toml").write_text(long_scene)
    (in_tmp / "short.toml").write_text(long_scene.replace("t_end = 1.0", "t_end = 0.3"))
    assert main(["run", "long.toml", "-q", "-o", "out"]) == 0
    assert main(["animate", "out", "-q", "-o", "out/animation.gif"]) == 0
    (in_tmp / "out" / "notes.txt").write_text("mine")
    (in_tmp / "out" / "snapshot_0099.hdf5").write_text("not toystar's: the manifest does not list it")
    before = tree(in_tmp / "out")
    for scene_file in ("short.toml", "long.toml"):
        code, err = cli(capsys, "run", scene_file, "-o", "out")
        assert code == 2
        one_line_error(err, "out: output folder holds another run", "pass --overwrite",
                       "'toystar run --resume out'")
        assert tree(in_tmp / "out") == before

    assert main(["run", "short.toml", "-q", "-o", "out", "--overwrite"]) == 0
    names = sorted(p.name for p in (in_tmp / "out").iterdir())
    assert names == [".toystar.lock", "diagnostics.csv", "final.dat", "final.hdf5", "final.xmf", "manifest.json",
                     "notes.txt", "scene.toml", "snapshot.xmf", "snapshot_0000.hdf5", "snapshot_0001.hdf5",
                     "snapshot_0002.hdf5", "snapshot_0003.hdf5", "snapshot_0099.hdf5",
                     "summary.json"]  # animation.gif went with its run
    assert (in_tmp / "out" / "notes.txt").read_text() == "mine"
    folder = RunFolder(in_tmp / "out")
    assert [s.time for s in folder.snapshots()] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert folder.summary()["t"] == 0.3


def test_an_interrupted_rerun_is_not_bundled_beside_the_old_runs_summary(in_tmp, capsys):
    (in_tmp / "s.toml").write_text(SCENE.replace("plot = true", "plot = false"))
    assert main(["run", "s.toml", "-q", "-o", "out"]) == 0
    done = toystar_process("run", "s.toml", "-q", "-o", "out", "--overwrite", fault="KILL@snapshot_0002.hdf5",
                           cwd=in_tmp)
    assert done.returncode == -signal.SIGKILL
    assert not (in_tmp / "out" / "summary.json").exists()  # the old run's went first
    code, err = cli(capsys, "bundle", "out", "--allow-changed-source")
    assert code == 2
    one_line_error(err, "out: no summary.json; the run has not finished")


def test_a_folder_of_an_older_toystar_without_manifest(reference, tmp_path, capsys):
    """No manifest: the readers find the files by name as before; a new run is refused,
    and --overwrite removes toystar's own names only."""
    scene_path, whole = reference
    out = tmp_path / "old"
    shutil.copytree(whole, out)
    (out / "manifest.json").unlink()
    (out / "notes.txt").write_text("mine")
    assert len(RunFolder(out).snapshots()) == 6
    code, err = cli(capsys, "run", str(scene_path), "-o", str(out))
    assert code == 2
    one_line_error(err, "holds files named as toystar's outputs (snapshot_0000.hdf5, snapshot_0001.hdf5, "
                        "snapshot_0002.hdf5 and 12 more) but no manifest.json", "pass --overwrite to remove them")
    code, err = cli(capsys, "run", "--resume", str(out))
    assert code == 2 and "already reached t_end" in err
    assert main(["run", str(scene_path), "-q", "-o", str(out), "--overwrite"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    (out / "notes.txt").unlink()
    assert_same_outputs(out, whole)


# -- a full disk ---------------------------------------------------------------------------

@pytest.mark.parametrize("writer", ["final.dat", "final.hdf5", "summary.json", "diagnostics.png"])
def test_a_full_disk_during_the_final_writes_names_the_file_and_resume_completes(reference, tmp_path, capsys,
                                                                               monkeypatch, writer):
    """A writer that fails with ENOSPC (as a full disk makes it): one line naming the
    file, exit 1; once there is room, --resume completes the outputs bit for bit."""
    import matplotlib.figure

    from toystar.io import snapshot_writer
    scene_path, whole = reference
    out = tmp_path / "out"

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def only(name, write):  # the writer fails for `name` (its temporary file) only
        return lambda target, *a, **k: full() if name in str(target) else write(target, *a, **k)
    if writer == "final.dat":
        monkeypatch.setattr(np, "savetxt", only("final.dat", np.savetxt))
    elif writer == "final.hdf5":
        # h5py (errno only inside a message of several lines) writes a layout's first
        # file; the later ones are its image written as bytes (io/snapshot_writer.py): both fail
        h5py_file = h5py.File

        def h5py_full(target, *a, **k):
            if "final.hdf5" in str(target):
                raise OSError(None, "Unable to synchronously create file (write to backing store failed:\n"
                                    ", errno = 28, error message = 'No space left on device')")
            return h5py_file(target, *a, **k)
        monkeypatch.setattr(snapshot_writer.h5py, "File", h5py_full)
        monkeypatch.setattr(Path, "write_bytes", only("final.hdf5", Path.write_bytes))
    elif writer == "summary.json":
        monkeypatch.setattr(Path, "write_text", only("summary.json", Path.write_text))
    else:
        savefig = matplotlib.figure.Figure.savefig
        monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                            lambda fig, target, *a, **k: full() if "diagnostics.png" in str(target)
                            else savefig(fig, target, *a, **k))
    code, err = cli(capsys, "run", str(scene_path), "-q", "-o", str(out))
    assert code == 1
    assert err == f"toystar: error: {out / writer}: No space left on device\n"
    assert not list(out.glob(".*tmp*"))
    monkeypatch.undo()
    code, err = cli(capsys, "run", "--resume", str(out), "-q")
    assert code == 0, err
    assert_same_outputs(out, whole)


@pytest.fixture
def small_filesystem(tmp_path):
    """A 300 KiB tmpfs, where the machine lets this process mount one (root in a
    container that allows it); else the test is skipped (the failing writers above stand in)."""
    mount = tmp_path / "small"
    mount.mkdir()
    if shutil.which("mount") is None or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=300k", "tmpfs",
                                                         str(mount)], capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small filesystem here")
    yield mount
    if subprocess.run(["umount", str(mount)], capture_output=True).returncode != 0:
        subprocess.run(["umount", "-l", str(mount)], check=True)  # (busy: detached now, freed when released)


def test_a_real_full_disk_is_one_line_and_leaves_only_complete_files(reference, small_filesystem, capsys):
    scene_path, whole = reference
    out = small_filesystem / "out"
    code, err = cli(capsys, "run", str(scene_path), "-q", "-o", str(out))
    assert code == 1
    line = one_line_error(err, "No space left on device")
    assert line.startswith(f"toystar: error: {out}/")
    assert not list(out.glob(".*tmp*"))
    for path in out.glob("*.hdf5"):
        with h5py.File(path, "r") as f:
            assert f["PartType0/Coordinates"].shape == (200, 3)


# -- toystar's own files, malformed ---------------------------------------------------------

def _no_part_type(out):
    with h5py.File(out / "final.hdf5", "a") as f:
        del f["PartType0"]


def _attribute(name, value, file="final.hdf5", group="Header"):
    def craft(out):
        with h5py.File(out / file, "a") as f:
            f[group].attrs[name] = value
    return craft


def _truncate(out):
    data = (out / "final.hdf5").read_bytes()
    (out / "final.hdf5").write_bytes(data[:5000])


def _density_2d(out):
    with h5py.File(out / "final.hdf5", "a") as f:
        del f["PartType0/Density"]
        f["PartType0/Density"] = np.ones((200, 3))


def _edit_summary(**changes):
    def edit(out):
        summary = json.loads((out / "summary.json").read_text())
        summary.update(changes)
        (out / "summary.json").write_text(json.dumps({k: v for k, v in summary.items() if v is not None}))
    return edit


def _write(name, content):
    return lambda out: (out / name).write_bytes(content)


MALFORMED = {
    "final-without-PartType0": (_no_part_type, "final.hdf5"),
    "time-nan": (_attribute("Time", np.array([np.nan])), "final.hdf5: not a usable snapshot: Time = nan"),
    "time-a-string": (_attribute("Time", np.array([b"noon"])), "final.hdf5: not a toystar/SWIFT snapshot"),
    "step-nan": (_attribute("step", np.nan, group="Toystar"), "final.hdf5: not a toystar/SWIFT snapshot"),
    "box-negative": (_attribute("BoxSize", np.full(3, -1.0)), "final.hdf5: not a usable snapshot: BoxSize"),
    "star-a-string": (_attribute("resolved/star/R", "x" * 100_000, group="Parameters"),
                      "final.hdf5: Parameters attribute resolved/star/R"),
    "truncated-hdf5": (_truncate, "final.hdf5: not a readable toystar/SWIFT snapshot"),
    "summary-not-json": (_write("summary.json", b"{garbage"), "summary.json: not valid JSON"),
    "summary-a-list": (_write("summary.json", b"[1, 2]"), "summary.json: not a toystar summary"),
    "summary-wrong-types": (_write("summary.json", b'{"scene": "x", "N": "many", "t": 1}'),
                            "summary.json: not a toystar summary (N = 'many', not int)"),
    "summary-energy-strings": (_edit_summary(energy={"total": "high"}),
                               "summary.json: not a toystar summary (energy must map"),
    "summary-half-density": (_edit_summary(central_density=None),
                             "summary.json: not a toystar summary (density_rms_error without central_density)"),
    "summary-not-utf8": (_write("summary.json", b"\xff\xfe{}"), "summary.json: not valid JSON"),
    "manifest-garbage": (_write("manifest.json", b"\x00\x01"), "manifest.json: not valid JSON"),
    "manifest-escapes": (_write("manifest.json", json.dumps(
        {"toystar_manifest": 1, "scene_sha256": "", "phase": "done", "snapshots": 1,
         "files": ["../../etc/passwd"]}).encode()), "manifest.json: not a toystar manifest"),
    "diagnostics-binary": (_write("diagnostics.csv", bytes(range(256)) * 8), "diagnostics.csv: cannot read"),
    "diagnostics-garbage": (_write("diagnostics.csv", b"a,b\n1,2\n"), "diagnostics.csv: not a toystar diagnostics"),
    "diagnostics-columns-missing": (_write("diagnostics.csv", b"t,step\n0,0\n1,1\n"),
                                    "diagnostics.csv: not a toystar diagnostics table (no column 'E_kinetic')"),
    "density-2d": (_density_2d, "final.hdf5: not a usable snapshot: PartType0/Density has shape (200, 3)"),
    "scene-copy-not-utf8": (lambda out: (out / "scene.toml").write_bytes((out / "scene.toml").read_bytes() + b"\xff"),
                            "scene.toml: cannot read the scene copy"),
}
# which commands read which file (a file a command does not read cannot fail it)
READS = {"plot": {"final", "time", "step", "box", "star", "truncated", "manifest", "diagnostics", "scene", "density"},
         "animate": {"final", "time", "step", "box", "truncated", "manifest", "scene", "density"},
         "bundle": set(k.split("-")[0] for k in MALFORMED) - {"diagnostics"},
         "resume": {"manifest", "scene"}}


@pytest.mark.parametrize("command, case", [(command, case) for command in READS for case in MALFORMED
                                           if case.split("-")[0] in READS[command]])
def test_a_malformed_file_of_a_run_is_one_line_naming_it(reference, tmp_path, capsys, case, command):
    _, whole = reference
    out = tmp_path / "out"
    shutil.copytree(whole, out)
    for name in ("radial_density.png", "diagnostics.png"):  # so that bundle redraws them from the files
        (out / name).unlink()
    craft, expected = MALFORMED[case]
    craft(out)
    before = tree(out)
    argv = {"plot": ["plot", str(out)], "animate": ["animate", str(out), "-o", str(out / "animation.gif")],
            "bundle": ["bundle", str(out), "--allow-changed-source"], "resume": ["run", "--resume", str(out)]}
    code, err = cli(capsys, *argv[command])
    assert code == 2
    one_line_error(err, expected)
    assert {k: v for k, v in tree(out).items() if k != ".toystar.lock"} == \
        {k: v for k, v in before.items() if k != ".toystar.lock"}


# -- values that pass validation ---------------------------------------------------------------

@pytest.mark.parametrize("star, pressure, time, extra, code, expected", [
    ("R = 1e-300", "", "", "", 2, 'lambda = "auto": the polytrope formula gives inf'),
    ("n = 1e300", "", "", "", 2, 'lambda = "auto": the polytrope formula gives inf'),
    ("R = 1e300", "", "", "", 2, 'lambda = "auto": the polytrope formula gives inf'),
    ("K = 1e300", "", "", "", 3, "non-finite value (NaN/Inf) at step 1"),
    ("M = 1e300", "", "", "", 3, "the initial state already has a non-finite"),
    ("", "h = 1e-21", "", "", 0, None),
    ("", "h = 1e-300", "", "", 3, "the initial state's internal energy is inf"),
    ("", "h = 1e300", "", "", 2, "the scene's values overflow the floating-point range"),
    ("", "", "dt = 1e-300", "", 2, "means 5e+298 steps; more than 1e+09"),
    ("", "", "dt = 1e300", "", 0, None),
    ("", "", "", "[effects.linear_gravity]\nlambda = 1e300", 3, "non-finite value (NaN/Inf) at step 1"),
    ("", "", "", "[effects.damping]\nnu = 1e300", 0, None),
    ("", "", "", "[initial]\nN = 100000000000000", 2, "[initial] N = 100000000000000 needs about"),
], ids=["R=1e-300", "n=1e300", "R=1e300", "K=1e300", "M=1e300", "h=1e-21", "h=1e-300", "h=1e300", "dt=1e-300",
        "dt=1e300", "lambda=1e300", "nu=1e300", "N=1e14"])
def test_values_that_pass_validation_run_or_stop_cleanly(in_tmp, capsys, star, pressure, time, extra, code, expected):
    text = (f"[star]\n{star}\n[time]\nt_end = 0.05\n{time or 'dt = 0.01'}\n[output]\nsnapshot_interval = 0\n"
            f"plot = false\n[effects.pressure]\n{pressure}\n")
    text += extra + "\n" if extra.startswith("[initial]") else ""
    text += "[initial]\nN = 50\n" if not extra.startswith("[initial]") else ""
    if "linear_gravity" in extra:
        text += extra + "\n"
    else:
        text += "[effects.linear_gravity]\n"
    text += extra + "\n" if "damping" in extra else "[effects.damping]\n"
    (in_tmp / "s.toml").write_text(text)
    got, err = cli(capsys, "run", "s.toml", "-q", "-o", "out")
    assert got == code, err
    assert "Traceback" not in err
    if expected is not None:
        one_line_error(err, expected)
    if code == 2:
        assert not (in_tmp / "out").exists()
    if code == 3:
        assert (in_tmp / "out" / "last_good.hdf5").exists() or "initial state" in err


BODY = ("[time]\nt_end = 0.05\ndt = 0.01\n[output]\nsnapshot_interval = 0\nplot = false\n[effects.pressure]\n"
        "{pressure}\n[effects.{gravity}]\n{g}\n[[initial.bodies]]\nN = 50\nR = {R}\nM = {M}\n"
        "offset = {offset}\nvelocity = {velocity}\n")


@pytest.mark.parametrize("changes, code, expected", [
    ({"R": "1e-300"}, 0, None),
    ({"R": "1e300"}, 3, "the initial state's potential energy is inf"),
    ({"M": "1e300"}, 3, "the initial state already has a non-finite"),
    ({"offset": "[1e300, 0, 0]"}, 3, "the initial state's potential energy is inf"),
    ({"velocity": "[0, 1e300, 0]"}, 3, "the initial state's kinetic energy is inf"),
    ({"gravity": "self_gravity", "g": "G = 1e300"}, 3, "overflowing value (x^2 or v^2 past the float range"),
    ({"gravity": "self_gravity", "g": "G = 1e-300"}, 0, None),
    ({"pressure": "skin = 1e300"}, 2, "[effects.pressure] skin must be in [0, 10], got 1e+300"),
    ({"pressure": "h = 1e-300\nkernel = \"wendland_c4\""}, 3, "the initial state's internal energy is inf"),
], ids=["body-R=1e-300", "body-R=1e300", "body-M=1e300", "offset=1e300", "velocity=1e300", "G=1e300", "G=1e-300",
        "skin=1e300", "wendland-h=1e-300"])
def test_bodies_and_effects_that_overflow_run_or_stop_cleanly(in_tmp, capsys, changes, code, expected):
    values = {"pressure": "h = 0.3", "gravity": "linear_gravity", "g": "lambda = 1.0", "R": "1.0", "M": "1.0",
              "offset": "[0, 0, 0]", "velocity": "[0, 0, 0]", **changes}
    (in_tmp / "s.toml").write_text(BODY.format(**values))
    got, err = cli(capsys, "run", "s.toml", "-q", "-o", "out")
    assert got == code, err
    if expected is None:
        assert err == ""
    else:
        one_line_error(err, expected)
    refused = code == 2 or "initial state" in (expected or "")  # before the first byte of output
    assert (in_tmp / "out").exists() != refused


@pytest.mark.parametrize("time", ['dt = "auto"\ncourant = 1e-300', 't_end = 1e12\ndt = "auto"'],
                         ids=["courant=1e-300", "t_end=1e12"])
def test_a_dt_auto_with_too_many_steps_is_refused_up_front_like_a_fixed_dt(in_tmp, capsys, time):
    """Issue 28 item 23: t_end = 1e12 with dt = "auto" ran, wrote 5 files and stopped
    with exit 3, where a fixed dt is refused up front: both are refused before the
    first byte, with the estimate from the first step."""
    (in_tmp / "s.toml").write_text(SCENE.replace("t_end = 0.5\ndt = 0.01", time).replace("dt = 0.01", time)
                                   .replace("snapshot_interval = 0.1", "snapshot_interval = 0"))
    code, err = cli(capsys, "run", "s.toml", "-q", "-o", "out")
    assert code == 2
    one_line_error(err, 's.toml: [time] t_end = ', 'with dt = "auto" means about', "steps (the first is",
                   "more than 1e+09 are refused")
    assert not (in_tmp / "out").exists()


def test_a_dt_auto_that_collapses_during_the_run_stops_with_exit_3(in_tmp, capsys, monkeypatch):
    """A Courant step that collapses after the start (as in a blow-up): the watchdog stops
    the run with the state before it. The collapse is injected from step 3 on."""
    from toystar.simulation import time_loop

    real = time_loop.choose_dt
    monkeypatch.setattr(time_loop, "choose_dt", lambda scene, effects, state:
                        real(scene, effects, state) if state.step < 3 else 1e-300)
    (in_tmp / "s.toml").write_text(SCENE.replace("dt = 0.01", 'dt = "auto"'))
    code, err = cli(capsys, "run", "s.toml", "-q", "-o", "out")
    assert code == 3
    one_line_error(err, "time step dt = 1e-300 at step 3", "more than 1e+09",
                   "last good state saved to out/last_good.hdf5")
    assert load_snapshot(in_tmp / "out" / "last_good.hdf5").step == 3


def test_a_fixed_dt_far_past_the_stability_limit_stops_with_exit_3(in_tmp, capsys):
    """The production scene at dt = 2 (the limit is 0.086): the orbit grows until it
    overflows. It once ended in a ZeroDivisionError traceback in the Verlet skin."""
    text = (Path(__file__).resolve().parent.parent / "params.toml").read_text()
    text = (text.replace("dt = 0.01 ", "dt = 2.0 ").replace("t_end = 20.0", "t_end = 2000.0")
            .replace("snapshot_interval = 1.0", "snapshot_interval = 0").replace("plot = true", "plot = false")
            .replace('file = "random_distribution.dat"', "seed = 42"))
    text = text.replace("seed = 42\nN = 1000", "N = 1000").replace("seed = 42           # random", "# random", 1)
    (in_tmp / "s.toml").write_text(text)
    code, err = cli(capsys, "run", "s.toml", "-q", "-o", "out")
    assert code == 3
    one_line_error(err, "overflowing value (x^2 or v^2 past the float range, so its energy) at step",
                   "last good state", "out/last_good.hdf5")
    good = load_snapshot(in_tmp / "out" / "last_good.hdf5")
    assert np.all(np.isfinite(good["Coordinates"])) and good.time > 0


# -- command line options --------------------------------------------------------------------

@pytest.mark.parametrize("argv, expected", [
    (["run", "--resume", "out", "--overwrite"], "--resume out takes no --overwrite"),
    (["run", "--resume", "out", "-o", "elsewhere"], "--resume out takes no -o"),
    (["run", "other.toml", "--resume", "out"], "--resume out takes no a scene"),
])
def test_resume_takes_no_scene_folder_or_overwrite(in_tmp, capsys, argv, expected):
    code, err = cli(capsys, *argv)
    assert code == 2
    one_line_error(err, expected)


@pytest.mark.parametrize("argv", [["animate", "out", "--fps", "0"], ["animate", "out", "--fps", "x"],
                                  ["animate", "out", "--fps", str(10 ** 20)], ["study", "-j", "-1"]])
def test_bad_option_values_are_refused_by_the_parser(in_tmp, capsys, argv):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2 and "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("command", [["bundle", "out", "--allow-changed-source", "-o"],
                                     ["plot", "out/final.hdf5", "-o"], ["animate", "out", "-o"]])
@pytest.mark.parametrize("target", ["pipe.gif", "folder.gif"])
def test_an_output_that_is_not_a_regular_file_is_refused(reference, in_tmp, capsys, command, target):
    """A rename onto -o /dev/full replaced the device with the zip (as root); a pipe
    stands in for the device here."""
    shutil.copytree(reference[1], in_tmp / "out")
    if target == "pipe.gif":
        os.mkfifo(in_tmp / target)
    else:
        (in_tmp / target).mkdir()
    code, err = cli(capsys, *command, target)
    assert code == 2
    one_line_error(err, f"{target}: ", "give the name of a")
    assert (in_tmp / target).is_fifo() if target == "pipe.gif" else (in_tmp / target).is_dir()


@pytest.mark.parametrize("which", ["particle file", "scene file"])
def test_a_device_or_pipe_as_an_input_file_is_refused_not_read_forever(in_tmp, capsys, which):
    """file = "/dev/urandom" hung (read to the end, which never comes); a FIFO stands in
    for the device, and an alarm turns a regression into a failure instead of a hang."""
    os.mkfifo(in_tmp / "pipe")
    (in_tmp / "s.toml").write_text(SCENE.replace("[initial]", '[initial]\nfile = "pipe"').replace("N = 200\n", ""))

    def hung(signum, frame):
        raise AssertionError("the input was read as if it would end")
    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(20)
    try:
        code, err = cli(capsys, "run", "s.toml" if which == "particle file" else "pipe", "-o", "out")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert code == 2
    one_line_error(err, "pipe: is not a regular file (a device or a pipe); give a")
    assert not (in_tmp / "out").exists()


# -- a read-only install ----------------------------------------------------------------------

def test_a_read_only_install_runs_with_its_numba_cache_in_the_users_cache(tmp_path):
    """A copy of the package where nothing can be written beside the source (each
    __pycache__ a plain file: even root cannot create files in it, where chmod would not
    stop root) and NUMBA_CACHE_DIR unset: numba's cache goes to $XDG_CACHE_HOME/toystar/numba
    instead of a RuntimeError traceback at import."""
    package = Path(__file__).resolve().parent.parent / "toystar"
    install = tmp_path / "install"
    shutil.copytree(package, install / "toystar", ignore=shutil.ignore_patterns("__pycache__"))
    for folder in [install / "toystar", *(p for p in (install / "toystar").rglob("*") if p.is_dir())]:
        (folder / "__pycache__").write_text("")
    (tmp_path / "s.toml").write_text(SCENE.replace("plot = true", "plot = false")
                                     .replace("t_end = 0.5", "t_end = 0.05"))
    env = {k: v for k, v in ENV.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(install), XDG_CACHE_HOME=str(tmp_path / "cache"), PYTHONDONTWRITEBYTECODE="1")
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "s.toml", "-q", "-o", "out"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert list((tmp_path / "cache" / "toystar" / "numba").rglob("*.nbi"))  # the kernels were cached there


def test_a_home_where_no_cache_can_be_made_still_runs(tmp_path):
    """$XDG_CACHE_HOME under a plain file (nothing can be created there, not even by
    root) and no TOYSTAR_CACHE_DIR: the generated pair passes go to the temporary folder
    instead of the run failing on the user's cache."""
    (tmp_path / "blocker").write_text("")
    (tmp_path / "s.toml").write_text(SCENE.replace("plot = true", "plot = false")
                                     .replace("t_end = 0.5", "t_end = 0.05"))
    env = {k: v for k, v in ENV.items() if k != "TOYSTAR_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(tmp_path / "blocker" / "cache"), TMPDIR=str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "s.toml", "-q", "-o", "out"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert list((tmp_path / "tmp").glob("toystar-*/pair_passes/toystar_pair_pass_*.py"))


def test_with_no_writable_cache_anywhere_caching_is_off_with_one_line(monkeypatch, capsys):
    import numba.core.dispatcher

    from toystar import caches
    monkeypatch.setattr(caches, "private_folder", lambda *a, **k: (_ for _ in ()).throw(OSError("read-only")))
    monkeypatch.setattr(caches, "fresh_private_folder", lambda prefix: None)
    monkeypatch.setattr(numba.core.dispatcher.Dispatcher, "enable_caching",
                        numba.core.dispatcher.Dispatcher.enable_caching)  # restored after the test
    monkeypatch.setenv("NUMBA_CACHE_DIR", os.environ.get("NUMBA_CACHE_DIR", ""))  # restored too
    caches.choose_numba_cache(caches.__file__)
    err = capsys.readouterr().err
    assert err.startswith("toystar: warning: no writable folder for numba's cache") and err.count("\n") == 1

    @numba.njit(cache=True)  # would raise "no locator available" with caching on
    def twice(x):
        return 2 * x
    assert twice(3) == 6


# -- issue 28: symbolic links, the user's files, the tools' own outputs ------------------------

VICTIM = "the user's thesis\n"


@pytest.fixture
def victim(tmp_path):
    """A file of the user's outside the output folder, and a check that nothing outside
    the folder changed (its content, its kind and the files beside it)."""
    home = tmp_path / "home"
    home.mkdir()
    path = home / "thesis.tex"
    path.write_text(VICTIM)
    before = tree(home)

    class Victim(type(path)):
        def untouched(self):
            assert self.is_file() and not self.is_symlink()
            assert self.read_text() == VICTIM
            assert tree(home) == before
    return Victim(path)


def _plant(out, name, target):
    """A symbolic link `name` in out/ to `target` (whatever was there before goes)."""
    link = out / name
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(target)


LOCK_COMMANDS = {"run": ["run", "{scene}", "-o", "{out}", "--overwrite"], "resume": ["run", "--resume", "{out}"],
                 "plot": ["plot", "{out}"], "animate": ["animate", "{out}", "-o", "{out}/animation.gif"],
                 "bundle": ["bundle", "{out}", "--allow-changed-source"]}


@pytest.mark.parametrize("kind", ["symlink", "hard link"])
@pytest.mark.parametrize("command", LOCK_COMMANDS)
def test_a_lock_file_that_is_a_link_is_refused_and_the_users_file_kept(reference, tmp_path, capsys, victim,
                                                                       command, kind):
    """Issue 28 item 1: FolderLock opened .toystar.lock with "a+" and truncated it to
    write its PID, through a link to the user's file. Opened with O_NOFOLLOW, a symbolic
    link is refused in one line; a file with a second name (a hard link) is locked but
    never written. The user's file is kept either way."""
    scene_path, whole = reference
    out = tmp_path / "out"
    shutil.copytree(whole, out)
    (out / ".toystar.lock").unlink()
    if kind == "symlink":
        (out / ".toystar.lock").symlink_to(victim)
    else:
        os.link(victim, out / ".toystar.lock")
    before = tree(out)
    argv = [a.format(scene=scene_path, out=out) for a in LOCK_COMMANDS[command]]
    code, err = cli(capsys, *argv, "-q")
    victim.untouched()
    if kind == "symlink":
        assert code == 2
        one_line_error(err, f"{out / '.toystar.lock'}: is a symbolic link",
                       "toystar writes its lock only into a file of its own")
        assert tree(out) == before
    else:  # the command runs (resume: nothing to resume in a finished run)
        assert code == (2 if command == "resume" else 0), err


def test_the_write_probe_never_opens_a_file_already_in_the_folder(in_tmp, capsys, victim):
    """Issue 28 item 2: the probe of prepare_outdir wrote (emptied) out/.toystar-write-test
    through a link to the user's file. It is now a new file of a free name."""
    (in_tmp / "s.toml").write_text(SCENE.replace("plot = true", "plot = false"))
    (in_tmp / "out").mkdir()
    (in_tmp / "out" / ".toystar-write-test").symlink_to(victim)
    code, err = cli(capsys, "run", "s.toml", "-q", "-o", "out")
    assert code == 0, err
    victim.untouched()
    assert (in_tmp / "out" / ".toystar-write-test").is_symlink()  # the user's link stays too
    assert not [p for p in (in_tmp / "out").iterdir() if p.name.startswith(".toystar-write-test") and
                not p.is_symlink()]


@pytest.mark.parametrize("argv, expected", [
    (["plot", "out/final.hdf5", "-o", "out/final.hdf5"], "out/final.hdf5: is the input out/final.hdf5"),
    (["plot", "out/snapshot_0001.hdf5", "-o", "out/../out/snapshot_0001.hdf5"], "is the input"),
    (["plot", "out/snapshot_0001.hdf5", "-o", "out/summary.json"], "out/summary.json: is a file of the run in"),
    (["plot", "out/snapshot_0001.hdf5", "-o", "out/manifest.json"], "out/manifest.json: is a file of the run in"),
    (["bundle", "out", "--allow-changed-source", "-o", "out/final.hdf5"], "out/final.hdf5: is a file of the run"),
    (["bundle", "out", "--allow-changed-source", "-o", "out/scene.toml"], "out/scene.toml: is a file of the run"),
    (["bundle", "out", "--allow-changed-source", "-o", "out/snapshot_0003.hdf5"], "is a file of the run"),
], ids=["plot-onto-its-input", "plot-onto-its-input-relative", "plot-onto-summary", "plot-onto-manifest",
        "bundle-onto-final", "bundle-onto-scene", "bundle-onto-a-snapshot"])
def test_a_tool_never_writes_over_its_input_or_a_file_of_the_run(reference, in_tmp, capsys, argv, expected):
    """Issue 28 item 5: `plot out/final.hdf5 -o out/final.hdf5` left a PNG where the
    snapshot was, and `bundle out -o out/final.hdf5` a zip. An output that is the input
    or a file the run's manifest lists is refused, and nothing is written."""
    shutil.copytree(reference[1], in_tmp / "out")
    before = tree(in_tmp / "out")
    code, err = cli(capsys, *argv)
    assert code == 2
    one_line_error(err, expected, "give another file to write")
    assert tree(in_tmp / "out") == before


def test_resume_removes_only_the_temporary_files_toystar_wrote(reference, in_tmp, capsys):
    """Issue 28 item 6: the clean-up after a killed run removed every `.*.tmp[0-9]*`, a
    user's `.draft.tmp2024` among them. It now removes only toystar's own temporary
    files (.toystar-tmp<PID>.<a name the run lists>)."""
    scene_path, whole = reference
    done = toystar_process("run", str(scene_path), "-q", "-o", "out", fault="KILL@snapshot_0002.hdf5", cwd=in_tmp)
    assert done.returncode == -signal.SIGKILL
    out = in_tmp / "out"
    users = {".draft.tmp2024": "draft", ".scene.toml.tmp77": "mine", ".toystar-tmp12.notes.txt": "notes",
             "notes.tmp3": "n"}
    for name, text in users.items():
        (out / name).write_text(text)
    toystars = [".toystar-tmp999999.snapshot_0003.hdf5", ".toystar-tmp999999-2.manifest.json"]
    for name in toystars:  # as a kill while writing them leaves them
        (out / name).write_bytes(b"half")
    code, err = cli(capsys, "run", "--resume", str(out), "-q")
    assert code == 0, err
    assert {name: (out / name).read_text() for name in users} == users
    assert not any((out / name).exists() for name in toystars)
    for name in users:
        (out / name).unlink()
    assert_same_outputs(out, whole)


def test_overwrite_is_the_way_on_from_a_manifest_that_is_not_toystars(reference, in_tmp, capsys):
    """Issue 28 item 24: after `echo junk > out/manifest.json` the failure table said to
    rerun with --overwrite, which was refused ("not valid JSON"). The refusal and the
    readers now say --overwrite, and it works: the files with toystar's output names
    and the damaged manifest go, a file of another name stays."""
    scene_path, whole = reference
    out = in_tmp / "out"
    shutil.copytree(whole, out)
    (out / "manifest.json").write_text("junk\n")
    (out / "notes.txt").write_text("mine")
    code, err = cli(capsys, "plot", "out")
    assert code == 2
    one_line_error(err, "out/manifest.json: not valid JSON", "rerun the run with --overwrite")
    code, err = cli(capsys, "run", str(scene_path), "-o", "out")
    assert code == 2
    one_line_error(err, "out: output folder holds a manifest.json that is not toystar's and files named as "
                        "toystar's outputs", "pass --overwrite to remove them and run")
    code, err = cli(capsys, "run", str(scene_path), "-q", "-o", "out", "--overwrite")
    assert code == 0, err
    assert (out / "notes.txt").read_text() == "mine"
    (out / "notes.txt").unlink()
    assert_same_outputs(out, whole)


def test_a_manifest_claiming_more_snapshots_than_any_run_writes_is_not_toystars(reference, in_tmp, capsys):
    """Issue 28, also noticed: `snapshots: 10**6` made --overwrite stat a million names
    (30 s). A count above what a scene may ask for (MOST_SNAPSHOTS) is refused; the
    files present are found from one listing of the folder."""
    from toystar.simulation.folder import MOST_LISTED_SNAPSHOTS, Manifest
    out = in_tmp / "out"
    shutil.copytree(reference[1], out)
    manifest = json.loads((out / "manifest.json").read_text())
    (out / "manifest.json").write_text(json.dumps({**manifest, "snapshots": 10 ** 6}))
    code, err = cli(capsys, "plot", "out")
    assert code == 2
    one_line_error(err, "out/manifest.json: not a toystar manifest")
    (out / "manifest.json").write_text(json.dumps({**manifest, "snapshots": MOST_LISTED_SNAPSHOTS}))
    assert [p.name for p in Manifest.load(out).snapshot_paths()] == [f"snapshot_{k:04d}.hdf5" for k in range(6)]


def test_the_tools_refuse_a_run_that_has_not_finished_animate_unless_partial(reference, in_tmp, capsys):
    """Issue 28 item 25: animate on a killed run wrote a partial GIF with exit 0 where
    the documentation said it refuses. It refuses in one line, writing nothing, as plot
    and bundle do; with --partial it makes the movie of the snapshots so far."""
    scene_path, _ = reference
    done = toystar_process("run", str(scene_path), "-q", "-o", "out", fault="KILL@snapshot_0003.hdf5", cwd=in_tmp)
    assert done.returncode == -signal.SIGKILL
    before = tree(in_tmp / "out")
    for argv in (["plot", "out"], ["bundle", "out", "--allow-changed-source"]):
        code, err = cli(capsys, *argv)
        assert code == 2
        one_line_error(err, "the run has not finished (continue it with 'toystar run --resume out'")
        assert tree(in_tmp / "out") == before
    code, err = cli(capsys, "animate", "out", "-o", "out/animation.gif")
    assert code == 2
    one_line_error(err, "out: the run has not finished (continue it with 'toystar run --resume out', or pass "
                        "--partial")
    assert tree(in_tmp / "out") == before
    code, err = cli(capsys, "animate", "out", "-q", "-o", "out/animation.gif", "--partial")
    assert code == 0, err
    from PIL import Image
    with Image.open(in_tmp / "out" / "animation.gif") as gif:
        assert gif.n_frames == 4  # snapshots 0 to 3


@pytest.mark.parametrize("fps", ["10000", "51"])
def test_animate_refuses_a_frame_rate_beyond_what_a_gif_can_show(reference, in_tmp, capsys, fps):
    """Issue 28 item 10: --fps 10000 was accepted (and drew the last frame 10,000 times)."""
    shutil.copytree(reference[1], in_tmp / "out")
    before = tree(in_tmp / "out")
    code, err = cli(capsys, "animate", "out", "--fps", fps)
    assert code == 2
    one_line_error(err, f"--fps {fps}: must be a whole number from 1 to 50")
    assert tree(in_tmp / "out") == before


def test_animate_draws_each_frame_once_whatever_the_frame_rate(reference, in_tmp, monkeypatch):
    """Issue 28 item 10: the hold at the end of the GIF was the last frame drawn again
    round(fps) times, and every copy kept in memory. Each snapshot is drawn once, the
    hold is the last frame's duration, and a run with more snapshots than MOST_FRAMES
    is shown at that many, evenly spaced."""
    from PIL import Image

    from toystar.tools import animation
    shutil.copytree(reference[1], in_tmp / "out")
    drawn = []
    draw = animation.Movie.draw
    monkeypatch.setattr(animation.Movie, "draw", lambda movie, k: drawn.append(k) or draw(movie, k))
    for fps in (1, 50):
        drawn.clear()
        [gif] = animation.animate(in_tmp / "out", [in_tmp / f"fps{fps}.gif"], fps=fps)
        assert drawn == [0, 1, 2, 3, 4, 5]
        with Image.open(gif) as im:
            durations = []
            for k in range(im.n_frames):
                im.seek(k)
                durations.append(im.info["duration"])
        assert durations == [1000 // fps] * 5 + [1000 // fps + 1000]
    monkeypatch.setattr(animation, "MOST_FRAMES", 3)
    drawn.clear()
    [gif] = animation.animate(in_tmp / "out", [in_tmp / "few.gif"], fps=5)
    assert drawn == [0, 1, 2]
    folder = RunFolder(in_tmp / "out")
    assert [s.step for s in folder.snapshots(animation._frame_paths(folder))] == [0, 30, 50]  # first, middle, last


def test_a_closed_standard_output_does_not_fail_the_run(in_tmp):
    """Issue 28 item 21: `toystar run s.toml >&-` finished the run, then failed in entry()
    with AttributeError (sys.stdout is None), exit 1."""
    (in_tmp / "s.toml").write_text(SCENE.replace("plot = true", "plot = false"))
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "s.toml", "-o", "out"], cwd=in_tmp, env=ENV,
                          stdout=None, stderr=subprocess.PIPE, text=True, timeout=300,
                          preexec_fn=lambda: os.close(1))
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert json.loads((in_tmp / "out" / "manifest.json").read_text())["phase"] == "done"
    assert b"wall time" not in (in_tmp / "out" / "final.dat").read_bytes()  # no print landed in a file


def test_an_unknown_matplotlib_backend_is_ignored_with_one_warning(reference, in_tmp):
    """Issue 28 item 22: MPLBACKEND=nosuch made `toystar plot out` end in matplotlib's
    ValueError traceback. toystar draws only into files, with Agg: the variable is
    ignored, with one warning line."""
    shutil.copytree(reference[1], in_tmp / "out")
    for name in ("radial_density.png", "diagnostics.png"):
        (in_tmp / "out" / name).unlink()
    done = subprocess.run([sys.executable, "-m", "toystar", "plot", "out", "-q"], cwd=in_tmp,
                          env={**ENV, "MPLBACKEND": "nosuch"}, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ("toystar: warning: MPLBACKEND=nosuch is not a matplotlib backend; ignored (toystar draws "
                           "its figures into files with Agg)\n")
    assert (in_tmp / "out" / "radial_density.png").read_bytes() == (reference[1] / "radial_density.png").read_bytes()


# -- the two rules, over every name toystar writes in an output folder ---------------------------

WRITTEN = ["snapshot_0000.hdf5", "snapshot_0003.hdf5", "interrupted.hdf5", "final.hdf5", "snapshot.xmf", "final.xmf",
           "final.dat",
           "summary.json", "scene.toml", "manifest.json", "diagnostics.csv", "diagnostics.png", "radial_density.png",
           "animation.gif", "view.html", "toystar_submission.zip", ".toystar.lock", ".toystar-write-test"]
# .toystar-tmp<PID>.<name> of each name above, and .<name>.tmp<PID>, the name toystar
# gave its temporary files before (whose writers truncated the file a link there named)
TEMPORARY = "the temporary files"


def _steps(tmp_path, out):
    """Every command that writes, truncates or removes in out/: a run into it (which
    --overwrite replaces), a run stopped by SIGINT, its resume, the tools. The run draws
    no figures (plot and bundle do)."""
    quiet = ["-q"]
    scene_path = tmp_path / "light.toml"
    scene_path.write_text(SCENE.replace("t_end = 0.5", "t_end = 0.3").replace("plot = true", "plot = false"))
    return [("run", ["run", str(scene_path), "-o", str(out), "--overwrite", *quiet], None),
            ("stopped", ["run", str(scene_path), "-o", str(out), "--overwrite", *quiet], "INT@snapshot_0002.hdf5"),
            ("resume", ["run", "--resume", str(out), *quiet], None),
            ("plot", ["plot", str(out), *quiet], None),
            ("animate", ["animate", str(out), "-o", str(out / "animation.gif"), *quiet], None),
            ("view", ["view", str(out), "--max-points", "50", *quiet], None),
            ("bundle", ["bundle", str(out), "--allow-changed-source", *quiet], None),
            ("overwrite", ["run", str(scene_path), "-o", str(out), "--overwrite", *quiet], None)]


@pytest.mark.parametrize("name", WRITTEN + [TEMPORARY])
def test_no_command_follows_a_link_out_of_the_output_folder(tmp_path, capsys, victim, name):
    """Rule 1 of issue 28: toystar never follows a symbolic link out of its output
    folder when it writes, truncates or removes. A link to the user's file is planted
    under each name toystar writes (again before every command, in place of what the
    command left); whatever each command then does (runs, or refuses in one line), the
    user's file and everything beside it stay as they were."""
    out = tmp_path / "out"
    out.mkdir()
    names = [temp for n in WRITTEN for temp in (f".toystar-tmp{os.getpid()}.{n}", f".{n}.tmp{os.getpid()}")] \
        if name == TEMPORARY else [name]
    for what, argv, fault in _steps(tmp_path, out):
        for planted in names:
            _plant(out, planted, victim)
        with injected(fault) if fault else nullcontext():
            code, err = cli(capsys, *argv)
        assert code in (0, 2, 130), (what, err)
        assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, (what, err)
        victim.untouched()
        if name == ".toystar.lock":  # the lock is opened in place: every command is refused
            assert code == 2, (what, err)


USERS = {"notes.txt": "mine", ".draft.tmp2024": "draft", ".final.hdf5.tmp77": "not a temporary file of toystar's",
         ".toystar-tmp1.notes.txt": "a name toystar's temporary files would have, of a file it does not write",
         "snapshot_0099.hdf5": "not listed: the run wrote snapshots 0 to 3", "last_good.hdf5": "not listed",
         "final.hdf5.bak": "a copy", "summary.json~": "an editor's backup", "sub/final.hdf5": "in a sub-folder"}


def test_no_command_removes_a_file_toystar_did_not_create(tmp_path, capsys):
    """Rule 2 of issue 28: toystar removes only files it created itself, named in its
    manifest. Files of the user's beside a run (some with names like toystar's) survive
    every command; the run's own files do not survive --overwrite (the movie made by
    animate, listed in the manifest, goes with its run)."""
    out = tmp_path / "out"
    steps = _steps(tmp_path, out)
    code, err = cli(capsys, *steps[0][1])  # a run first: the user's files come beside it
    assert code == 0, err
    for name, text in USERS.items():
        (out / name).parent.mkdir(exist_ok=True)
        (out / name).write_text(text)
    for what, argv, fault in steps:
        with injected(fault) if fault else nullcontext():
            code, err = cli(capsys, *argv)
        assert code == (130 if fault else 0), (what, err)
        assert {name: (out / name).read_text() for name in USERS} == USERS, what
    assert not [name for name in ("animation.gif", "view.html", "toystar_submission.zip") if (out / name).exists()]
    assert not [p.name for p in out.iterdir() if p.name.startswith(".toystar-tmp") and p.name not in USERS]
