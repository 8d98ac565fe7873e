"""Fuzz (issue 16): scene files mutated at random (keys, values of every type, control
characters, huge and tiny numbers, bytes that are not UTF-8) and particle files of
random tables and bytes, through the command line in this process. Whatever the input:
exit code 0, 2 or 3, at most one error line and no traceback, on exit 2 nothing written
to the output folder, and never a half-written file. A valid run that would take
long is cut after 3 s (counted as run). Deterministic (derandomize)."""

import contextlib
import io
import json
import math
import os
import signal
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from toystar.cli import main
from toystar.io.snapshots import load_snapshot

BASE = {"title": "fuzz", "initial": {"N": 40, "seed": 1},
        "time": {"t_end": 0.05, "dt": 0.01},
        "output": {"snapshot_interval": 0.025, "plot": False},
        "effects": {"pressure": {"h": 0.3}, "linear_gravity": {}, "damping": {"nu": 0.1}}}
KEYS = [("title",), ("description",), ("star", "R"), ("star", "n"), ("star", "K"), ("star", "M"),
        ("initial", "N"), ("initial", "seed"), ("initial", "file"), ("time", "t_end"), ("time", "dt"),
        ("time", "courant"), ("time", "integrator"), ("output", "snapshot_interval"),
        ("output", "diagnostics_every"), ("output", "plot"), ("effects", "pressure", "h"),
        ("effects", "pressure", "kernel"), ("effects", "pressure", "skin"), ("effects", "linear_gravity", "lambda"),
        ("effects", "damping", "nu"), ("effects", "self_gravity", "G"), ("effects", "pressure"), ("time",),
        ("initial", "bodies")]
NUMBERS = st.one_of(st.floats(), st.sampled_from([1e-300, 1e300, -1e300, 5e-324, 0.0, -0.0, 1e-20, 1e20, 2.0 ** 1023,
                                                  math.nan, math.inf, -math.inf, 0.5, 3.0]))
INTEGERS = st.one_of(st.integers(-5, 300), st.sampled_from([10 ** 9, 10 ** 14, 2 ** 63 - 1, -(2 ** 63), 10 ** 30]))
STRINGS = st.one_of(st.text(max_size=12), st.sampled_from(["auto", "leapfrog", "euler", "yoshida4", "cubic_spline",
                                                            "wendland_c2", "a\u0000b", "\u001b[31m", "p.dat", ""]))
VALUES = st.recursive(st.one_of(NUMBERS, INTEGERS, STRINGS, st.booleans()),
                      lambda inner: st.one_of(st.lists(inner, max_size=3),
                                              st.dictionaries(st.sampled_from(["N", "R", "M", "x", "seed"]), inner,
                                                              max_size=3)),
                      max_leaves=4)
MUTATION = st.one_of(st.tuples(st.sampled_from(KEYS), VALUES),
                     st.tuples(st.tuples(st.sampled_from(["star", "time", "output", "initial"]),
                                         st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8)), VALUES))
FUZZ = settings(max_examples=80, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: control characters as \\uXXXX escapes
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"


def toml_text(scene):
    lines = [f"{k} = {toml_value(v)}" for k, v in scene.items() if not isinstance(v, dict)]

    def table(name, values):
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {toml_value(v)}" for k, v in values.items() if not isinstance(v, dict))
        for k, v in values.items():
            if isinstance(v, dict):
                table(f"{name}.{k}", v)
    for k, v in scene.items():
        if isinstance(v, dict):
            table(k, v)
    return "\n".join(lines) + "\n"


def mutate(mutations):
    scene = json.loads(json.dumps(BASE))
    for path, value in mutations:
        target = scene
        for key in path[:-1]:
            if not isinstance(target.get(key), dict):
                target[key] = {}
            target = target[key]
        target[path[-1]] = value
    return scene


class _Overtime(BaseException):
    """A valid scene that runs long (t_end = 1e6 ...): it ran, which is all the fuzz asks."""


def _overtime(signum, frame):
    raise _Overtime


def run_cli(folder, scene_bytes, particles=None):
    """Run the scene (bytes) in `folder`; check the promises; returns the exit code."""
    folder = Path(folder)
    (folder / "s.toml").write_bytes(scene_bytes)
    if particles is not None:
        (folder / "p.dat").write_bytes(particles)
    out = folder / "out"
    err = io.StringIO()
    previous = signal.signal(signal.SIGALRM, _overtime)
    signal.setitimer(signal.ITIMER_REAL, 3.0)
    here = os.getcwd()
    os.chdir(folder)  # a particle file the scene names relatively is created here, not in the project
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(["run", str(folder / "s.toml"), "-q", "-o", str(out)])
    except _Overtime:
        code = None
    finally:
        os.chdir(here)
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    text = err.getvalue()
    assert "Traceback" not in text, text
    if code is None:
        return None
    assert code in (0, 2, 3), (code, text)
    if code != 0:
        lines = text.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("toystar: error: "), text
    if code == 2:
        assert not out.exists(), sorted(p.name for p in out.iterdir())
    if out.exists():
        assert not list(out.glob(".*tmp*"))  # nothing half-written
        for path in out.glob("*.hdf5"):
            load_snapshot(path)
    return code


NUMERIC_KEYS = [k for k in KEYS if k[-1] in ("R", "n", "K", "M", "N", "seed", "t_end", "dt", "courant",
                                              "snapshot_interval", "diagnostics_every", "h", "skin", "lambda",
                                              "nu", "G")]
# every magnitude a float can have, either sign: where the physics overflows
MAGNITUDES = st.tuples(st.sampled_from([1.0, -1.0, 2.5, 0.3]), st.integers(-320, 308)).map(
    lambda p: p[0] * 10.0 ** p[1])


@pytest.mark.slow  # 12 s alone, up to 75 s on a loaded machine: some examples run until the alarm
@FUZZ
@given(st.lists(st.tuples(st.sampled_from(NUMERIC_KEYS), st.one_of(MAGNITUDES, NUMBERS, INTEGERS)),
                min_size=1, max_size=3))
def test_fuzzed_scene_values(mutations):
    """Numbers of every size in the scene's numeric keys: each a one-line refusal naming
    the key, a run, or a run the watchdog stops."""
    with tempfile.TemporaryDirectory() as folder:
        run_cli(folder, toml_text(mutate(mutations)).encode())


@settings(FUZZ, max_examples=40)
@given(st.lists(MUTATION, min_size=1, max_size=3),
       st.one_of(st.none(), st.tuples(st.integers(0, 400), st.binary(min_size=1, max_size=4))))
def test_fuzzed_scene_files(mutations, splice):
    """Any key, any type, and raw bytes spliced in (broken TOML, bytes that are not UTF-8)."""
    text = toml_text(mutate(mutations)).encode()
    if splice is not None:
        at, data = splice
        at = min(at, len(text))
        text = text[:at] + data + text[at:]
    with tempfile.TemporaryDirectory() as folder:
        run_cli(folder, text)


FIELD = st.one_of(st.floats(width=64), st.sampled_from([0.0, -1.0, 1e300, 1e-300]), st.integers(-3, 3),
                  st.text("0123456789.eE+-naif,x", min_size=1, max_size=6))
TABLES = st.lists(st.lists(FIELD, min_size=5, max_size=10), min_size=1, max_size=25).map(
    lambda rows: "".join(" ".join(str(v) for v in row) + "\n" for row in rows).encode())
GOOD_ROWS = st.lists(st.tuples(*[st.floats(-1, 1)] * 6, st.floats(0.001, 1)), min_size=1, max_size=40).map(
    lambda rows: "".join(" ".join(repr(v) for v in row) + "\n" for row in rows).encode())
PARTICLES = st.one_of(TABLES, GOOD_ROWS, st.binary(max_size=2000),
                      st.text("0123456789.eE+- \t\n#", max_size=400).map(str.encode))


@FUZZ
@given(PARTICLES)
def test_fuzzed_particle_files(content):
    scene = mutate([(("initial", "file"), "p.dat")])
    del scene["initial"]["N"]
    with tempfile.TemporaryDirectory() as folder:
        scene["initial"]["file"] = str(Path(folder) / "p.dat")
        run_cli(folder, toml_text(scene).encode(), content)


# -- the Python API (issue 28, items 19 and 20): what a notebook passes ----------------

NUMPY_VALUES = st.one_of(
    st.integers(-5, 300).map(np.int64), st.integers(0, 300).map(np.int32), st.floats(width=32).map(np.float32),
    st.floats().map(np.float64), st.booleans().map(np.bool_), st.sampled_from(["auto", "leapfrog", "x"]).map(np.str_),
    st.lists(st.floats(-2, 2), min_size=0, max_size=4).map(np.array),
    st.sampled_from([np.zeros((2, 3)), np.array([1, 2, 3], dtype=np.int16), np.array(0.3)]))
ODD_STRINGS = st.sampled_from(["a\nb", "a\tb", "\u0000", "\udcff", "q\"uote", "back\\slash", "\u00e9t\u00e9", ""])
API_VALUES = st.one_of(st.none(), NUMPY_VALUES, ODD_STRINGS, VALUES,
                       st.lists(st.one_of(st.none(), NUMPY_VALUES), max_size=3))
ODD_KEYS = st.sampled_from(["R R", "initial.N", "", "N ", "\u00fc", "a\nb", "[x]", "\"", 5, None])
API_MUTATION = st.one_of(
    st.tuples(st.sampled_from(KEYS), API_VALUES),
    st.tuples(st.tuples(st.sampled_from(["star", "time", "output", "initial"]), ODD_KEYS), API_VALUES),
    st.tuples(st.tuples(ODD_KEYS), API_VALUES))


def one_line(exc):
    """The one-line rule: the message the API raises is the line the command line prints,
    one line (no newline, nor any other character str.splitlines breaks at)."""
    return len(str(exc).splitlines()) == 1


def run_api(mutations):
    """toystar.run on the mutated dict: a result or a ToystarError, whatever the input; a
    refusal of the input (exit 2) writes nothing."""
    import toystar
    from toystar.errors import ToystarError

    scene = mutate(mutations)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "out"
        previous = signal.signal(signal.SIGALRM, _overtime)
        signal.setitimer(signal.ITIMER_REAL, 3.0)
        here = os.getcwd()
        os.chdir(folder)
        try:
            result = toystar.run(scene, outdir=out)
            assert result.state.n >= 1
        except _Overtime:
            return
        except ToystarError as exc:
            assert one_line(exc), repr(str(exc))
            if exc.exit_code == 2:
                assert not out.exists(), sorted(p.name for p in out.iterdir())
        finally:
            os.chdir(here)
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)


@settings(FUZZ, max_examples=60)
@given(st.lists(API_MUTATION, min_size=1, max_size=3))
def test_fuzzed_api_dicts(mutations):
    """numpy scalars and arrays, None, odd strings and keys in toystar.run's dict: a run
    or a ToystarError (never TypeError, TOMLDecodeError ...)."""
    run_api(mutations)
