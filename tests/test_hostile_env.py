"""Hostile environments (issue 34, items 7 and 8): every environment variable that
changes what toystar does is checked as an option is, one line naming it, exit code 2,
nothing written, on every command and the API; a /proc/stat that does not hold numbers
is an unknown load, not a traceback."""

import importlib.util
import os
import subprocess
import sys

import numba
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import toystar
from toystar import caches, environment
from toystar.cli import main
from toystar.errors import ConfigError
from toystar.simulation import runtime
from toystar.simulation.runtime import ThreadsByLoad

# every command, with arguments it parses (the check comes before any of them is read)
VERBS = {
    "run": ["run", "params.toml"], "resume": ["run", "--resume", "out"],
    "relax": ["relax", "quadrupole", "-o", "r.dat"],
    "mkini": ["mkini", "-N", "10", "-o", "m.dat"], "init": ["init", "-o", "i.toml"], "plot": ["plot", "out"],
    "animate": ["animate", "out"], "bundle": ["bundle", "out"], "study": ["study", "--quick", "-o", "st"],
    "scenes": ["scenes"], "bench": ["bench", "--quick"],
}


def world_writable(tmp_path):
    folder = tmp_path / "shared"
    folder.mkdir()
    folder.chmod(0o777)
    return folder


# (variable, value); a value of None: a folder anyone may write to
BAD = [("NUMBA_NUM_THREADS", "0"), ("NUMBA_NUM_THREADS", "-1"), ("NUMBA_NUM_THREADS", "abc"),
       ("NUMBA_NUM_THREADS", ""), ("NUMBA_NUM_THREADS", "1.5"), ("NUMBA_THREADING_LAYER", "bogus"),
       ("OMP_WAIT_POLICY", "sometimes"), ("GOMP_SPINCOUNT", "lots"), ("GOMP_SPINCOUNT", "-5"),
       ("TOYSTAR_CACHE_DIR", None), ("NUMBA_CACHE_DIR", None)]
if importlib.util.find_spec("tbb") is None:  # numba's tbb layer without TBB: numba's traceback at the first loop
    BAD.append(("NUMBA_THREADING_LAYER", "tbb"))


def set_bad(monkeypatch, tmp_path, name, value):
    if value is None:
        value = str(world_writable(tmp_path))
    if name == "NUMBA_CACHE_DIR":  # (read once, at import: toystar/caches.py)
        monkeypatch.setattr(caches, "GIVEN_NUMBA_CACHE_DIR", value)
    else:
        monkeypatch.setenv(name, value)
    return value


def one_line_naming(err, name):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"toystar: error: environment variable {name}="), err
    assert "Traceback" not in err


@pytest.mark.parametrize("name, value", BAD, ids=[f"{n}={v}" for n, v in BAD])
def test_a_bad_variable_is_refused_by_run_in_one_line_before_anything_is_written(in_tmp, monkeypatch, capsys,
                                                                                  name, value):
    set_bad(monkeypatch, in_tmp, name, value)
    before = sorted(p.name for p in in_tmp.iterdir())
    assert main(VERBS["run"]) == 2
    one_line_naming(capsys.readouterr().err, name)
    assert sorted(p.name for p in in_tmp.iterdir()) == before  # no particle file, no output folder


BAD_PER_VERB = [("NUMBA_NUM_THREADS", "0"), ("NUMBA_THREADING_LAYER", "bogus"), ("TOYSTAR_CACHE_DIR", None),
                ("NUMBA_CACHE_DIR", None)]


@pytest.mark.parametrize("verb", [v for v in VERBS if v != "run"])
@pytest.mark.parametrize("name, value", BAD_PER_VERB, ids=[n for n, _ in BAD_PER_VERB])
def test_every_command_refuses_a_bad_variable_in_one_line(in_tmp, monkeypatch, capsys, verb, name, value):
    set_bad(monkeypatch, in_tmp, name, value)
    before = sorted(p.name for p in in_tmp.iterdir())
    assert main(VERBS[verb]) == 2
    one_line_naming(capsys.readouterr().err, name)
    assert sorted(p.name for p in in_tmp.iterdir()) == before


@pytest.mark.parametrize("name, value", BAD, ids=[f"{n}={v}" for n, v in BAD])
def test_the_api_raises_the_one_line_config_error(in_tmp, monkeypatch, name, value):
    set_bad(monkeypatch, in_tmp, name, value)
    with pytest.raises(ConfigError) as exc:
        toystar.run("harmonic", outdir="out")
    assert str(exc.value).startswith(f"environment variable {name}=") and "\n" not in str(exc.value)
    assert not (in_tmp / "out").exists()


GOOD = [("NUMBA_NUM_THREADS", "1"), ("NUMBA_NUM_THREADS", " 2 "), ("NUMBA_THREADING_LAYER", "omp"),
        ("NUMBA_THREADING_LAYER", "Workqueue"), ("OMP_WAIT_POLICY", "passive"), ("GOMP_SPINCOUNT", "20000"),
        ("GOMP_SPINCOUNT", "10k"), ("GOMP_SPINCOUNT", "infinite"), ("TOYSTAR_CACHE_DIR", ""),
        ("OMP_WAIT_POLICY", "")]


@pytest.mark.parametrize("name, value", GOOD, ids=[f"{n}={v}" for n, v in GOOD])
def test_usable_values_pass(monkeypatch, name, value):
    monkeypatch.setenv(name, value)
    environment.check()


def test_a_private_cache_folder_of_ones_own_passes(tmp_path, monkeypatch):
    mine = tmp_path / "mine"
    mine.mkdir(mode=0o700)
    monkeypatch.setenv("TOYSTAR_CACHE_DIR", str(mine))
    monkeypatch.setattr(caches, "GIVEN_NUMBA_CACHE_DIR", str(tmp_path / "not-yet-made"))
    environment.check()


@pytest.mark.slow
@pytest.mark.parametrize("threads", ["0", "-1"])
@pytest.mark.parametrize("how", ["command line", "API"])
def test_numba_never_starts_on_a_bad_thread_count(tmp_path, threads, how):
    """In a fresh process (numba reads NUMBA_NUM_THREADS once, and its import was a
    ValueError traceback for 0): the one line, not numba's traceback."""
    env = {**os.environ, "NUMBA_NUM_THREADS": threads}
    argv = ([sys.executable, "-m", "toystar", "run", "harmonic", "-o", "out"] if how == "command line" else
            [sys.executable, "-c", "import toystar\ntry:\n    toystar.run('harmonic', outdir='out')\n"
             "except toystar.errors.ConfigError as e:\n    print('refused:', e)\n"])
    done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    if how == "command line":
        assert done.returncode == 2
        one_line_naming(done.stderr, "NUMBA_NUM_THREADS")
    else:
        assert done.returncode == 0 and done.stderr == "", done.stderr
        assert done.stdout.startswith(f"refused: environment variable NUMBA_NUM_THREADS='{threads}'")
    assert not (tmp_path / "out").exists()


# -- /proc/stat ---------------------------------------------------------------------------

GARBAGE = [b"cpu a b c d e f g\n", b"cpu 1 2 3\n", b"", b"\x00\xff\xfe\n", b"cpu 1 2 3 4 five 6\n",
           b"intr 1 2 3 4 5 6\n", b"cpu 1 2 3 -40 -2 6\n", b"cpu 1 2 3 4e5 6 7\n", b"cpu 1 2 3 4 5"]


@pytest.mark.parametrize("content", GARBAGE)
def test_a_proc_stat_without_numbers_is_an_unknown_load(tmp_path, monkeypatch, content):
    stat = tmp_path / "stat"
    stat.write_bytes(content)
    monkeypatch.setattr(runtime, "PROC_STAT", str(stat))
    if content == b"cpu 1 2 3 4 5":  # (the one line that is whole numbers: 4 + 5 idle ticks)
        assert runtime._load_sample()[1] == 9 / runtime._TICKS
        return
    assert runtime._load_sample() is None
    if numba.config.NUMBA_NUM_THREADS >= 2:
        chooser = ThreadsByLoad()
        assert chooser.sample is None
        chooser.tick()
        chooser.restore()
        assert numba.get_num_threads() == chooser.threads


def test_a_proc_stat_that_turns_to_garbage_mid_run_leaves_the_pools_count(tmp_path, monkeypatch):
    """The load known at the start, then not: the count goes back to the pool's (as
    where it was never known) instead of a ValueError in the time loop."""
    stat = tmp_path / "stat"
    stat.write_bytes(b"cpu 10 0 10 100 0 0 0\n")
    monkeypatch.setattr(runtime, "PROC_STAT", str(stat))
    monkeypatch.setattr(ThreadsByLoad, "CHECK_SECONDS", 0.0)
    monkeypatch.setattr(ThreadsByLoad, "FIRST_CHECK_SECONDS", 0.0)
    chooser = ThreadsByLoad()
    if chooser.threads < 2:
        pytest.skip("one thread: the load is never read")
    assert chooser.sample is not None
    chooser.now = 1  # as if the load had sent it down to one thread
    numba.set_num_threads(1)
    stat.write_bytes(b"cpu x y z\n")
    chooser.tick()
    assert chooser.sample is None and chooser.now == chooser.threads == numba.get_num_threads()
    chooser.tick()  # and stays quiet
    chooser.restore()


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=80))
def test_any_bytes_in_proc_stat_give_a_load_or_none(tmp_path_factory, content):
    stat = tmp_path_factory.mktemp("stat") / "stat"
    stat.write_bytes(content)
    before = runtime.PROC_STAT
    runtime.PROC_STAT = str(stat)
    try:
        sample = runtime._load_sample()
    finally:
        runtime.PROC_STAT = before
    assert sample is None or (len(sample) == 3 and sample[1] >= 0)
