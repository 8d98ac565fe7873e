"""What a newcomer meets (issue 26): a particle file that records what made it, and a
run that stops instead of running other particles than its scene says; scenes to
start from (``toystar init``, ``toystar scenes --show``, ``toystar mkini``, from a wheel
too); ``--set`` overrides that a resume keeps; ``--threads``; the notice before a
first compile; ``-v``."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest
from fault_launcher import command as fault_command
from scenes import ROOT_PARAMS, scene

import mk_ini
import toystar
from toystar.cli import build_parser, main
from toystar.errors import ConfigError
from toystar.io.particles import read_particles, read_record, write_particles
from toystar.simulation.runtime import COMPILE_NOTICE, announce_compiles
from toystar.simulation.scene import apply_overrides, builtin_scenes, load_scene, parse_scene

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
SHORT = {"time": {"t_end": 0.02}, "output": {"snapshot_interval": 0.0, "plot": False}}


def short_params(folder, n=None):
    """params.toml (the exercise, from `toystar init`) cut to 2 steps, N = n if given."""
    text = ROOT_PARAMS.read_text().replace("t_end = 20.0", "t_end = 0.02").replace("plot = true", "plot = false")
    if n is not None:
        text = text.replace("N = 1000 ", f"N = {n} ")
    (folder / "params.toml").write_text(text)


def cli(folder, *args, env=None):
    return subprocess.run([sys.executable, "-m", "toystar", *args], cwd=folder, capture_output=True, text=True,
                          timeout=600, env=env or ENV)


# -- 1. no silent traps ---------------------------------------------------------
def test_a_created_file_records_what_made_it_and_the_readers_skip_the_record(in_tmp):
    toystar.run(scene(initial={"file": "ini.dat", "N": 300, "seed": 3}, **SHORT), outdir="out")
    first = (in_tmp / "ini.dat").read_text().splitlines()[0]
    assert first == "# toystar particles: N=300 seed=3 R=0.75 M=2.0 distribution=ball stretch=1.0"
    assert read_record(in_tmp / "ini.dat") == {"N": 300, "seed": 3, "R": 0.75, "M": 2.0, "distribution": "ball",
                                               "stretch": 1.0}
    x, v, m = read_particles(in_tmp / "ini.dat")
    raw = np.loadtxt(in_tmp / "ini.dat")  # as the course's readers read it
    assert raw.shape == (300, 7) and np.array_equal(raw, np.hstack([x, v, m[:, None]]))
    # mk_ini.py (the course's script, now toystar mkini) writes the same file, record included
    assert mk_ini.main(["-N", "300", "--seed", "3", "-o", "mk.dat"]) == 0
    assert (in_tmp / "mk.dat").read_bytes() == (in_tmp / "ini.dat").read_bytes()
    # a lattice is deterministic: no seed; a profile says its shape
    assert mk_ini.main(["-N", "50", "--distribution", "lattice", "-o", "l.dat"]) == 0
    assert read_record(in_tmp / "l.dat") == {"N": 50, "R": 0.75, "M": 2.0, "distribution": "lattice",
                                             "stretch": 1.0, "profile": "toy-star", "n": 1.0}


def test_changing_N_beside_a_recorded_file_stops_with_both_values(in_tmp):
    """The trap of issue 26: params.toml with N = 500 beside the first run's
    random_distribution.dat (N = 1000) ran 1000 particles without a word."""
    short_params(in_tmp)
    assert cli(in_tmp, "run", "-q").returncode == 0
    made = (in_tmp / "random_distribution.dat").read_bytes()
    short_params(in_tmp, n=500)
    shutil.rmtree(in_tmp / "output")
    done = cli(in_tmp, "run")
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith("toystar: error: params.toml: [initial] N = 500, but random_distribution.dat "
                                  "was made with N = 1000;")
    assert "remove random_distribution.dat" in done.stderr and "--regenerate" in done.stderr
    assert not (in_tmp / "output").exists() and (in_tmp / "random_distribution.dat").read_bytes() == made
    # the same through the Python API, and regenerate=True runs the N the scene says
    with pytest.raises(ConfigError, match=r"\[initial\] N = 500, but random_distribution.dat was made with N = 1000"):
        toystar.run("params.toml")
    result = toystar.run("params.toml", regenerate=True)
    assert result.summary["N"] == 500 and read_record(in_tmp / "random_distribution.dat")["N"] == 500
    # the CLI's flag does the same
    short_params(in_tmp, n=400)
    done = cli(in_tmp, "run", "-q", "--overwrite", "--regenerate")
    assert done.returncode == 0, done.stderr
    assert json.loads((in_tmp / "output" / "summary.json").read_text())["N"] == 400


def test_other_recorded_values_stop_too_and_defaults_are_only_warned_about(in_tmp, caplog):
    base = {"file": "ini.dat", "N": 200, "seed": 1}
    toystar.run(scene(initial=base, **SHORT), outdir="a")
    for changes, said in (({"seed": 2}, "[initial] seed = 2, but ini.dat was made with seed = 1"),
                          ({"distribution": "profile"}, "[initial] distribution = profile, but ini.dat was made "
                                                        "with distribution = ball"),
                          ({"stretch": 1.1}, "[initial] stretch = 1.1, but ini.dat was made with stretch = 1.0")):
        with pytest.raises(ConfigError, match=said.replace("[", r"\[").replace("]", r"\]")):
            toystar.run(scene(initial={**base, **changes}, **SHORT), outdir="b")
    with pytest.raises(ConfigError, match=r"\[star\] R = 0.8, but ini.dat was made with R = 0.75"):
        toystar.run(scene(initial=base, star={"R": 0.8}, **SHORT), outdir="b")
    # a scene that leaves [star] M to its default: the file decides, with a warning
    raw = scene(initial=base, **SHORT)
    write_particles("ini.dat", *read_particles("ini.dat"), record={**read_record("ini.dat"), "M": 3.0})
    del raw["star"]["M"]
    assert toystar.run(raw, outdir="c").summary["N"] == 200
    assert "ini.dat was made with M = 3.0 (the scene's [star] M = 2.0 is the default)" in caplog.text


def test_a_file_without_record_is_checked_by_its_row_count(in_tmp):
    x, v, m = np.random.default_rng(1).uniform(-0.4, 0.4, (100, 3)), np.zeros((100, 3)), np.full(100, 0.02)
    write_particles("course.dat", x, v, m)  # as the course's mk_ini.py writes it: no record
    assert read_record("course.dat") is None
    with pytest.raises(ConfigError, match=r"\[initial\] N = 1000, but course.dat has 100 particles \(rows\)"):
        toystar.run(scene(initial={"file": "course.dat", "N": 1000}, **SHORT), outdir="a")
    # without an N the file is the scene's particles, as before
    assert toystar.run(scene(initial={"file": "course.dat", "N": None, "seed": None}, **SHORT),
                       outdir="b").summary["N"] == 100
    assert toystar.run(scene(initial={"file": "course.dat", "N": 100}, **SHORT), outdir="c").summary["N"] == 100


def test_regenerate_needs_a_file(in_tmp):
    with pytest.raises(ConfigError, match="--regenerate recreates the \\[initial\\] file, and this scene names none"):
        toystar.run(scene(**SHORT), outdir="a", regenerate=True)


# -- 2. scenes to start from ------------------------------------------------------
def test_init_writes_the_exercise_and_never_overwrites(in_tmp):
    assert main(["init", "-q"]) == 0
    assert (in_tmp / "params.toml").read_text() == ROOT_PARAMS.read_text()
    (in_tmp / "params.toml").write_text("# mine\n")
    done = cli(in_tmp, "init")
    assert done.returncode == 2 and done.stderr == ("toystar: error: params.toml: already exists; give another "
                                                    "name with -o, or remove it first\n")
    assert (in_tmp / "params.toml").read_text() == "# mine\n"
    assert main(["init", "breathing", "-q"]) == 0 and main(["init", "harmonic", "-o", "h.toml", "-q"]) == 0
    assert (in_tmp / "breathing.toml").read_text() == builtin_scenes()["breathing"].read_text()
    assert load_scene("h.toml").description == load_scene("harmonic").description
    assert main(["init", "harmonik"]) == 2


def test_scenes_show_prints_a_scene_and_a_missing_scene_says_how_to_get_one(in_tmp, capsys):
    assert main(["scenes", "--show", "breathing"]) == 0
    assert capsys.readouterr().out == builtin_scenes()["breathing"].read_text()
    assert main(["scenes", "--show", "nope"]) == 2
    assert "nope: no built-in scene of that name" in capsys.readouterr().err
    assert main(["run"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("toystar: error: params.toml: scene file not found; 'toystar init' writes") and \
        "'toystar scenes' lists them" in err


def test_toystar_mkini_is_mk_ini(in_tmp):
    assert mk_ini.main(["-N", "80", "--distribution", "profile", "--stretch", "1.15", "-o", "a.dat"]) == 0
    done = cli(in_tmp, "mkini", "-N", "80", "--distribution", "profile", "--stretch", "1.15", "-o", "b.dat")
    assert done.returncode == 0 and "wrote 80 particles to b.dat" in done.stdout
    assert (in_tmp / "a.dat").read_bytes() == (in_tmp / "b.dat").read_bytes()
    done = cli(in_tmp, "mkini", "-N", "0")
    assert done.returncode == 2 and done.stderr == "toystar: error: -N must be > 0, got 0\n"


@pytest.mark.slow
def test_init_from_a_wheel_in_an_empty_folder(tmp_path):
    """A wheel install holds the scenes: `toystar init` then `toystar scenes --show` in an
    empty folder, with nothing of the repository on the path."""
    source = tmp_path / "src"
    anywhere = shutil.ignore_patterns(".git", "__pycache__", "build", "*.egg-info", ".pytest_cache")

    def ignore(folder, names):  # run folders and the tests only at the top: toystar/io/output_names.py stays
        top = {name for name in names if name.startswith("output") or name in ("tests", "docs", ".venv")}
        return anywhere(folder, names) | (top if Path(folder) == ROOT else set())

    shutil.copytree(ROOT, source, ignore=ignore)
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "w"),
                            str(source)], capture_output=True, text=True, timeout=600)
    if built.returncode != 0:
        pytest.skip(f"cannot build a wheel here: {built.stderr.strip().splitlines()[-1:]}")
    wheel = next((tmp_path / "w").glob("toystar-*.whl"))
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(tmp_path / "site"),
                    str(wheel)], check=True, capture_output=True, timeout=600)
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site")}
    done = cli(empty, "init", env=env)
    assert done.returncode == 0, done.stderr
    assert (empty / "params.toml").read_text() == ROOT_PARAMS.read_text()
    shown = subprocess.run([sys.executable, "-c", "import toystar; print(toystar.__file__)"], cwd=empty, env=env,
                           capture_output=True, text=True, check=True).stdout
    assert shown.startswith(str(tmp_path / "site"))
    assert cli(empty, "scenes", "--show", "harmonic", env=env).stdout == builtin_scenes()["harmonic"].read_text()
    done = cli(empty, "mkini", "-N", "20", "-o", "ic.dat", env=env)
    assert done.returncode == 0 and read_record(empty / "ic.dat")["N"] == 20


# -- 3. overrides -------------------------------------------------------------------
def test_set_values_are_toml_or_bare_strings_and_tables_are_made():
    raw = apply_overrides({"initial": {"N": 1000}}, ["initial.N=4000", "effects.pressure.h=adaptive",
                                                     "time.dt=\"auto\"", "output.plot=false",
                                                     "effects.viscosity.alpha=1"])
    assert raw == {"initial": {"N": 4000}, "effects": {"pressure": {"h": "adaptive"}, "viscosity": {"alpha": 1}},
                   "time": {"dt": "auto"}, "output": {"plot": False}}
    with pytest.raises(ConfigError, match="--set initial: expected KEY=VALUE"):
        apply_overrides({}, ["initial"])
    with pytest.raises(ConfigError, match="--set initial.N.x=1: initial.N is a value, not a table"):
        apply_overrides({"initial": {"N": 1}}, ["initial.N.x=1"])
    bodies = apply_overrides({"initial": {"bodies": [{"N": 1}, {"N": 2}]}}, ["initial.bodies.1.N=5"])
    assert bodies["initial"]["bodies"] == [{"N": 1}, {"N": 5}]


def test_set_errors_are_the_files_errors(in_tmp):
    short_params(in_tmp)
    text = (in_tmp / "params.toml").read_text()
    for key, value, line, bad in (("initial.NN", "5", "[initial]\n", "[initial]\nNN = 5\n"),
                                  ("time.dt", "-1", "\ndt = 0.01 ", "\ndt = -1 "),
                                  ("effects.pressure.h", "big", "\nh = 0.2 ", '\nh = "big" ')):
        (in_tmp / "bad.toml").write_text(text.replace(line, bad, 1))
        from_file = cli(in_tmp, "run", "bad.toml")
        from_set = cli(in_tmp, "run", "--set", f"{key}={value}")
        assert from_set.returncode == from_file.returncode == 2
        assert from_set.stderr.count("\n") == 1 and from_set.stderr.replace("params.toml", "bad.toml") == \
            from_file.stderr, (from_set.stderr, from_file.stderr)
        assert not (in_tmp / "output").exists()


def test_set_is_kept_in_the_scene_copy_and_a_resume_continues_that_run(in_tmp):
    short_params(in_tmp)
    sets = ["--set", "initial.N=300", "--set", "time.t_end=0.2", "--set", "output.snapshot_interval=0.05",
            "--set", "effects.damping.nu=0.3", "--regenerate"]
    killed = subprocess.run(fault_command("KILL@snapshot_0002.hdf5", "run", "-q", *sets, "-o", "cut"), cwd=in_tmp,
                            capture_output=True, text=True, timeout=600, env=ENV)
    assert killed.returncode == -9
    copy = load_scene(in_tmp / "cut" / "scene.toml")
    assert copy.initial["N"] == 300 and copy.effects["damping"]["nu"] == 0.3 and copy.time["t_end"] == 0.2
    assert (in_tmp / "cut" / "scene.toml").read_text().startswith("# params.toml with --set initial.N=300 ")
    done = cli(in_tmp, "run", "-q", "--resume", "cut")
    assert done.returncode == 0, done.stderr
    whole = cli(in_tmp, "run", "-q", *sets[:-1], "-o", "whole")
    assert whole.returncode == 0, whole.stderr
    a, b = (np.loadtxt(in_tmp / d / "final.dat") for d in ("cut", "whole"))
    assert a.shape == (300, 9) and np.array_equal(a, b)
    # the scene copy alone reproduces it (the bundle's "reproduce" line runs scene.toml)
    again = cli(in_tmp, "run", "-q", "cut/scene.toml", "-o", "again")
    assert again.returncode == 0 and np.array_equal(np.loadtxt(in_tmp / "again" / "final.dat"), a)
    assert "takes no --set" in cli(in_tmp, "run", "--resume", "cut", "--set", "time.t_end=1").stderr


def test_study_set_changes_the_study_file_values(in_tmp):
    from toystar.tools.study import load_study
    study = load_study(None, ["study.seed=7", "relax.nu=1.0"])
    assert study.study["seed"] == 7 and study.text.startswith("#") and "nu = 1.0" in study.text
    with pytest.raises(ConfigError, match="unknown section or key 'relx'"):
        load_study(None, ["relx.nu=1"])


# -- 4. feedback ----------------------------------------------------------------------
def test_threads_are_validated_used_and_recorded(in_tmp):
    before = numba.get_num_threads()
    result = toystar.run(scene(**SHORT), outdir="a", threads=1)
    assert result.summary["threads"] == 1 and numba.get_num_threads() == before
    with pytest.raises(ConfigError, match=r"^threads must be in 1\.\.\d+"):
        toystar.run(scene(**SHORT), outdir="b", threads=numba.config.NUMBA_NUM_THREADS + 1)
    short_params(in_tmp)
    for bad in ("0", "two", str(numba.config.NUMBA_NUM_THREADS + 1)):
        done = cli(in_tmp, "run", "--threads", bad)
        assert done.returncode == 2 and "argument --threads: must be" in done.stderr
    done = cli(in_tmp, "run", "-q", "--threads", "1")
    assert done.returncode == 0 and json.loads((in_tmp / "output" / "summary.json").read_text())["threads"] == 1


def test_the_compile_notice_comes_once_and_only_on_a_compile():
    said = []
    with announce_compiles(said.append):
        fresh = numba.njit(lambda a: a + 1.5)  # not cached: numba compiles it at its first call
        assert fresh(1.0) == 2.5 and fresh(2.0) == 3.5
        numba.njit(lambda a: a * 2.0)(1.0)
    assert said == [COMPILE_NOTICE]
    with announce_compiles(said.append):
        fresh(3.0)  # compiled already
    assert said == [COMPILE_NOTICE]


@pytest.mark.slow
def test_the_compile_notice_on_an_empty_cache_only(tmp_path):
    short_params(tmp_path, n=200)
    env = {**ENV, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    first = cli(tmp_path, "run", env=env)
    assert first.returncode == 0 and f"toystar: {COMPILE_NOTICE}\n" in first.stderr
    second = cli(tmp_path, "run", "--overwrite", env=env)
    assert second.returncode == 0 and COMPILE_NOTICE not in second.stderr


def test_verbose_says_each_phase_and_bench_takes_o(in_tmp):
    short_params(in_tmp)
    done = cli(in_tmp, "run", "-v")
    assert done.returncode == 0
    for phase in ("read the scene params.toml", "initial state: 1000 particles (random_distribution.dat)",
                  "the first force", "the time loop: t = 0 to 0.02", "final outputs in output"):
        assert f"toystar: {phase}" in done.stderr, done.stderr
    assert build_parser().parse_args(["bench", "-o", "b.json"]).out == "b.json"
    assert build_parser().parse_args(["bench", "--out", "b.json"]).out == "b.json"


def test_parse_scene_still_refuses_what_set_cannot_fix():
    with pytest.raises(ConfigError, match=r"\[initial\] N must be > 0"):
        parse_scene(apply_overrides(scene(), ["initial.N=0"]), "s.toml")
