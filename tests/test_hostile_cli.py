"""Hostile input on every verb (issue 34, items 3-5, 9, 11-13, 15-16 and the
also-noticed ones), by class:

- every refusal comes before the first write: the project's tree (every path, its
  bytes, its mode and mtime) is the same after a refused command as before;
- a name or value with a control character is refused in one line, or written
  escaped, wherever it would reach a file; the recorded scene parses back to exactly
  the tables that ran (property-based);
- each refusal is one line on stderr, a non-zero exit, no traceback.

The refusals run in this process (toystar.cli.main), against one small finished run
made once for the module. The property tests are derandomised: the same examples
every run."""

import os
import shutil
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import toystar
from toystar.cli import main
from toystar.errors import UNPRINTABLE, ConfigError, ToystarError
from toystar.simulation.scene import apply_overrides, parse_scene, scene_and_text

SCENE = """title = "hostile"
[initial]
file = "s.dat"
N = 60
[time]
t_end = 0.04
dt = 0.01
[output]
dir = "done"
snapshot_interval = 0.02
plot = false
[effects.pressure]
h = 0.3
[effects.linear_gravity]
[effects.damping]
nu = 0.1
"""

# the characters that break a line, a TOML line or a terminal: one of each kind
CONTROL = {"newline": "\n", "return": "\r", "tab": "\t", "esc": "\x1b", "del": "\x7f", "nul": "\x00",
           "nel": "\x85", "line-separator": "\u2028"}


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """A project: s.toml, its s.dat, and done/, the finished run of s.toml (three snapshots)."""
    root = tmp_path_factory.mktemp("hostile")
    (root / "s.toml").write_text(SCENE)
    here = os.getcwd()
    os.chdir(root)
    try:
        assert main(["run", "s.toml", "-q"]) == 0
    finally:
        os.chdir(here)
    assert (root / "done" / "summary.json").exists() and (root / "s.dat").exists()
    return root


@pytest.fixture
def project(template, tmp_path, monkeypatch):
    root = tmp_path / "p"
    shutil.copytree(template, root, symlinks=True)
    monkeypatch.chdir(root)
    return root


def snapshot(root):
    """{path: (kind, bytes, mode, mtime)} of everything under root (links not followed),
    the root itself included: what a refused command must leave exactly as it was."""
    found = {}
    for folder, dirs, files in os.walk(root):
        for name in [".", *dirs, *files] if folder == str(root) else [*dirs, *files]:
            path = os.path.normpath(os.path.join(folder, name))
            st_ = os.lstat(path)
            data = None
            if os.path.isfile(path) and not os.path.islink(path):
                with open(path, "rb") as f:
                    data = f.read()
            found[os.path.relpath(path, root)] = (data, st_.st_mode, st_.st_mtime_ns)
    return found


def refused(root, capsys, argv, *expected, code=2):
    """main(argv) refuses: exit `code`, one line on stderr naming every `expected` text,
    nothing on stdout, no traceback, and the tree under root unchanged."""
    before = snapshot(root)
    capsys.readouterr()
    try:
        got = main(argv)
    except SystemExit as exc:  # argparse's refusal of an option
        got = exc.code
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert got == code, (got, err)
    assert "Traceback" not in err and out == "", err
    assert len(lines) == 1 and err.endswith("\n"), err
    for text in expected:
        assert text in lines[0], lines[0]
    assert snapshot(root) == before
    return lines[0]


# -- 1. names with control characters, on every verb that writes a name ---------------

NAME_ARGV = {
    "run -o": lambda bad: ["run", "s.toml", "-o", f"o{bad}ut"],
    "run [output] dir": lambda bad: ["run", "s.toml", "--set", f"output.dir={_toml_string(f'o{bad}ut')}"],
    "run [initial] file": lambda bad: ["run", "s.toml", "-o", "x", "--set",
                                       f"initial.file={_toml_string(f'n{bad}.dat')}"],
    "init -o": lambda bad: ["init", "-o", f"a{bad}b.toml"],
    "mkini -o": lambda bad: ["mkini", "-N", "10", "-o", f"a{bad}b.dat"],
    "mkini --plot": lambda bad: ["mkini", "-N", "10", "-o", "fresh.dat", "--plot", f"a{bad}b.png"],
    "relax -o": lambda bad: ["relax", "s.toml", "-o", f"r{bad}.dat"],
    "plot -o": lambda bad: ["plot", "done/final.hdf5", "-o", f"p{bad}.png"],
    "animate -o": lambda bad: ["animate", "done", "-o", f"m{bad}.gif"],
    "bundle -o": lambda bad: ["bundle", "done", "-o", f"b{bad}.zip"],
    "study -o": lambda bad: ["study", "--quick", "-o", f"s{bad}out"],
    "run --set key": lambda bad: ["run", "s.toml", "-o", "x", "--set", f"star.n{bad}=1.0"],
    "run --set value": lambda bad: ["run", "s.toml", "-o", "x", "--set", f"star.n=1.0{bad}"],
    "study --set": lambda bad: ["study", "--quick", "-o", "sout", "--set", f"study.seed=7{bad}"],
    "run --resume": lambda bad: ["run", "--resume", f"do{bad}ne"],
}


def _toml_string(text):
    """A TOML basic string holding text, its control characters as TOML escapes (so the
    --set text itself holds none: the scene's value does)."""
    return '"' + "".join(f"\\u{ord(c):04x}" if UNPRINTABLE.search(c) else c for c in text) + '"'


@pytest.mark.parametrize("char", CONTROL.values(), ids=CONTROL.keys())
@pytest.mark.parametrize("verb", NAME_ARGV)
def test_a_name_with_a_control_character_is_refused_before_any_write(project, capsys, verb, char):
    line = refused(project, capsys, NAME_ARGV[verb](char))
    assert not UNPRINTABLE.search(line)


def test_init_into_a_folder_is_refused_not_a_file_named_as_it(project, capsys):
    """Issue 34 item 12: `toystar init -o sub/` wrote a file named sub."""
    refused(project, capsys, ["init", "-o", "sub/"], "-o sub/: is a folder")
    (project / "sub").mkdir()
    refused(project, capsys, ["init", "-o", "sub"], "-o sub: is a folder")
    assert list((project / "sub").iterdir()) == []


@pytest.mark.parametrize("argv, expected", [
    (["init", "-o", "s.toml"], "already exists"),
    (["init", "-o", "s.dat/x.toml"], "s.dat is not a folder"),
    (["init", "nosuch"], "no built-in scene of that name"),
    (["mkini", "-N", "10", "-o", "s.dat"], "-o s.dat: already exists; pass --overwrite"),
    (["mkini", "-N", "10", "-o", "fresh.dat", "--plot", "s.toml"], "--plot s.toml: already exists"),
    (["mkini", "-N", "10", "-o", "fresh.dat", "--plot", "fresh.dat"], "is the input fresh.dat"),
    (["mkini", "-N", "10", "-o", "done"], "-o done: is a folder"),
    (["mkini", "-N", "10", "-o", "sub/"], "-o sub/: is a folder"),
    (["mkini", "-N", "10", "-o", "s.dat/x.dat"], "s.dat is not a folder"),
    (["mkini", "-N", "0", "-o", "fresh.dat"], "-N must be > 0"),
    (["relax", "s.toml", "-o", "s.toml"], "-o s.toml: is the input s.toml"),
    (["relax", "s.toml", "-o", "./s.toml", "--overwrite"], "is the input s.toml"),
    (["relax", "s.toml", "-o", "s.dat", "--overwrite"], "is the input s.dat"),
    (["relax", "s.toml", "-o", "done/scene.toml"], "already exists; pass --overwrite"),
    (["relax", "s.toml", "-o", "done"], "-o done: is a folder"),
    (["relax", "s.toml", "-o", "sub/"], "is a folder"),
    (["relax", "s.toml", "-o", "s.dat/r.dat"], "s.dat is not a folder"),
    (["relax", "s.toml", "-o", "r.dat", "--time", "inf"], "--time must be a finite number > 0, got inf"),
    (["relax", "s.toml", "-o", "r.dat", "--time", "nan"], "--time must be a finite number > 0, got nan"),
    (["relax", "s.toml", "-o", "r.dat", "--time", "0"], "--time must be a finite number > 0"),
    (["relax", "s.toml", "-o", "r.dat", "--time", "-3"], "--time must be a finite number > 0"),
    (["relax", "s.toml", "-o", "r.dat", "--nu", "inf"], "--nu must be a finite number > 0, got inf"),
    (["relax", "s.toml", "-o", "r.dat", "--nu", "0"], "--nu must be a finite number > 0"),
    (["relax", "nosuch.toml", "-o", "r.dat"], "nosuch.toml: scene file not found"),
    (["plot", "done/final.hdf5", "-o", "done/final.hdf5"], "is the input"),
    (["plot", "done/final.hdf5", "-o", "s.dat/x.png"], "s.dat"),
    (["animate", "done", "-o", "done/scene.toml"], "done/scene.toml"),
    (["bundle", "done", "-o", "done/summary.json"], "is a file of the run in"),
    (["bundle", "done", "-o", "done/manifest.json"], "is a file of the run in"),
    (["study", "--quick", "-o", "s.dat"], "s.dat is not a folder"),
    (["study", "--quick", "-o", "s.dat/sout"], "s.dat is not a folder"),
    (["study", "--quick", "--set", "study.nosuch=1"], "nosuch"),
    (["study", "--quick", "-o", "sout", "--scheduler", "not-an-address"], "cannot reach a Dask scheduler"),
    (["run", "--resume", "done"], "nothing to resume"),
    (["run", "--resume", "done", "--set", "star.n=2"], "takes no --set"),
    (["run", "--resume", "s.dat"], "no scene.toml here"),
])
def test_a_refused_command_changes_nothing(project, capsys, argv, expected):
    """Issue 34 item 3 (relax -o onto its scene), item 4's class on every verb: the
    refusal, in one line, before the first write; `toystar mkini` and `relax` replace an
    existing file only with --overwrite."""
    refused(project, capsys, argv, expected)


def test_a_refused_run_leaves_the_particle_file_as_it_was(template, project, capsys):
    """Issue 34 item 4: with done/ holding a run, `run s.toml --set initial.N=150
    --regenerate` exited 2 with s.dat already replaced; a refused run created a missing
    s.dat. Both are refused before the particle file is drawn to disk."""
    refused(project, capsys, ["run", "s.toml", "--set", "initial.N=150", "--regenerate"], "holds another run")
    (project / "s.dat").unlink()
    refused(project, capsys, ["run", "s.toml"], "holds another run")
    assert not (project / "s.dat").exists()
    # into a free folder the run writes it, and runs as the run that read it: bit for bit
    assert main(["run", "s.toml", "-o", "fresh", "-q"]) == 0
    assert (project / "s.dat").read_bytes() == (template / "s.dat").read_bytes()
    assert (project / "fresh" / "final.dat").read_bytes() == (template / "done" / "final.dat").read_bytes()


def test_a_resume_refused_leaves_the_folder_and_its_lock_untouched(project, capsys):
    """A refused resume wrote its PID into .toystar.lock (and removed stale temporary
    files) before finding the run finished or its scene copy changed."""
    (project / "done" / ".toystar-tmp999.snapshot_0001.hdf5").write_bytes(b"half")
    refused(project, capsys, ["run", "--resume", "done"], "nothing to resume")
    scene = project / "done" / "scene.toml"
    scene.write_text(scene.read_text().replace("nu = 0.1", "nu = 0.2"))
    refused(project, capsys, ["run", "--resume", "done"], "not the scene the run in done started with")


@pytest.mark.parametrize("deform, expected", [
    ("[[1e-300,0,0],[0,1,0],[0,0,1]]", "singular values are 1e-300 to 1"),
    ("[[1e-100,0,0],[0,1e50,0],[0,0,1e50]]", "singular values are 1e-100 to 1e+50"),
    ("[[1e4,0,0],[0,1,0],[0,0,1]]", "must lie in [0.001, 1000]"),
    ("[[1,0,0],[0,1,0],[0,0,1e-4]]", "must lie in [0.001, 1000]"),
    ("[[1,1e6,0],[0,1,0],[0,0,1]]", "stretched too far"),
    ("[[1,0,0],[0,1,0],[1,0,1e-9]]", "nearly singular"),
    ("[[1,0,0],[0,1,0],[0,0,-1]]", "det > 0"),
])
def test_an_affine_start_beyond_the_float_range_is_refused_before_writing(project, capsys, deform, expected):
    """Issue 34 item 9: a deform of det > 0 that overflowed solve_affine, leaving a
    half-made out/; and the det = 1 stretch to 1e-100 / 1e50 that ran to an infinite
    density error."""
    refused(project, capsys, ["run", "s.toml", "-o", "out", "--set", f"initial.deform={deform}"],
            "[initial] deform", expected)


@pytest.mark.parametrize("changes, expected", [
    (["initial.velocity_gradient=[[1e300,0,0],[0,1,0],[0,0,1]]"], "velocity_gradient is too large"),
    (["initial.velocity_gradient=[[0,2e3,0],[0,0,0],[0,0,0]]"], "largest singular value is 2e+03"),
    (["initial.rotate.a=1e-300", "initial.rotate.c=1", "initial.rotate.omega=0"],
     "[initial.rotate] a = 1e-300, c = 1, omega = 0: its A(0) or A'(0)"),
    (["initial.rotate.a=2e3", "initial.rotate.c=1", "initial.rotate.omega=0"], "stretched too far"),
    (["initial.rotate.a=1.1", "initial.rotate.c=1", "initial.rotate.omega=1e9"], "A'(0) is too large"),
])
def test_a_velocity_gradient_or_rotation_beyond_the_bounds_is_refused(project, capsys, changes, expected):
    refused(project, capsys, ["run", "s.toml", "-o", "out", *(a for c in changes for a in ("--set", c))], expected)


def test_a_deformed_start_within_the_bounds_runs(project, capsys):
    """The bounds leave the affine scenes' range: a 1:100 squeeze runs."""
    assert main(["run", "s.toml", "-o", "ok", "-q", "--set", "initial.deform=[[10,0,0],[0,1,0],[0,0,0.1]]"]) == 0


# -- 2. --set and the recorded scene -------------------------------------------------

def test_set_cannot_inject_a_table_into_the_recorded_scene(project, capsys):
    """Issue 34 item 5: --set $'star.n=1.0\\n[effects.viscosity]\\nalpha=5.0' ran with
    viscosity; a newline before [time] was a traceback."""
    for text in ("star.n=1.0\n[effects.viscosity]\nalpha=5.0", "star.n=1.0\n[time]\nt_end=1",
                 "time.t_end=0.02\r\n[effects.viscosity]"):
        refused(project, capsys, ["run", "s.toml", "-o", "x", "--set", text], "holds a control character")


def test_a_scene_file_named_with_a_newline_records_its_name_escaped(project, capsys):
    """A scene file named $'we\\nird.toml' plus any --set was a traceback: its name is
    written escaped in the scene copy's comment, which parses back to what ran."""
    weird = project / "we\nird.toml"
    weird.write_text(SCENE)
    assert main(["run", str(weird.name), "-o", "w", "-q", "--set", "time.t_end=0.02"]) == 0
    text = (project / "w" / "scene.toml").read_text()
    assert text.splitlines()[0] == "# we\\nird.toml with --set time.t_end=0.02"
    assert tomllib.loads(text) == apply_overrides(tomllib.loads(SCENE), ["time.t_end=0.02"])


def test_a_study_with_set_reruns_from_its_own_copy(project, tmp_path):
    """Issue 34 item 5: the study's study.toml kept an injected table, so a rerun from
    that copy was refused. The copy is the merged tables, which load back the same."""
    from toystar.tools.study import load_study

    study = load_study(None, ["study.seed=7", "relax.nu=1.0"])
    (tmp_path / "copy.toml").write_text(study.text)
    again = load_study(tmp_path / "copy.toml")
    assert again.study == study.study and again.relax == study.relax and tomllib.loads(study.text)
    with pytest.raises(ConfigError, match="holds a control character"):
        load_study(None, ["study.seed=7\n[extra]\nx=1"])


# deterministic, as the project's other property tests: the same examples every run
PROPERTY = settings(deadline=None, derandomize=True, database=None)
KEYS = st.sampled_from(["star.n", "star.K", "time.t_end", "initial.N", "initial.seed", "title", "description",
                        "output.snapshot_interval", "effects.damping.nu", "effects.pressure.h", "star",
                        "initial.deform", "x.y", "star.n.m"])
ODD_TEXT = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12) | st.sampled_from(
    ["\n[effects.viscosity]\nalpha=5.0", "\"", "'", "\\", "\"a\\nb\"", "[1, 2]", "{a = 1}", "1e400", "nan",
     "\u00e9t\u00e9", "\u2028", "# c", "\x1b[31m", "1.0\r", "true", "\"\\u0000\""])
ANY_TEXT = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=20)


def _quoted(text):
    """text as a TOML basic string: quotes and backslashes escaped, control characters as
    \\uXXXX (the --set text holds none; the value it gives may)."""
    body = text.replace("\\", "\\\\").replace('"', '\\"')
    return '"' + "".join(f"\\u{ord(c):04x}" if UNPRINTABLE.search(c) else c for c in body) + '"'


# texts a user might well give (a string of any characters, quoted; a number), and hostile ones
GOOD_SET = st.one_of(
    st.tuples(st.sampled_from(["title", "description"]), ANY_TEXT).map(lambda kv: f"{kv[0]}={_quoted(kv[1])}"),
    st.tuples(st.sampled_from(["star.n", "star.K", "time.t_end", "effects.damping.nu", "relax.nu"]),
              st.floats(0.05, 5.0)).map(lambda kv: f"{kv[0]}={kv[1]!r}"),
    st.tuples(st.sampled_from(["title", "study.seed", "initial.seed"]),
              st.integers(0, 10 ** 6)).map(lambda kv: f"{kv[0]}={kv[1]}"))
HOSTILE_SET = st.one_of(st.tuples(KEYS, ODD_TEXT).map("=".join), st.tuples(ODD_TEXT, ODD_TEXT).map("=".join),
                        ODD_TEXT)
SET_TEXTS = st.one_of(GOOD_SET, GOOD_SET, GOOD_SET, HOSTILE_SET)
GOOD_STUDY_SET = st.one_of(
    st.tuples(st.just("title"), ANY_TEXT).map(lambda kv: f"{kv[0]}={_quoted(kv[1])}"),
    st.integers(0, 10 ** 6).map(lambda v: f"study.seed={v}"),
    st.floats(0.05, 5.0).map(lambda v: f"relax.nu={v!r}"))
STUDY_SET_TEXTS = st.one_of(GOOD_STUDY_SET, GOOD_STUDY_SET, GOOD_STUDY_SET, HOSTILE_SET)
FILE_NAMES = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",), exclude_characters="/\x00"),
                     min_size=1, max_size=16).filter(lambda n: n not in (".", "..")).map(lambda n: n + ".toml")


@settings(PROPERTY, max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=FILE_NAMES, overrides=st.lists(SET_TEXTS, min_size=1, max_size=2))
def test_the_recorded_scene_parses_back_to_exactly_what_runs(tmp_path, name, overrides):
    """Property: for a scene file of any name and any --set texts (control characters,
    quotes, unicode, TOML fragments), scene_and_text either refuses in one line, or
    gives a text that tomllib reads back to exactly the tables the Scene was parsed
    from, and to the same Scene."""
    path = tmp_path / name
    try:
        path.write_text(SCENE)
    except OSError:  # a name this file system does not take (too long in bytes)
        return
    try:
        scene, text = scene_and_text(str(path), overrides)
    except ToystarError as exc:
        event("refused")
        assert len(str(exc).splitlines()) == 1 and not UNPRINTABLE.search(str(exc)), repr(str(exc))
        return
    finally:
        path.unlink()
    event("recorded")
    back = tomllib.loads(text)
    assert back == apply_overrides(tomllib.loads(SCENE), overrides)
    assert back == scene.raw
    again = parse_scene(back, scene.source)
    assert (again.star, again.initial, again.time, again.output, again.effects, again.title) == \
        (scene.star, scene.initial, scene.time, scene.output, scene.effects, scene.title)
    assert text.count("\n") == text.count("\n", text.index("\n")) and text.startswith("# ")


@settings(PROPERTY, max_examples=60)
@given(overrides=st.lists(STUDY_SET_TEXTS, min_size=1, max_size=2))
def test_the_studys_copy_parses_back_to_the_study_that_runs(overrides):
    """Property: the study's --set texts either are refused in one line, or its text
    (the study.toml it writes) loads back to the same study."""
    from toystar.tools.study import load_study
    from toystar.tools.study.schema import builtin_study

    try:
        study = load_study(None, overrides)
    except ToystarError as exc:
        event("refused")
        assert len(str(exc).splitlines()) == 1 and not UNPRINTABLE.search(str(exc)), repr(str(exc))
        return
    event("recorded")
    assert tomllib.loads(study.text) == apply_overrides(tomllib.loads(builtin_study().read_text()), overrides)


@settings(PROPERTY, max_examples=200)
@given(st.text(st.characters(codec="utf-8"), max_size=40))
def test_every_error_message_is_one_printable_line(message):
    """Property: whatever a ToystarError quotes (a file name with a newline, an ESC, an
    undecodable byte as a surrogate), its message is one line that UTF-8 can carry."""
    text = str(ConfigError(f"x: {message}: y"))
    assert len(text.splitlines()) == 1 and not UNPRINTABLE.search(text)
    text.encode("utf-8")


# -- 3. the API --------------------------------------------------------------------

def _api_scene(**initial):
    raw = tomllib.loads(SCENE)
    raw["initial"] = {"N": 60, **initial}
    return raw


@pytest.mark.parametrize("scene, outdir, expected", [
    (_api_scene(deform=np.diag([1e-300, 1.0, 1.0])), "out", "singular values are 1e-300"),
    (_api_scene(deform=[[1e-100, 0, 0], [0, 1e50, 0], [0, 0, 1e50]]), "out", "stretched too far"),
    (_api_scene(velocity_gradient=np.eye(3) * 1e300), "out", "velocity_gradient is too large"),
    (_api_scene(), "o\nut", "output folder 'o\\nut'"),
    (_api_scene(), "o\x1but", "control character"),
    (_api_scene(file="a\nb.dat"), "out", "[initial] file must be a file name without control characters"),
    ({**_api_scene(), "title": "t\x1b[2J"}, "out", "title must not contain control characters"),
    (_api_scene(), "s.dat", "s.dat is not a folder"),
    (_api_scene(), "done", "holds another run"),
])
def test_the_api_refuses_in_one_line_before_writing(project, scene, outdir, expected):
    before = snapshot(project)
    with pytest.raises(ToystarError) as caught:
        toystar.run(scene, outdir=outdir)
    message = str(caught.value)
    assert len(message.splitlines()) == 1 and expected in message, message
    assert caught.value.exit_code == 2 and snapshot(project) == before


# -- 4. the relax's Ctrl-C, a closed pipe --------------------------------------------

def test_an_interrupted_relax_says_there_is_nothing_to_resume(project, capsys, monkeypatch):
    """Issue 34 item 13: Ctrl-C in relax advised 'toystar run --resume
    /tmp/toystar-relax-XXX/run', a folder it had already removed."""
    from toystar.simulation.time_loop import TimeLoop

    step = TimeLoop._step

    def ctrl_c_at_the_first_step(self, state, *args):
        if state.step == 0:
            self.stop_signal = signal.SIGINT  # what the handler records on Ctrl-C
        return step(self, state, *args)

    monkeypatch.setattr(TimeLoop, "_step", ctrl_c_at_the_first_step)
    line = refused(project, capsys, ["relax", "s.toml", "-o", "r.dat", "--time", "1"], "relaxation stopped",
                   "SIGINT", "nothing was written and there is nothing to resume", code=130)
    assert "--resume" not in line and "toystar-relax-" not in line


def _closed_pipe_run(argv, cwd):
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first byte (`toystar scenes | (exec 0<&-)`)
    try:
        return subprocess.run([sys.executable, "-m", "toystar", *argv], stdout=write, stderr=subprocess.PIPE,
                              text=True, cwd=cwd, timeout=300)
    finally:
        os.close(write)


@pytest.mark.slow
@pytest.mark.parametrize("argv", [["scenes"], ["scenes", "--show", "toystar"], ["mkini", "-N", "10", "-o", "m.dat"],
                                  ["run", "s.toml", "-o", "piped"], ["init", "-o", "i.toml"]])
def test_a_reader_that_has_gone_is_quiet_with_exit_141(project, argv):
    """Issue 34 item 11: `toystar scenes | (exec 0<&-)` printed 'toystar: error: Broken
    pipe' and exited 1; now nothing, and 141 (128 + SIGPIPE), as other tools end."""
    done = _closed_pipe_run(argv, project)
    assert done.returncode == 141 and done.stderr == "", (done.returncode, done.stderr)


# -- 5. the fuzzed API's one-line rule (issue 34 item 16) ---------------------------

def test_the_fuzz_tests_one_line_rule_can_fail():
    """tests/test_fuzz.py's API check read `count("\\n") == 0 or isinstance(args[0], str)`,
    true of every message; it now checks the line itself, which a message that is not
    one line fails."""
    sys.path.insert(0, str(Path(__file__).parent))
    from test_fuzz import one_line

    assert one_line(ConfigError("a: b"))
    bare = ConfigError("x")
    bare.args = ("two\nlines",)
    assert not one_line(bare)


@pytest.mark.slow
def test_a_one_series_study_draws_its_figures_without_warnings(tmp_path):
    """Also noticed in issue 34: a study of one density series printed matplotlib's 'No
    artists with labels found to put in legend' and 'Tight layout not applied' (the
    error targets' labels drawn outside the axes) for the figures of the series it
    does not have."""
    (tmp_path / "st.toml").write_text('[study]\nrepeats = 1\n[relax]\nt_end = 0.1\n[[density]]\nname = "two"\n'
                                      'N = [100, 120]\nh = 0.3\n')
    done = subprocess.run([sys.executable, "-W", "always", "-m", "toystar", "study", "st.toml", "-o", "sout", "-j",
                           "1", "-q"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "Warning" not in done.stderr, done.stderr
    assert all((tmp_path / "sout" / f"{name}.png").stat().st_size > 0
               for name in ("pareto", "energy", "convergence", "breathing", "affine"))


def test_mkini_and_relax_replace_a_file_only_when_asked_and_mk_ini_py_as_the_course_does(project, capsys):
    """Issue 34 item 3's choice: `toystar mkini` and `toystar relax` refuse an existing -o
    (above) and replace it with --overwrite; the course's mk_ini.py replaces its file."""
    import mk_ini

    (project / "old.dat").write_text("# mine\n")
    assert main(["mkini", "-N", "10", "-o", "old.dat", "-q", "--overwrite"]) == 0
    assert len(np.loadtxt(project / "old.dat")) == 10
    (project / "old.dat").write_text("# mine\n")
    assert mk_ini.main(["-N", "12", "-o", "old.dat"]) == 0
    assert len(np.loadtxt(project / "old.dat")) == 12
    assert main(["relax", "s.toml", "-o", "old.dat", "--time", "0.05", "-q", "--overwrite"]) == 0
    relaxed = np.loadtxt(project / "old.dat")
    assert relaxed.shape == (60, 7) and not relaxed[:, 3:6].any()  # the scene's 60 particles, at rest
