"""The Python API: toystar.run and toystar.load, and the README's worked example run as
written."""

import re
import shutil

import numpy as np
import pytest
from scenes import ROOT_PARAMS, scene

import toystar
from toystar.errors import ConfigError
from toystar.simulation.scene import dump_toml, load_scene

README = ROOT_PARAMS.parent / "README.md"


@pytest.mark.slow
def test_readme_example_runs_as_written(in_tmp, capsys):
    """The example of the README's "Python API" section, in a folder holding
    params.toml: it runs the production scene, loads the final snapshot and writes the
    figure; the run printed nothing but the example's own line."""
    section = README.read_text().split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    shutil.copy(ROOT_PARAMS, in_tmp / "params.toml")
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert (in_tmp / "rho.png").stat().st_size > 10_000
    printed = capsys.readouterr()
    assert printed.out.startswith("rms density error: ") and printed.out.count("\n") == 1
    assert printed.err == ""
    result, snap = namespace["result"], namespace["snap"]
    assert result.summary["steps"] == 2000 and result.summary["density_rms_error"] < 0.06
    assert len(result.paths["snapshots"]) == 21 and result.paths["final"].is_file()
    # the loaded snapshot is the final state, centred on its centre of mass
    m = snap["Masses"]
    assert np.allclose(snap["Coordinates"] + np.array(snap.centre), result.state.x, rtol=0, atol=1e-15)
    assert np.all(np.abs((m[:, None] * snap["Coordinates"]).sum(axis=0)) < 1e-15)
    assert np.allclose(snap.r, np.linalg.norm(result.state.x - np.array(snap.centre), axis=1))


def test_run_takes_a_dict_a_scene_object_and_a_built_in_name(in_tmp):
    """One physics, three ways to name it: the same final state."""
    raw = scene(initial={"N": 200}, time={"t_end": 0.3}, output={"snapshot_interval": 0.0})
    by_dict = toystar.run(raw, outdir="a")
    (in_tmp / "s.toml").write_text(dump_toml(raw))
    by_scene = toystar.run(load_scene(in_tmp / "s.toml"), outdir="b")
    assert np.array_equal(by_dict.state.x, by_scene.state.x)
    harmonic = toystar.run("harmonic", outdir="c")
    assert harmonic.summary["effects"] == ["linear_gravity"] and "final" in harmonic.paths


def test_load_of_a_collision_centres_the_merged_star(in_tmp):
    """Two stars of unequal speed merge off the origin; load() centres the result."""
    raw = {"initial": {"bodies": [{"N": 150, "R": 0.5, "M": 1.0, "seed": 1, "offset": [-0.8, 0, 0],
                                    "velocity": [0.5, 0, 0]},
                                   {"N": 150, "R": 0.5, "M": 1.0, "seed": 2, "offset": [0.8, 0, 0]}]},
           "time": {"t_end": 0.5}, "output": {"snapshot_interval": 0.0, "plot": False},
           "effects": {"pressure": {"h": 0.3}}}
    result = toystar.run(raw, outdir="out")
    raw_snap = toystar.load(result.paths["final"], centred=False)
    snap = toystar.load(result.paths["final"])
    assert np.abs(np.mean(raw_snap["Coordinates"][:, 0])) > 0.05  # the pair drifted in +x
    assert np.allclose(np.array(snap.centre), np.mean(raw_snap["Coordinates"], axis=0), atol=1e-12)


def test_bad_scene_raises_the_one_line_error(in_tmp):
    with pytest.raises(ConfigError, match="unknown effect 'presure'"):
        toystar.run({"effects": {"presure": {}}})


def test_numpy_scalars_and_arrays_are_the_numbers_they_hold(in_tmp):
    """What a notebook passes (issue 28, item 19): np.int64 N, np.float32 t_end, ndarray
    offsets; the run is the one with the plain Python values."""
    def bodies(offset, velocity, n):
        return {"initial": {"bodies": [{"N": n, "R": 0.5, "M": 1.0, "seed": 1, "offset": offset,
                                        "velocity": velocity}]},
                "time": {"t_end": 0.1, "dt": 0.01}, "output": {"snapshot_interval": 0.0, "plot": False},
                "effects": {"pressure": {"h": 0.3}, "linear_gravity": {}}}
    plain = toystar.run(bodies([0.1, 0.0, 0.0], [0.0, 0.25, 0.0], 150), outdir="plain")
    numpy = toystar.run(bodies(np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.25, 0.0], dtype=np.float32),
                               np.int64(150)), outdir="numpy")
    assert np.array_equal(plain.state.x, numpy.state.x)
    raw = scene(initial={"N": np.int64(200)}, time={"t_end": np.float32(0.25), "dt": np.float64(0.05)},
                output={"snapshot_interval": 0.0})
    result = toystar.run(raw, outdir="scalars")
    assert result.summary["N"] == 200 and result.summary["t"] == pytest.approx(0.25)


def test_none_takes_the_default_and_odd_text_is_a_toystar_error(in_tmp):
    """None where a default exists is the default (issue 28, item 20): t_end = None runs
    to the default t_end, so the scene equals the one without the key; where there is
    no default, and for titles with a newline or keys TOML would need quoted, the
    refusal is a ToystarError naming the key, never TypeError or TOMLDecodeError."""
    from toystar.errors import ToystarError
    from toystar.simulation.scene import TIME, parse_scene

    raw = scene()
    raw["time"]["t_end"] = None
    assert parse_scene(__import__("tomllib").loads(dump_toml(raw))).time["t_end"] == TIME["t_end"].default
    titled = toystar.run(scene(initial={"N": 100}, time={"t_end": 0.05}, output={"snapshot_interval": 0.0}) |
                         {"title": "a\nb \"quoted\" \\"}, outdir="titled")
    assert titled.summary["scene"] == "a\nb \"quoted\" \\"
    for bad, words in [({"star": {"R R": 1.0}}, "unknown key 'R R'"),
                       ({"initial.N": 5}, "unknown section or key 'initial.N'"),
                       ({"initial": {"bodies": [{"N": None, "R": 0.5, "M": 1.0}]}}, "missing key 'N'"),
                       ({"title": object()}, "title: cannot write"),
                       ({"title": "a\udcffb"}, "not Unicode text")]:
        with pytest.raises(ToystarError, match=re.escape(words)):
            toystar.run(scene(**{k: v for k, v in bad.items() if isinstance(v, dict)}) | {
                k: v for k, v in bad.items() if not isinstance(v, dict)}, outdir="refused")
        assert not (in_tmp / "refused").exists()
    with pytest.raises(ToystarError, match="scene must be"):
        toystar.run(42)
