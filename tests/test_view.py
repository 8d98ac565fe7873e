"""``toystar view`` (tools/view.py): the page a real browser opens (Chromium from the
system's packages, driven by playwright; skipped where either is missing) renders each
snapshot's particles, its slider moves to another snapshot, it logs no error and asks
for nothing off the disk; a large run is shown as a fixed subset, said on the page; bad
requests are one line, with nothing written."""

import json
import shutil
import sys

import numpy as np
import pytest

from toystar.cli import main
from toystar.io.snapshots import load_snapshot
from toystar.simulation.driver import run_scene
from toystar.simulation.folder import run_files

CHROMIUM = shutil.which("chromium")
N = 200
# the deformed, spinning star, short: four snapshots
OVERRIDES = (f"initial.N={N}", "time.t_end=0.6", "output.snapshot_interval=0.2", "output.plot=false")


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    folder = tmp_path_factory.mktemp("view") / "out"
    run_scene("tumbling", outdir=folder, overrides=OVERRIDES)
    return folder


def _one_line(capsys, *argv):
    capsys.readouterr()
    code = main(list(argv))
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.slow
def test_bad_requests_are_one_line_and_write_nothing(out, capsys, monkeypatch):
    err = _one_line(capsys, "view", str(out), "--field", "colour")
    assert "--field colour: not a field toystar writes (one of density, pressure" in err
    err = _one_line(capsys, "view", str(out), "--field", "viscosity_alpha")
    assert f"{out}: its snapshots have no viscosity_alpha (--field: one of density, pressure" in err
    err = _one_line(capsys, "view", str(out), "-o", str(out / "final.hdf5"))
    assert "final.hdf5: a view is an HTML page" in err
    monkeypatch.setitem(sys.modules, "plotly", None)  # (import plotly then raises ImportError)
    monkeypatch.setitem(sys.modules, "plotly.graph_objects", None)
    err = _one_line(capsys, "view", str(out))
    assert "toystar view needs plotly, which is not installed: pip install 'toystar[view]'" in err
    assert not (out / "view.html").exists()


def _page(path):
    """The page's graph in Chromium: (what it shows at the first frame, after the slider
    is dragged to its end, the console's errors, the addresses it asked for)."""
    from playwright.sync_api import sync_playwright

    read = """() => { const gd = document.querySelector('.plotly-graph-div');
        const t = gd._fullData[0];
        return {title: document.querySelector('.gtitle').textContent,
                current: document.querySelector('.slider-group > .slider-label')?.textContent,
                note: Array.from(document.querySelectorAll('.annotation-text')).map(a => a.textContent),
                x: Array.from(t.x), y: Array.from(t.y), z: Array.from(t.z), colour: Array.from(t.marker.color),
                points: document.querySelectorAll('.gl-container canvas').length,
                radial: document.querySelectorAll('.scatterlayer .trace:first-child .point').length}; }"""
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--enable-unsafe-swiftshader"])
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            page.set_default_timeout(180_000)  # (plotly.js is 5 MB of script to parse, on a busy machine)
            errors, asked = [], []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: asked.append(r.url))
            page.route("**/*", lambda route: route.continue_() if route.request.url.startswith(("file:", "data:"))
                       else route.abort())
            page.goto(path.as_uri())
            page.wait_for_function("document.querySelector('.plotly-graph-div')?._fullLayout !== undefined")
            first = page.evaluate(read)
            grip = page.locator(".slider-grip-rect").bounding_box()
            rail = page.locator(".slider-rail-rect").bounding_box()
            page.mouse.move(grip["x"] + grip["width"] / 2, grip["y"] + grip["height"] / 2)
            page.mouse.down()
            page.mouse.move(rail["x"] + rail["width"] + 20, grip["y"] + grip["height"] / 2, steps=8)
            page.mouse.up()
            page.wait_for_function(f"document.querySelector('.gtitle').textContent !== {json.dumps(first['title'])}")
            page.wait_for_timeout(300)
            last = page.evaluate(read)
        finally:
            browser.close()
    return first, last, errors, asked


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium (apt-get install chromium)")
def test_the_page_shows_each_snapshot_offline_and_its_slider_moves_the_frame(out, capsys):
    pytest.importorskip("playwright")
    assert main(["view", str(out), "--max-points", "150", "-q"]) == 0
    page = out / "view.html"
    assert [p.name for p in run_files(out)[0]].count("view.html") == 1  # the run's: --overwrite removes it
    first, last, errors, asked = _page(page)
    assert errors == []
    assert asked and all(url.startswith(("file:", "data:")) for url in asked), asked
    snaps = [load_snapshot(out / f"snapshot_{k:04d}.hdf5") for k in range(4)]
    assert "t = 0 (step 0" in first["title"] and "t = 0.6 (step 120" in last["title"]
    assert first["current"] == "t = 0" and last["current"] == "t = 0.6"
    note = f"150 of the {N} particles shown (a fixed random subset: --max-points)"
    assert note in first["note"] and note in last["note"]
    ids = []
    for shown, snap in ((first, snaps[0]), (last, snaps[-1])):
        assert first["points"] >= 1 and shown["radial"] == 150
        xyz = np.column_stack((shown["x"], shown["y"], shown["z"]))
        assert xyz.shape == (150, 3)
        # each point is one of the snapshot's particles, coloured by its density
        file_xyz = snap["Coordinates"].astype(np.float32)
        rows = [int(np.flatnonzero(np.all(file_xyz == point, axis=1))[0]) for point in xyz.astype(np.float32)]
        assert np.array_equal(np.float32(shown["colour"]), snap["Density"][rows].astype(np.float32))
        ids.append(snap["ParticleIDs"][rows])
    assert np.array_equal(ids[0], ids[1])  # the same particles in every frame
    assert not np.allclose(first["x"], last["x"])
