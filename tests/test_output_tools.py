"""Working with a run's output: the snapshots in yt, the figures, the movie, the email
bundle. One small run (N = 400 to t = 2, from a particle file) serves them all."""

import hashlib
import io
import json
import shutil
import zipfile

import h5py
import numpy as np
import pytest
from PIL import Image
from scenes import scene

from toystar.analysis.diagnostics import density_error
from toystar.cli import EXAMPLES, main
from toystar.errors import InputError
from toystar.figures.plots import energy_budget, snapshot_radial_plot
from toystar.io.diagnostics_file import read_columns as read_diagnostics
from toystar.io.snapshots import load_snapshot
from toystar.io.source import package_files
from toystar.physics.kernels import CUBIC_SPLINE, kernel_w
from toystar.physics.polytrope import ToyStarProfile
from toystar.simulation.driver import run_scene
from toystar.simulation.run_folder import redraw_run_figures
from toystar.tools.bundle import make_bundle

N, T_END, INTERVAL = 400, 2.0, 0.5


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A finished small run in its own folder (the particle file ics.dat beside it)."""
    root = tmp_path_factory.mktemp("toolchain")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        s = scene(initial={"file": "ics.dat", "N": N, "seed": 7},
                  time={"t_end": T_END, "dt": 0.02},
                  output={"dir": "out", "snapshot_interval": INTERVAL, "plot": True})
        result = run_scene(s)
    return root, result


GAMMA = 1.825742  # SWIFT's kernel gamma of the cubic spline: h_SWIFT = H / gamma


def test_snapshot_is_in_swift_layout_with_the_star_centred_in_its_box(run):
    """What swiftsimio, yt and pynbody need (docs/snapshots.md):
    SWIFT's Header and unit groups as 1-element arrays, unit exponents on every dataset,
    SWIFT's dataset names, and the star in the middle of [0, BoxSize)^3 with two support
    radii of margin."""
    root, _ = run
    with h5py.File(root / "out" / "final.hdf5") as f:
        header = dict(f["Header"].attrs)
        assert header["Code"] == b"SWIFT" and list(header["Dimension"]) == [3]
        for group in ("Units", "InternalCodeUnits"):
            units = dict(f[group].attrs)
            assert sorted(units) == sorted(["Unit mass in cgs (U_M)", "Unit length in cgs (U_L)",
                                            "Unit time in cgs (U_t)", "Unit current in cgs (U_I)",
                                            "Unit temperature in cgs (U_T)"])
            assert all(v.shape == (1,) and v[0] == 1.0 for v in units.values())
        assert list(f["Cosmology"].attrs["Cosmological run"]) == [0]
        assert f["Policy"].attrs["cosmological integration"] == 0
        assert f["HydroScheme"].attrs["Kernel gamma"][0] == GAMMA
        assert f["Parameters"].attrs["InitialConditions:periodic"] == b"0"
        part = f["PartType0"]
        for name in part:
            assert part[name].attrs["U_L exponent"].shape == (1,), name
        assert part["Velocities"].attrs["U_t exponent"][0] == -1.0
        assert part["Densities"].attrs["U_L exponent"][0] == -3.0  # a link to Density
        H = part["SmoothingLength"][()]
        assert np.allclose(part["SmoothingLengths"][()], H / GAMMA, rtol=1e-15)
        x = part["Coordinates"][()]
        exact = f["Toystar/Coordinates"][()]
    box = header["BoxSize"]
    assert box.shape == (3,) and len(set(box)) == 1 and header["Time"][0] == pytest.approx(T_END)
    assert list(header["NumPart_Total"]) == [N, 0, 0, 0, 0, 0]
    assert not header["NumPart_Total_HighWord"].any() and not header["MassTable"].any()
    assert np.allclose(x - box[0] / 2, exact, rtol=0, atol=1e-14)
    assert np.all(x - 2 * H[:, None] >= 0) and np.all(x + 2 * H[:, None] < box[0])


def test_every_snapshot_describes_its_own_time_in_the_runs_fixed_box(run):
    """Time is written with each snapshot; the box is the run's, the same in every
    snapshot (the star does not jump), and toystar reads its own frame back exactly."""
    root, result = run
    boxes = []
    for path in sorted((root / "out").glob("snapshot_*.hdf5")):
        with h5py.File(path) as f:
            header = dict(f["Header"].attrs)
            assert header["Time"][0] == f["Toystar"].attrs["time"]
        boxes.append(header["BoxSize"][0])
        assert load_snapshot(path).box_size == boxes[-1]
    assert len(boxes) > 2 and len(set(boxes)) == 1
    final = load_snapshot(root / "out" / "final.hdf5")
    assert np.array_equal(final["Coordinates"], result.state.x)


def test_snapshots_written_from_the_layouts_image_equal_what_hdf5_writes(run, tmp_path, monkeypatch):
    """The writer patches each state's values into the image of its layout (the file's
    bytes): every snapshot must be, byte for byte, the file HDF5 itself writes for that
    state, and read back the state's own values."""
    from toystar.io.snapshots import SnapshotWriter
    from toystar.simulation.run import Run
    from toystar.simulation.scene import load_scene

    root, result = run
    copy = root / "out" / "scene.toml"
    rerun = Run(load_scene(copy), copy.read_text(), tmp_path)
    state = result.state
    rerun.system.prepare(state)
    written = []
    for k, shift in enumerate((0.0, 1e-3, -2.5e-2)):  # three states of one layout
        state.x[:, 0] += shift
        state.t, state.step = 1.0 + k, 100 + k
        rerun.system.accelerate(state)
        fields = {name: np.array(v) for e in rerun.effects for name, v in e.snapshot_fields(state).items()}
        restart = {name: np.array(v) for e in rerun.effects for name, v in e.restart_data().items()}
        rerun.writer.write(tmp_path / f"patched_{k}.hdf5", state, fields, restart)
        written.append((state.x.copy(), state.v.copy(), state.a.copy(), state.t, state.step, fields, restart))
    assert sum(image is not None for image in rerun.writer._images.values()) == 1  # the image was used
    monkeypatch.setattr(SnapshotWriter, "_image", lambda self, *args: None)  # HDF5 writes every file
    hdf5 = SnapshotWriter(rerun.scene, copy.read_text(), rerun.system.attributes())
    for k, (x, v, a, t, step, fields, restart) in enumerate(written):
        state.x[:], state.v[:], state.a[:], state.t, state.step = x, v, a, t, step
        hdf5.write(tmp_path / f"hdf5_{k}.hdf5", state, fields, restart)
        snap = load_snapshot(tmp_path / f"patched_{k}.hdf5")
        assert np.array_equal(snap["Coordinates"], x) and (snap.time, snap.step) == (t, step)
        assert np.array_equal(snap["Density"], fields["density"])
        patched, plain = (tmp_path / f"patched_{k}.hdf5").read_bytes(), (tmp_path / f"hdf5_{k}.hdf5").read_bytes()
        assert patched == plain, f"state {k}: the patched file differs from HDF5's"


def _centre_of_mass(snap):
    return np.sum(snap["Masses"][:, None] * snap["Coordinates"], axis=0) / snap["Masses"].sum()


def test_yt_opens_the_snapshot_as_it_is(run):
    """Plain ``yt.load`` picks its SWIFT frontend: the domain is the run's box, the
    densities are toystar's, and the SPH projection of the density integrates to the
    total mass M = 2 with its centroid at the star's centre of mass. yt's smoothing
    length is toystar's H (it reads SmoothingLength, which SWIFT's older files used, as
    its cubic spline's support): at the peak pixel its column density is toystar's W
    integrated along the line of sight."""
    import yt

    root, _ = run
    path = root / "out" / "final.hdf5"
    snap = load_snapshot(path)
    ds = yt.load(str(path))
    assert type(ds).__name__ == "SwiftDataset"
    L = snap.box_size
    assert list(ds.domain_left_edge.d) == [0.0] * 3 and list(ds.domain_right_edge.d) == [L] * 3
    assert float(ds.current_time) == pytest.approx(snap.time)
    ad = ds.all_data()
    order = np.argsort(ad["PartType0", "ParticleIDs"].d)
    assert np.allclose(ad["gas", "density"].d[order], snap["Density"][np.argsort(snap["ParticleIDs"])],
                       rtol=1e-15)

    width, pixels = 2.4, 128
    plot = yt.ProjectionPlot(ds, "z", ("gas", "density"), width=(width, "cm"), center=[L / 2] * 3)
    plot.set_buff_size(pixels)
    column = plot.frb["gas", "density"].to_value("g/cm**2")  # rows: y, columns: x
    area = (width / pixels) ** 2
    assert column.sum() * area == pytest.approx(snap["Masses"].sum(), rel=1e-3)  # measured: 1e-5
    centres = (np.arange(pixels) + 0.5) * width / pixels - width / 2
    com = _centre_of_mass(snap)
    assert np.sum(column * centres[None, :]) / column.sum() == pytest.approx(com[0], abs=1e-4)
    assert np.sum(column * centres[:, None]) / column.sum() == pytest.approx(com[1], abs=1e-4)
    iy, ix = np.unravel_index(np.argmax(column), column.shape)
    assert np.array_equal(ad["gas", "smoothing_length"].d[order], snap["SmoothingLength"][np.argsort(
        snap["ParticleIDs"])])
    h = snap["SmoothingLength"][0]
    x, m = snap["Coordinates"], snap["Masses"]
    s2 = (x[:, 0] - centres[ix]) ** 2 + (x[:, 1] - centres[iy]) ** 2
    z = np.linspace(-h, h, 801)
    w = np.vectorize(kernel_w)
    expected = sum(m[j] * np.trapezoid(w(np.sqrt(s2[j] + z ** 2), h, CUBIC_SPLINE), z)
                   for j in np.flatnonzero(s2 < h * h))
    assert column[iy, ix] == pytest.approx(expected, rel=1e-3)  # measured: 1e-5


def test_swiftsimio_opens_the_snapshot_as_it_is(run):
    """``swiftsimio.load`` with no arguments: mass 2, the densities and SWIFT's
    smoothing lengths H/gamma read from the file, the star at the box centre, and
    ``project_gas`` conserves the mass and centres the image on the star."""
    import swiftsimio
    from swiftsimio.visualisation.projection import project_gas

    root, _ = run
    path = root / "out" / "final.hdf5"
    snap = load_snapshot(path)
    data = swiftsimio.load(str(path))
    gas = data.gas
    L = float(data.metadata.boxsize[0])
    assert L == snap.box_size and data.metadata.n_gas == N
    m, x = gas.masses.to_value("g"), gas.coordinates.to_value("cm")
    assert m.sum() == pytest.approx(2.0, rel=1e-14)
    assert np.sum(m[:, None] * x, axis=0) / m.sum() == pytest.approx(_centre_of_mass(snap) + L / 2, abs=1e-12)
    assert np.array_equal(gas.densities.to_value("g/cm**3"), snap["Density"])
    assert np.allclose(gas.smoothing_lengths.to_value("cm"), snap["SmoothingLength"] / GAMMA, rtol=1e-15)
    pixels = 256
    image = np.asarray(project_gas(data, resolution=pixels, project="masses", parallel=True))
    assert image.sum() * (L / pixels) ** 2 == pytest.approx(2.0, rel=1e-3)
    centres = (np.arange(pixels) + 0.5) * L / pixels
    assert np.sum(image * centres[:, None]) / image.sum() == pytest.approx(L / 2, abs=0.01)


def test_pynbody_opens_the_snapshot_as_it_is(run):
    """``pynbody.load``: its SWIFT reader, mass 2, densities as rho and SWIFT's h as
    smooth, positions in the run's box."""
    import pynbody

    root, _ = run
    path = root / "out" / "final.hdf5"
    snap = load_snapshot(path)
    sim = pynbody.load(str(path))
    assert type(sim).__name__ == "SwiftSnap" and len(sim.gas) == N
    order = np.argsort(np.asarray(sim.gas["iord"]))
    mine = np.argsort(snap["ParticleIDs"])
    assert float(sim.gas["mass"].sum()) == pytest.approx(2.0, rel=1e-14)
    assert np.array_equal(np.asarray(sim.gas["rho"])[order], snap["Density"][mine])
    assert np.allclose(np.asarray(sim.gas["smooth"])[order], snap["SmoothingLength"][mine] / GAMMA, rtol=1e-15)
    assert np.allclose(np.asarray(sim.gas["pos"])[order] - snap.box_size / 2, snap["Coordinates"][mine],
                       rtol=0, atol=1e-14)


def test_a_snapshot_in_the_old_centred_layout_still_opens(run, tmp_path):
    """Files written before the SWIFT layout (centred coordinates, scalar Time and
    BoxSize, no Code) are read as they are: toystar's frame, and `plot` redraws them."""
    root, _ = run
    old = tmp_path / "old.hdf5"
    shutil.copy(root / "out" / "final.hdf5", old)
    new = load_snapshot(root / "out" / "final.hdf5")
    with h5py.File(old, "r+") as f:
        for key in ("Code", "Time", "BoxSize"):
            del f["Header"].attrs[key]
        f["Header"].attrs["Time"] = new.time
        f["Header"].attrs["BoxSize"] = 3.0
        del f["PartType0/Coordinates"], f["Toystar/Coordinates"]
        f["PartType0/Coordinates"] = new["Coordinates"]
    snap = load_snapshot(old)
    assert snap.box_size is None and snap.time == new.time
    assert np.array_equal(snap["Coordinates"], new["Coordinates"])
    assert snapshot_radial_plot(old, tmp_path / "old.png").is_file()


def test_plot_from_the_final_snapshot_redraws_the_runs_figure_exactly(run, tmp_path):
    """The snapshot holds everything the radial plot needs (positions, densities,
    lambda, [star], time, title): redrawn from final.hdf5 it is the run's figure, byte
    for byte; a mid-run snapshot gives a different one."""
    root, result = run
    out = root / "out"
    assert snapshot_radial_plot(out / "final.hdf5", tmp_path / "redrawn.png")
    assert (tmp_path / "redrawn.png").read_bytes() == (out / "radial_density.png").read_bytes()
    snapshot_radial_plot(out / "snapshot_0001.hdf5", tmp_path / "early.png")
    assert (tmp_path / "early.png").read_bytes() != (out / "radial_density.png").read_bytes()
    final = load_snapshot(out / "final.hdf5")
    rms, _ = density_error(final["Coordinates"], final["Masses"], final["Density"], final.profile,
                           0.8 * final.star["R"])
    assert rms == pytest.approx(result.summary["density_rms_error"], rel=1e-12)


def test_diagnostics_follow_the_damping_energy_budget(run):
    """With damping a = -nu v the total energy falls at the rate 2 nu E_kin, so
    E(t) = E(0) - int 2 nu E_kin dt, the dotted curve of diagnostics.png. Measured:
    0.07 % of E(0) at most; without the damping term the gap would be ~6 %."""
    root, _ = run
    diag = read_diagnostics(root / "out" / "diagnostics.csv")
    assert diag["t"][0] == 0.0 and diag["t"][-1] == pytest.approx(T_END)
    budget = energy_budget(diag["t"], diag["E_total"], diag["E_kinetic"], drag_rate=0.1)
    loss = diag["E_total"][0] - diag["E_total"][-1]
    assert loss > 0.02 * diag["E_total"][0]  # the damping really removed energy
    assert np.max(np.abs(diag["E_total"] - budget)) < 0.005 * diag["E_total"][0]
    png = Image.open(root / "out" / "diagnostics.png")
    assert png.size[0] > 800 and png.size[1] > 600


def test_plot_command_redraws_a_folder_and_reports_bad_input(run, capsys):
    root, _ = run
    out = root / "out"
    before = (out / "diagnostics.png").read_bytes()
    assert sorted(p.name for p in redraw_run_figures(out)) == ["diagnostics.png", "radial_density.png"]
    assert (out / "diagnostics.png").read_bytes() == before
    assert main(["plot", str(root / "ics.dat")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("toystar: error: ") and "ics.dat" in err and err.count("\n") == 1


def _render(movie, k):
    movie.draw(k)
    movie.fig.canvas.draw()
    return np.asarray(movie.fig.canvas.buffer_rgba())[:, :, :3].astype(float)


def test_gif_shows_the_snapshots_in_time_order(run):
    """One GIF picture per snapshot: the first is the initial ball, the last the final
    state (each matches its own rendering far better than the other's)."""
    from toystar.simulation.run_folder import RunFolder
    from toystar.tools.animation import Movie, animate

    root, _ = run
    out = root / "out"
    [gif] = animate(out, [out / "run.gif"], fps=4)
    snaps = RunFolder(out).snapshots()
    assert [s.step for s in snaps] == [0, 25, 50, 75, 100]
    with Image.open(gif) as im:
        frames, durations = [], []
        for k in range(im.n_frames):
            im.seek(k)
            frame = np.asarray(im.convert("RGB")).astype(float)
            if k == 0 or not np.array_equal(frame, frames[-1]):
                frames.append(frame)
                durations.append(0)
            durations[-1] += im.info["duration"]
    assert len(frames) == len(snaps)  # one picture per snapshot ...
    assert durations == [250] * (len(snaps) - 1) + [250 * 5]  # ... at 4 fps, the last held 1 s
    frames = [frames[0], frames[-1]]
    folder = RunFolder(out)
    movie = Movie(snaps, folder.scene.star, folder.profile, folder.scene.title, dpi=80)
    first, last = _render(movie, 0), _render(movie, len(snaps) - 1)
    assert first.shape == frames[0].shape
    assert np.abs(frames[0] - first).mean() < 0.3 * np.abs(frames[0] - last).mean()
    assert np.abs(frames[1] - last).mean() < 0.3 * np.abs(frames[1] - first).mean()


def test_mp4_needs_ffmpeg_or_says_so(run, tmp_path):
    from toystar.tools.animation import animate, ffmpeg_available

    root, _ = run
    target = tmp_path / "run.mp4"
    if ffmpeg_available():
        animate(root / "out", [target])
        assert target.read_bytes()[4:8] == b"ftyp"  # an MP4 container
    else:
        with pytest.raises(InputError, match="ffmpeg"):
            animate(root / "out", [target])
        assert not target.exists()


def _zip_text(zf, suffix):
    [name] = [n for n in zf.namelist() if n.endswith(suffix)]
    return zf.read(name)


def test_bundle_holds_the_source_that_ran_and_states_its_results(run, tmp_path):
    root, _ = run
    out = root / "out"
    summary = json.loads((out / "summary.json").read_text())
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)  # the run read ics.dat relative to here
        path, size = make_bundle(out, tmp_path / "mail.zip")
    assert size == path.stat().st_size < 5_000_000
    with zipfile.ZipFile(path) as zf:
        text = _zip_text(zf, "/SUMMARY.txt").decode()
        # the summary states the run's density error, lambda and wall time from summary.json
        assert f"rms {100 * summary['density_rms_error']:.2f} %" in text
        assert f"lambda = {summary['lambda']:.15g}" in text
        assert f"wall time: {summary['compute_seconds']:.3f} s" in text
        assert "h = 0.2" in text and "nu = 0.1" in text and f"N = {N}" in text
        # source/ is the package that ran: the digest the run recorded, recomputed from the zip
        names = {n.split("/source/", 1)[1]: n for n in zf.namelist() if "/source/" in n}
        digest = hashlib.sha256()
        for name, file in package_files():
            assert zf.read(names[name]) == file.read_bytes()
            digest.update(name.encode() + b"\0" + zf.read(names[name]) + b"\0")
        assert digest.hexdigest() == summary["source_digest"] and summary["source_digest"] in text
        assert "mk_ini.py" in names and "pyproject.toml" in names
        # the results: the initial particle file, and a final state with the run's density error
        assert _zip_text(zf, "/ics.dat") == (root / "ics.dat").read_bytes()
        final = h5py.File(io.BytesIO(_zip_text(zf, "/final.hdf5")), "r")
        x, rho = final["Toystar/Coordinates"][()], final["PartType0/Density"][()]  # toystar's frame
        m = final["PartType0/Masses"][()]
        star = {k: float(final["Parameters"].attrs[f"resolved/star/{k}"]) for k in "RMKn"}
        rms, _ = density_error(x, m, rho, ToyStarProfile(star, summary["lambda"]), 0.8 * star["R"])
        assert rms == pytest.approx(summary["density_rms_error"], rel=1e-12)
        for name in ("scene.toml", "final.dat", "radial_density.png", "diagnostics.png",
                     "diagnostics.csv", "summary.json"):
            assert _zip_text(zf, "/" + name) == (out / name).read_bytes()


def test_bundle_refuses_source_that_changed_since_the_run(run, tmp_path):
    root, _ = run
    out = tmp_path / "copy"
    out.mkdir()
    for p in (root / "out").iterdir():
        if p.is_file():
            (out / p.name).write_bytes(p.read_bytes())
    summary = json.loads((out / "summary.json").read_text())
    summary["source_digest"] = "0" * 64  # as if the run had used other code
    (out / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(InputError, match="source changed since this run"):
        make_bundle(out, tmp_path / "mail.zip")
    assert not (tmp_path / "mail.zip").exists()
    path, _ = make_bundle(out, tmp_path / "mail.zip", allow_changed_source=True)
    with zipfile.ZipFile(path) as zf:
        text = _zip_text(zf, "/SUMMARY.txt").decode()
    assert "NOT the code that ran" in text
    assert "ics.dat not found" in text  # run from elsewhere: the particle file is not packed


@pytest.mark.parametrize("command", ["run", "scenes", "plot", "animate", "bundle"])
def test_every_command_has_help_with_an_example(command, capsys):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert "example" in EXAMPLES[command] and f"toystar {command}" in text.split("example")[-1]
