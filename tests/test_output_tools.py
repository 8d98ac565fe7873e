"""Working with a run's output: the snapshots in yt, the figures, the movie, the email
bundle. One small run (N = 400 to t = 2, from a particle file) serves them all."""

import hashlib
import io
import json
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
from toystar.io.snapshots import load_snapshot, load_with_yt
from toystar.io.source import package_files
from toystar.physics.kernels import CUBIC_SPLINE, kernel_w
from toystar.physics.polytrope import ToyStarProfile
from toystar.simulation.driver import run_scene
from toystar.simulation.folder import redraw_run_figures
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


def test_header_has_the_standard_gadget_attributes_and_a_box_that_holds_the_kernels(run):
    root, _ = run
    with h5py.File(root / "out" / "final.hdf5") as f:
        header = dict(f["Header"].attrs)
        h = f["PartType0/SmoothingLength"][0]
        x = f["PartType0/Coordinates"][()]
        assert all(f["Units"].attrs[k] == 1.0 for k in f["Units"].attrs)
    for name in ("NumPart_ThisFile", "NumPart_Total", "NumPart_Total_HighWord", "MassTable", "Time",
                 "Redshift", "BoxSize", "NumFilesPerSnapshot", "Omega0", "OmegaLambda", "HubbleParam",
                 "Flag_Sfr", "Flag_Cooling", "Flag_StellarAge", "Flag_Metals", "Flag_Feedback",
                 "Flag_Entropy_ICs", "Flag_DoublePrecision", "Dimension"):
        assert name in header, name
    assert list(header["NumPart_Total"]) == [N, 0, 0, 0, 0, 0]
    assert list(header["NumPart_ThisFile"]) == [N, 0, 0, 0, 0, 0]
    assert not header["NumPart_Total_HighWord"].any() and not header["MassTable"].any()
    assert header["Time"] == pytest.approx(T_END) and header["OmegaLambda"] == 0.0
    # every particle's kernel (support radius h) lies inside the centred box
    assert np.max(np.abs(x)) + h <= header["BoxSize"] / 2 * (1 + 1e-12)


def test_every_snapshot_header_describes_its_own_state(run):
    """Header attributes that depend on the state are written with each snapshot, never
    carried over from the first: Time, and a BoxSize that holds every particle and its
    kernel at that time (the ball expands, so the box grows)."""
    root, _ = run
    boxes = []
    for path in sorted((root / "out").glob("snapshot_*.hdf5")):
        with h5py.File(path) as f:
            header = dict(f["Header"].attrs)
            x, h = f["PartType0/Coordinates"][()], f["PartType0/SmoothingLength"][()]
            assert header["Time"] == f["Toystar"].attrs["time"]
        assert header["BoxSize"] == pytest.approx(2 * (np.max(np.abs(x)) + h.max()), rel=1e-15)
        boxes.append(header["BoxSize"])
    assert len(set(boxes)) == len(boxes) > 2


def test_yt_projection_holds_the_stars_mass_at_its_centre_of_mass(run):
    """yt's gadget_hdf5 frontend reads the snapshot; its SPH projection of the density
    (with the kernel support h toystar used) integrates to the total mass M = 2, and
    the column density's centroid is the particles' centre of mass."""
    import yt

    root, _ = run
    path = root / "out" / "final.hdf5"
    snap = load_snapshot(path)
    ds = load_with_yt(path)
    assert type(ds).__name__ == "GadgetHDF5Dataset"
    assert float(ds.current_time) == pytest.approx(snap.time)
    ad = ds.all_data()
    order = np.argsort(ad["PartType0", "ParticleIDs"].d)
    assert np.allclose(ad["gas", "density"].d[order], snap["Density"][np.argsort(snap["ParticleIDs"])])

    width, pixels = 2.4, 128
    plot = yt.ProjectionPlot(ds, "z", ("gas", "density"), width=(width, "cm"))
    plot.set_buff_size(pixels)
    column = plot.frb["gas", "density"].to_value("g/cm**2")  # rows: y, columns: x
    area = (width / pixels) ** 2
    assert column.sum() * area == pytest.approx(snap["Masses"].sum(), rel=1e-3)  # measured: 1e-5
    centres = (np.arange(pixels) + 0.5) * width / pixels - width / 2
    com = np.sum(snap["Masses"][:, None] * snap["Coordinates"], axis=0) / snap["Masses"].sum()
    assert np.sum(column * centres[None, :]) / column.sum() == pytest.approx(com[0], abs=1e-4)
    assert np.sum(column * centres[:, None]) / column.sum() == pytest.approx(com[1], abs=1e-4)
    iy, ix = np.unravel_index(np.argmax(column), column.shape)
    h = snap["SmoothingLength"][0]
    assert np.hypot(centres[ix], centres[iy]) < h  # the column density peaks at the centre
    # yt's kernel is toystar's: at the peak pixel, yt's column density is toystar's W
    # integrated along the line of sight, sum_j m_j int W(|x - x_j|, h) dz
    x, m = snap["Coordinates"], snap["Masses"]
    s2 = (x[:, 0] - centres[ix]) ** 2 + (x[:, 1] - centres[iy]) ** 2
    z = np.linspace(-h, h, 801)
    w = np.vectorize(kernel_w)
    expected = sum(m[j] * np.trapezoid(w(np.sqrt(s2[j] + z ** 2), h, CUBIC_SPLINE), z)
                   for j in np.flatnonzero(s2 < h * h))
    assert column[iy, ix] == pytest.approx(expected, rel=1e-3)  # measured: 1e-5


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
    from toystar.simulation.folder import RunFolder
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
        x, rho = final["PartType0/Coordinates"][()], final["PartType0/Density"][()]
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
