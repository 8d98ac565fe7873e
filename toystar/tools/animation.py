"""``toystar animate OUTDIR``: a movie of a run from its snapshots. Each frame shows
the particles projected onto the x-y plane (nearest on top) coloured by their
density, beside the radial profile rho_i(r_i) against the analytic equilibrium.

A GIF is written with Pillow (which comes with matplotlib); an MP4 with matplotlib's
FFMpegWriter when ffmpeg is on PATH. One frame per snapshot, up to MOST_FRAMES (a run
with more is shown at evenly spaced snapshots): a smaller [output] snapshot_interval
gives a smoother movie. Each frame is drawn once: the GIF holds its last frame by that
frame's duration, not by copies of it, so neither the time nor the memory grows with
the frame rate.
"""

import logging
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402

from toystar.analysis.affine import undeformed  # noqa: E402
from toystar.errors import InputError  # noqa: E402
from toystar.figures.plots import radial_profile  # noqa: E402
from toystar.io.own_files import create_temp  # noqa: E402
from toystar.io.particles import atomic_write  # noqa: E402
from toystar.simulation.affine_start import deformation_at  # noqa: E402
from toystar.simulation.folder import FolderLock  # noqa: E402
from toystar.simulation.run_folder import RunFolder, check_tool_output  # noqa: E402

log = logging.getLogger("toystar")

FORMATS = (".gif", ".mp4")
PRODUCTS = ("animation.gif", "animation.mp4")  # the names animate writes into a run's folder by default
# frames per second: a GIF times its frames in hundredths of a second, and browsers slow
# a frame shorter than 0.02 s down to 0.1 s, so above 50 fps a GIF plays slower, not faster
FPS_RANGE = (1, 50)
# the frames of one movie: the GIF writer keeps them all until it writes the file (one
# frame of the default size is about 0.3 MB as a palette image)
MOST_FRAMES = 300


def ffmpeg_available():
    return animation.FFMpegWriter.isAvailable()


def default_fps(frames):
    """About eight seconds of movie, 2 to 25 frames per second."""
    return int(min(max(round(frames / 8), 2), 25))


class Movie:
    """The figure and its artists; ``draw(k)`` shows snapshot k."""

    def __init__(self, snaps, star, profile, title, dpi, deformations=None):
        """deformations: a deformed (affine) star's A at each snapshot's time; its radial
        panel then shows the particles mapped back (|A^-1 x|, rho det A) against the
        undeformed equilibrium."""
        self.snaps = snaps
        self.deformations = deformations
        self.star, self.profile_model = star, profile
        self.density = all("Density" in s for s in snaps)
        R = self.R = star["R"] if profile is None else profile.radius
        extent = max(float(np.max(np.abs(s["Coordinates"][:, :2]))) for s in snaps)
        self.extent = max(1.05 * extent, 1.2 * R)
        panels = 2 if self.density else 1
        self.fig, axes = plt.subplots(1, panels, figsize=(4.6 * panels + 0.9, 4.3), dpi=dpi,
                                      squeeze=False)
        self.proj = axes[0, 0]
        self.proj.set_aspect("equal")
        self.proj.set_xlim(-self.extent, self.extent)
        self.proj.set_ylim(-self.extent, self.extent)
        self.proj.set_xlabel("x [code units]")
        self.proj.set_ylabel("y [code units]")
        self.proj.add_patch(plt.Circle((0, 0), R, fill=False, ls="--", lw=0.8, color="0.4"))
        self.proj.set_title(f"particles projected along z (dashed: R = {R:g})", fontsize=10)
        x0 = snaps[0]["Coordinates"]
        colour = {"c": snaps[0]["Density"], "cmap": "viridis"} if self.density else {"color": "tab:blue"}
        self.points = self.proj.scatter(x0[:, 0], x0[:, 1], s=5, lw=0, **colour)
        self.title = self.fig.suptitle(title, fontsize=11)
        if self.density:
            rho_c = profile.central_density if profile is not None else 0.0
            self.rho_top = max(max(float(np.percentile(s["Density"], 99.5)) for s in snaps), rho_c)
            self.points.set_clim(0.0, self.rho_top)
            self.fig.colorbar(self.points, ax=self.proj, label=r"$\rho$", shrink=0.85)
            ax = self.profile = axes[0, 1]
            ax.set_xlim(0.0, 2 * R)
            ax.set_ylim(0.0, 1.1 * self.rho_top)
            ax.set_xlabel("r [code units]")
            ax.set_ylabel(r"$\rho$ [code units]")
            ax.set_title("radial density" if deformations is None else "radial density, mapped back: ρ det A at |A⁻¹x|",
                         fontsize=10)
            if profile is not None:
                grid = np.linspace(0.0, 2 * R, 300)
                ax.plot(grid, profile.density(grid), "k--", lw=1.3, label="analytic equilibrium")
            self.dots = ax.scatter([], [], s=3, alpha=0.35, lw=0, color="tab:blue", label="particles")
            (self.mean,) = ax.plot([], [], "o-", ms=3, lw=1.1, color="tab:orange", label="binned mean")
            ax.legend(loc="upper right", fontsize=8, frameon=False)
        self.base_title = title
        self.fig.tight_layout()

    def draw(self, k):
        snap = self.snaps[k]
        x = snap["Coordinates"]
        order = np.argsort(x[:, 2])  # painter's order: the nearest particles (largest z) last
        self.points.set_offsets(x[order, :2])
        if self.density:
            rho = snap["Density"]
            self.points.set_array(rho[order])
            if self.deformations is not None:
                x, rho = undeformed(x, snap["Masses"], rho, self.deformations[k])
            centre = 0.0 if self.profile_model is None else self.profile_model.centre(x, snap["Masses"])
            r = np.sqrt(np.sum((x - centre) ** 2, axis=1))
            self.dots.set_offsets(np.column_stack((r, rho)))
            centres, means = radial_profile(r, rho, 2 * self.R)
            self.mean.set_data(centres, means)
        self.title.set_text(f"{self.base_title}:  t = {snap.time:.2f}  (step {snap.step}, N = {len(x)})")
        return []


def _check_format(path):
    from toystar.io.particles import not_a_regular_file

    why = not_a_regular_file(path)
    if why is not None:
        raise InputError(f"{path}: {why}; give the name of a movie file to write")
    if path.suffix not in FORMATS:
        raise InputError(f"{path}: unknown movie format '{path.suffix}' (use .gif or .mp4)")
    if path.suffix == ".mp4" and not ffmpeg_available():
        raise InputError(f"{path}: an MP4 needs ffmpeg on PATH (e.g. apt install ffmpeg); "
                         "a .gif needs nothing")


def _palette_image(fig):
    """The figure as drawn now: a palette image as the GIF stores it (a quarter of the
    RGBA bytes)."""
    from PIL import Image

    fig.canvas.draw()
    rgba = fig.canvas.buffer_rgba()
    image = Image.frombuffer("RGBA", fig.canvas.get_width_height(), rgba, "raw", "RGBA", 0, 1)
    return image.convert("RGB").convert("P", palette=Image.Palette.ADAPTIVE)


def _write_gif(path, movie, count, fps, hold):
    """Each frame drawn once; the last one shown `hold` seconds longer."""
    images = []
    for k in range(count):
        movie.draw(k)
        images.append(_palette_image(movie.fig))
    durations = [round(1000 / fps)] * count
    durations[-1] += round(1000 * hold)
    with atomic_write(path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0)


def _write_mp4(path, movie, count, fps, dpi):
    """Each frame drawn once and piped to ffmpeg (nothing kept); a player rests on the
    last frame at the end, so an MP4 needs no hold."""
    writer = animation.FFMpegWriter(fps=fps, bitrate=1800)
    tmp = create_temp(path)  # (ffmpeg picks the format from the suffix, which the name keeps)
    try:
        with writer.saving(movie.fig, str(tmp), dpi):
            for k in range(count):
                movie.draw(k)
                writer.grab_frame()
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def _check_fps(fps):
    lo, hi = FPS_RANGE
    if isinstance(fps, bool) or not isinstance(fps, int) or not lo <= fps <= hi:
        raise InputError(f"--fps {fps}: must be a whole number from {lo} to {hi} (a GIF times its frames in "
                         f"hundredths of a second; browsers slow frames shorter than 0.02 s)")


def _frame_paths(folder):
    """The snapshots the movie shows: all of them, or MOST_FRAMES evenly spaced ones
    (the first and the last among them), so that the frames held stay bounded."""
    paths = folder.snapshot_paths()
    if len(paths) <= MOST_FRAMES:
        return paths
    picked = np.unique(np.round(np.linspace(0, len(paths) - 1, MOST_FRAMES)).astype(int))
    log.info("%s: %d snapshots; the movie shows %d of them, evenly spaced", folder.path, len(paths), len(picked))
    return [paths[k] for k in picked]


def animate(outdir, paths=None, fps=None, dpi=80, hold=1.0, partial=False):
    """Write the run's movie(s). paths: files to write (.gif or .mp4); default
    OUTDIR/animation.gif and, with ffmpeg on PATH, OUTDIR/animation.mp4. The last
    frame is held for `hold` seconds before the GIF loops. A run that has not finished
    is refused unless `partial` (a movie of its snapshots so far). Returns the paths
    written."""
    folder = RunFolder(outdir)
    if fps is not None:
        _check_fps(fps)
    if paths is None:
        paths = [folder.path / "animation.gif"]
        if ffmpeg_available():
            paths.append(folder.path / "animation.mp4")
    paths = [Path(p) for p in paths]
    for path in paths:
        check_tool_output(path, products=PRODUCTS)
        _check_format(path)
    if not folder.finished and not partial:
        FolderLock(folder.path).check_free()  # a run still writing here is named as such
        raise InputError(f"{folder.path}: the run has not finished (continue it with 'toystar run --resume "
                         f"{folder.path}', or pass --partial for a movie of its snapshots so far)")
    snaps = folder.snapshots(_frame_paths(folder))
    if len(snaps) < 2:
        raise InputError(f"{folder.path}: {len(snaps)} snapshot(s); a movie needs at least two "
                         "(set [output] snapshot_interval > 0)")
    for path in paths:  # (the first write, after every refusal; refused here while a run writes into the folder)
        folder.register(path)
    scene = folder.scene
    deformations = deformation_at(scene, [snap.time for snap in snaps])
    movie = Movie(snaps, scene.star, folder.profile, scene.title, dpi, deformations)
    fps = fps or default_fps(len(snaps))
    written = []
    try:
        for path in paths:
            if path.suffix == ".gif":
                _write_gif(path, movie, len(snaps), fps, hold)
            else:
                _write_mp4(path, movie, len(snaps), fps, dpi)
            log.debug("wrote %s: %d frames at %d fps", path, len(snaps), fps)
            written.append(path)
    finally:
        plt.close(movie.fig)
    return written
