"""The XDMF sidecars (io/xdmf.py): every grid of snapshot.xmf and final.xmf names a
dataset that is in its file, with its shape and type, at the file's time; ParaView's own
readers (pvpython, where it is installed) open the run as one time series of the
snapshots' points and arrays. Resume, --overwrite and the signals treat the sidecars as
the other outputs: tests/test_faults.py and tests/test_resume.py compare them byte for
byte with the uninterrupted run's."""

import json
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from toystar.simulation.driver import run_scene

SCENE = """
[star]
M = 2.0
R = 0.75
[initial]
N = 300
seed = 1
[time]
t_end = 0.35
dt = 0.01
[output]
snapshot_interval = 0.1
plot = false
[effects.pressure]
h = 0.3
[effects.linear_gravity]
[effects.damping]
nu = 0.1
"""
PROBE = Path(__file__).with_name("paraview_probe.py")
# what ParaView must show as point data, and their components
POINT_DATA = {"Velocities": 3, "Density": 1, "Pressure": 1, "SmoothingLength": 1, "ParticleIDs": 1}


def _run(root, text):
    (root / "s.toml").write_text(text)
    run_scene(str(root / "s.toml"), outdir=root / "out")
    return root / "out"


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """A run whose t_end (0.35) is not a snapshot time: final.hdf5 ends the series."""
    return _run(tmp_path_factory.mktemp("xdmf"), SCENE)


def _grids(path):
    """[(time, {what: (file, dataset, dimensions, number type, precision)})] of a sidecar."""
    root = ET.parse(path).getroot()
    series = root.find("Domain/Grid")
    assert series.get("CollectionType") == "Temporal"
    grids = []
    for grid in series.findall("Grid"):
        items = {"Coordinates": grid.find("Geometry/DataItem")}
        items.update({a.get("Name"): a.find("DataItem") for a in grid.findall("Attribute")})
        assert int(grid.find("Topology").get("NumberOfElements")) == int(items["Coordinates"].get("Dimensions")
                                                                          .split()[0])
        grids.append((float(grid.find("Time").get("Value")),
                      {name: (*item.text.split(":"), tuple(int(d) for d in item.get("Dimensions").split()),
                              item.get("NumberType"), int(item.get("Precision"))) for name, item in items.items()}))
    return grids


def _check_grid(folder, time, items):
    """Each item names a dataset of its file with its shape and type; every dataset of
    /PartType0 (its soft links apart) is there; the time is the file's."""
    files = {file for file, *_ in items.values()}
    assert len(files) == 1
    with h5py.File(folder / files.pop()) as f:
        assert time == f["Header"].attrs["Time"][0]
        particles = f["PartType0"]
        real = {n for n in particles if isinstance(particles.get(n, getlink=True), h5py.HardLink)}
        assert set(items) == real
        for name, (_, place, dims, number, precision) in items.items():
            data = f[place]
            assert place == f"/PartType0/{name}" and dims == data.shape
            assert (number, precision) == ({"f": "Float", "i": "Int", "u": "UInt"}[data.dtype.kind],
                                           data.dtype.itemsize)


def test_the_series_names_every_snapshot_then_final_at_their_times(out):
    grids = _grids(out / "snapshot.xmf")
    files = [items["Coordinates"][0] for _, items in grids]
    assert files == [f"snapshot_{k:04d}.hdf5" for k in range(4)] + ["final.hdf5"]
    assert [t for t, _ in grids] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.35], abs=1e-12)
    for time, items in grids:
        _check_grid(out, time, items)
    (final_time, final_items), = _grids(out / "final.xmf")
    assert final_time == 0.35 and final_items == grids[-1][1]
    manifest = json.loads((out / "manifest.json").read_text())
    assert {"snapshot.xmf", "final.xmf"} <= set(manifest["files"])


def test_final_is_left_out_of_the_series_where_it_repeats_the_last_snapshot(tmp_path):
    out = _run(tmp_path, SCENE.replace("t_end = 0.35", "t_end = 0.3").replace("N = 300", "N = 60"))
    grids = _grids(out / "snapshot.xmf")
    assert [items["Coordinates"][0] for _, items in grids] == [f"snapshot_{k:04d}.hdf5" for k in range(4)]
    (final_time, final_items), = _grids(out / "final.xmf")
    assert final_items["Density"][0] == "final.hdf5" and final_time == grids[-1][0] == 0.3


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("pvpython") is None, reason="ParaView's pvpython is not installed "
                    "(apt-get install paraview python3-paraview)")
def test_paraview_opens_the_run_as_one_time_series_of_the_snapshots(out):
    """The reader File > Open picks, and both of ParaView's XDMF readers: the time steps
    are the snapshots' times, each step N points with the snapshot's positions and
    arrays, the density summed as the file's."""
    done = subprocess.run(["pvpython", str(PROBE), str(out / "snapshot.xmf"), str(out / "final.xmf")],
                          capture_output=True, text=True, timeout=300, cwd=out)
    assert done.returncode == 0, done.stderr[-2000:]
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    expected = [out / f"snapshot_{k:04d}.hdf5" for k in range(4)] + [out / "final.hdf5"]
    for sidecar, files in (("snapshot.xmf", expected), ("final.xmf", expected[-1:])):
        for reader, got in seen[str(out / sidecar)].items():
            what = (sidecar, reader)
            assert len(got["steps"]) == len(files), what
            for time, step, path in zip(got["times"], got["steps"], files):
                with h5py.File(path) as f:
                    assert time == f["Header"].attrs["Time"][0], what
                    particles = f["PartType0"]
                    assert step["points"] == particles["Coordinates"].shape[0] == 300, what
                    assert POINT_DATA.items() <= step["arrays"].items(), what
                    assert step["first_point"] == particles["Coordinates"][0].tolist(), what
                    assert step["density_sum"] == pytest.approx(float(np.sum(particles["Density"])), rel=1e-13)
                    assert step["first_ids"] == particles["ParticleIDs"][:3].tolist(), what
