"""Bad input through the command line: one line naming the file and line or key,
exit code 2, no traceback, and nothing written (issue 6)."""

import os

import pytest

from toystar.cli import main

GOOD_PARTICLE = "0.1 0.2 0.3 0 0 0 0.5\n"


def scene_text(particles="particles.dat", time="", star="", pressure="", damping="", output='dir = "out"'):
    return (f'[initial]\nfile = "{particles}"\n[time]\nt_end = 0.05\n{time}\n[star]\n{star}\n'
            f'[output]\n{output}\nplot = false\n[effects.pressure]\n{pressure}\n'
            f'[effects.linear_gravity]\n[effects.damping]\n{damping}\n')


def tree(root):
    """Every path under root with its contents: what a failed run must leave unchanged."""
    found = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs:
            found[os.path.relpath(os.path.join(folder, name), root)] = None
        for name in files:
            path = os.path.join(folder, name)
            with open(path, "rb") as f:
                found[os.path.relpath(path, root)] = f.read()
    return found


def fails_cleanly(root, capsys, argv, *expected):
    """Run the CLI; it must exit 2 with one line containing every expected text, print no
    traceback, and write nothing at all."""
    before = tree(root)
    capsys.readouterr()
    assert main(argv) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("toystar: error: "), err
    assert "Traceback" not in err and out == ""
    for text in expected:
        assert text in lines[0], lines[0]
    assert tree(root) == before
    return lines[0]


@pytest.fixture
def project(in_tmp):
    (in_tmp / "particles.dat").write_text(GOOD_PARTICLE * 3)
    (in_tmp / "s.toml").write_text(scene_text())
    return in_tmp


def test_the_good_scene_runs(project, capsys):
    """The reference for every case below: with nothing broken the run writes out/."""
    assert main(["run", "s.toml", "-q"]) == 0
    assert (project / "out" / "final.hdf5").exists()


def test_missing_scene_file(project, capsys):
    fails_cleanly(project, capsys, ["run", "nothere.toml"], "nothere.toml", "not found")


def test_resume_of_a_folder_that_is_not_a_run(project, capsys):
    fails_cleanly(project, capsys, ["run", "--resume", "nothere"], "nothere", "scene.toml")


@pytest.mark.parametrize("content, expected", [
    (b"", "no particles"),
    (b"# only a comment\n\n", "no particles"),
    (GOOD_PARTICLE.encode() + b"0.1 0.2 0.3 0 0\n", "particles.dat:2: expected 7 columns"),
    (GOOD_PARTICLE.encode() * 2 + b"1 2 3 4 5 6 7 8 9\n", "particles.dat:3: 9 columns, but earlier lines have 7"),
    (b"0.1 0.2 abc 0 0 0 0.5\n", "particles.dat:1: column z: not a number: 'abc'"),
    (b"0.1 0.2 0.3 0 0 0 0.5 1,5 2\n", "particles.dat:1: column rho: not a number: '1,5'"),
    (GOOD_PARTICLE.encode() + b"0.1 nan 0.3 0 0 0 0.5\n", "particles.dat:2: column y: nan (NaN or Inf)"),
    (b"0.1 0.2 0.3 0 -inf 0 0.5\n", "particles.dat:1: column vy: -inf (NaN or Inf)"),
    (b"0.1 0.2 0.3 0 0 0 1e999\n", "particles.dat:1: column m: 1e999 (NaN or Inf)"),
    (b"0.1 0.2 0.3 0 0 0 0\n", "particles.dat:1: column m: mass must be > 0, got 0"),
    (GOOD_PARTICLE.encode() * 4 + b"0.1 0.2 0.3 0 0 0 -0.5\n", "particles.dat:5: column m: mass must be > 0, got -0.5"),
    (b"\xff\xfe\x00\x01 binary", "particles.dat: cannot read the particle file"),
], ids=["empty", "only-comments", "wrong-column-count", "column-count-changes", "non-numeric",
        "non-numeric-rho", "nan", "inf", "overflow", "zero-mass", "negative-mass", "not-text"])
def test_bad_particle_file(project, capsys, content, expected):
    (project / "particles.dat").write_bytes(content)
    fails_cleanly(project, capsys, ["run", "s.toml"], expected)


def test_particle_file_that_is_a_folder(project, capsys):
    (project / "particles.dat").unlink()
    (project / "particles.dat").mkdir()
    fails_cleanly(project, capsys, ["run", "s.toml"], "particles.dat: is a folder")


@pytest.mark.parametrize("changes, expected", [
    ({"time": "t_ned = 1.0"}, "[time] unknown key 't_ned' (did you mean 't_end'?)"),
    ({"damping": "mu = 0.1"}, "[effects.damping] unknown key 'mu' (did you mean 'nu'?)"),
    ({"star": "gamma = 2.0"}, "[star] unknown key 'gamma'"),
    ({"time": 'dt = "0.01"'}, "[time] dt must be a number or \"auto\", got '0.01'"),
    ({"pressure": 'kernel = "cubic"'}, "[effects.pressure] kernel must be one of 'cubic_spline'"),
    ({"time": "dt = nan"}, "[time] dt must be a finite number"),
], ids=["mistyped-key", "mistyped-effect-key", "unknown-key", "wrong-type", "unknown-choice", "nan"])
def test_unknown_or_mistyped_parameter(project, capsys, changes, expected):
    (project / "s.toml").write_text(scene_text(**changes))
    fails_cleanly(project, capsys, ["run", "s.toml"], "s.toml: ", expected)


def test_unknown_section_and_effect(project, capsys):
    (project / "s.toml").write_text(scene_text() + "[outptu]\n")
    fails_cleanly(project, capsys, ["run", "s.toml"], "unknown section or key 'outptu' (did you mean 'output'?)")
    (project / "s.toml").write_text(scene_text() + "[effects.presure]\n")
    fails_cleanly(project, capsys, ["run", "s.toml"], "unknown effect 'presure' (did you mean 'pressure'?)")


@pytest.mark.parametrize("line, expected", [
    ('title = "a\\u0000b"', "title must not contain control characters"),
    ('description = "bell \\u0007"', "description must not contain control characters"),
])
def test_control_characters_in_the_title(project, capsys, line, expected):
    """A NUL reaches a string through a TOML escape; it would end in an HDF5 traceback."""
    (project / "s.toml").write_text(line + "\n" + scene_text())
    fails_cleanly(project, capsys, ["run", "s.toml"], "s.toml: ", expected)


def test_control_characters_in_a_path(project, capsys):
    (project / "s.toml").write_text(scene_text(output='dir = "out\\u0000x"'))
    fails_cleanly(project, capsys, ["run", "s.toml"], "[output] dir must be a file name without control characters")


def test_animate_with_a_negative_frame_rate_is_refused(project, capsys):
    """--fps -5 was an OverflowError traceback inside the GIF writer; argparse refuses it."""
    assert main(["run", "s.toml", "-q"]) == 0
    with pytest.raises(SystemExit) as exit_:
        main(["animate", "out", "--fps", "-5"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "argument --fps: must be at least 1, got -5" in err
    assert "Traceback" not in err and not (project / "out" / "animation.gif").exists()


@pytest.mark.parametrize("changes, expected", [
    ({"star": "R = 1e-300"}, 'lambda = "auto": the polytrope formula gives inf for [star]'),
    ({"star": "n = 1e300"}, 'lambda = "auto": the polytrope formula gives inf for [star]'),
    ({"time": "dt = 1e-300"}, "[time] dt = 1e-300 with t_end = 0.05 means 5e+298 steps; more than 1e+09"),
    ({"output": 'dir = "out"\nsnapshot_interval = 1e-9'}, "means 5e+07 snapshots; more than 1e+05"),
    ({"output": 'dir = "out"\nsnapshot_interval = 0.001'},
     "snapshot_interval = 0.001 is shorter than [time] dt = 0.01"),
])
def test_values_in_range_that_would_overflow_or_never_end(project, capsys, changes, expected):
    """Each passes its own range check, then overflowed (a ZeroDivisionError or
    OverflowError traceback), or asked for more steps or files than any run can use
    (a tiny snapshot interval silently shrank dt)."""
    (project / "s.toml").write_text(scene_text(**changes))
    fails_cleanly(project, capsys, ["run", "s.toml"], "s.toml: ", expected)


def test_more_particles_than_memory(in_tmp, capsys):
    """N = 1e14 was a numpy MemoryError traceback while drawing the ball."""
    (in_tmp / "s.toml").write_text('[initial]\nN = 100000000000000\n[output]\ndir = "out"\n[effects.pressure]\n')
    fails_cleanly(in_tmp, capsys, ["run", "s.toml"], "s.toml: [initial] N = 100000000000000 needs about",
                  "more than this machine's")


@pytest.mark.parametrize("command", [["plot", "out"], ["animate", "out"],
                                     ["bundle", "out", "--allow-changed-source"]])
def test_a_run_folder_whose_scene_copy_is_not_text(project, capsys, command):
    """A byte that is not UTF-8 in out/scene.toml was a UnicodeDecodeError traceback in
    the tools that read a run folder back."""
    assert main(["run", "s.toml", "-q"]) == 0
    with open(project / "out" / "scene.toml", "ab") as f:
        f.write(b"\xff\xfe")
    fails_cleanly(project, capsys, command, "out/scene.toml: cannot read the scene copy")


def test_invalid_toml(project, capsys):
    (project / "s.toml").write_text("[time\nt_end = 1\n")
    fails_cleanly(project, capsys, ["run", "s.toml"], "s.toml: invalid TOML", "line 1")


@pytest.mark.parametrize("changes, expected", [
    ({"pressure": "h = 0.0"}, "[effects.pressure] h must be > 0, got 0.0"),
    ({"pressure": "h = -0.2"}, "[effects.pressure] h must be > 0, got -0.2"),
    ({"time": "dt = 0"}, "[time] dt must be > 0, got 0"),
    ({"time": "dt = -0.01"}, "[time] dt must be > 0, got -0.01"),
    ({"time": "t_end = 0.0"}, "[time] t_end must be > 0, got 0.0"),
    ({"time": "t_end = -5.0"}, "[time] t_end must be > 0, got -5.0"),
    ({"star": "n = 0"}, "[star] n must be > 0, got 0"),
    ({"star": "n = -1.5"}, "[star] n must be > 0, got -1.5"),
    ({"star": "K = 0.0"}, "[star] K must be > 0, got 0.0"),
    ({"star": "K = -0.1"}, "[star] K must be > 0, got -0.1"),
    ({"damping": "nu = -0.1"}, "[effects.damping] nu must be >= 0, got -0.1"),
    ({"time": 'dt = "auto"\ncourant = 0.8'}, "[time] courant must be in (0, 0.5], got 0.8"),
], ids=["h=0", "h<0", "dt=0", "dt<0", "t_end=0", "t_end<0", "n=0", "n<0", "K=0", "K<0", "nu<0", "courant>0.5"])
def test_out_of_range_value(project, capsys, changes, expected):
    """The keys the issue lists: h, dt, t_end, n, K <= 0 and nu < 0."""
    if "t_end" in changes.get("time", ""):
        text = scene_text().replace("t_end = 0.05\n", changes["time"] + "\n")
    else:
        text = scene_text(**changes)
    (project / "s.toml").write_text(text)
    fails_cleanly(project, capsys, ["run", "s.toml"], "s.toml: ", expected)


def test_output_folder_that_cannot_be_written(project, capsys):
    """Tests run as root, which chmod cannot stop: the folder's parent is a regular file."""
    (project / "blocker").write_text("a file, not a folder")
    (project / "s.toml").write_text(scene_text(output='dir = "blocker/out"'))
    fails_cleanly(project, capsys, ["run", "s.toml"], "blocker/out: output folder cannot be created")
    fails_cleanly(project, capsys, ["run", "s.toml", "-o", "blocker/deeper/out"], "blocker/deeper/out")


def test_missing_particle_file_with_an_unwritable_output_folder_creates_nothing(project, capsys):
    """A missing particle file is created from [initial] N and seed (as mk_ini.py would),
    but not when the run cannot write its outputs anyway."""
    (project / "particles.dat").unlink()
    (project / "blocker").write_text("")
    (project / "s.toml").write_text(scene_text(output='dir = "blocker/out"'))
    fails_cleanly(project, capsys, ["run", "s.toml"], "output folder cannot be created")


def test_ctrl_c_outside_the_time_loop_is_one_line_and_exit_130(monkeypatch, capsys):
    import toystar.cli

    def interrupted(args):
        raise KeyboardInterrupt
    monkeypatch.setattr(toystar.cli, "cmd_scenes", interrupted)
    assert toystar.cli.main(["scenes"]) == 130
    err = capsys.readouterr().err
    assert err == "toystar: interrupted\n"


def test_a_full_disk_mid_run_is_one_line_and_exit_1(project, monkeypatch, capsys):
    """Not bad input but the machine: an OSError while writing (here ENOSPC at the third
    snapshot) names the file and the reason in one line, without a traceback."""
    import errno

    from toystar.io import snapshots
    written = []
    write = snapshots.SnapshotWriter.write

    def filling(self, path, *args):
        if len(written) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        written.append(path)
        return write(self, path, *args)
    monkeypatch.setattr(snapshots.SnapshotWriter, "write", filling)
    (project / "s.toml").write_text(scene_text(output='dir = "out"\nsnapshot_interval = 0.01'))
    assert main(["run", "s.toml", "-q"]) == 1
    err = capsys.readouterr().err
    assert err == f"toystar: error: {os.path.join('out', 'snapshot_0002.hdf5')}: No space left on device\n"
