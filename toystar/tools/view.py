"""``toystar view OUTDIR``: a run as one self-contained HTML page that any browser opens
with no network: the particles in 3D, coloured by a field (the density by default; the
speed in a scene without SPH, which has none), a
time slider (and a play button) over the snapshots, and beside them the radial
profile rho_i(r_i) with its binned mean against the analytic equilibrium. A deformed
(affine) star's particles are drawn mapped back, at |A^-1 x| with rho det A, against
the undeformed equilibrium, as ``toystar plot`` and ``toystar animate`` draw them.

The page is drawn with plotly (the optional extra ``view``: pip install
'toystar[view]'), whose plotly.js is written into the file (about 5 MB), so it opens
offline, and from a copy mailed on. What the page holds is bounded: at most
`max_points` particles (a fixed random subset, the same in every frame) and
MOST_FRAMES snapshots (evenly spaced), each cut said on the page.
"""

import logging
from pathlib import Path

import numpy as np

from toystar.analysis.affine import undeformed
from toystar.errors import InputError, ToystarError
from toystar.figures.plots import radial_profile
from toystar.io.particles import atomic_write
from toystar.io.snapshot_layout import DATASET_NAMES
from toystar.io.snapshots import load_snapshot
from toystar.simulation.affine_start import deformation_at
from toystar.simulation.run_folder import RunFolder, check_tool_output

log = logging.getLogger("toystar")

PRODUCT = "view.html"  # the name view writes into a run's folder by default
MAX_POINTS = 20_000  # particles drawn in each frame by default: a page of a few MB per 10 frames
MOST_FRAMES = 100
# the fields a view colours by: the snapshots' per-particle quantities by the code's
# names, and the speed |v|
FIELDS = (*DATASET_NAMES, "speed")


def _plotly():
    try:
        import plotly.graph_objects as go
        from plotly.subplots import make_subplots
    except ImportError:
        raise ToystarError("toystar view needs plotly, which is not installed: pip install 'toystar[view]'") \
            from None
    return go, make_subplots


def _field(snap, field):
    if field == "speed":
        return np.sqrt(np.sum(snap["Velocities"] ** 2, axis=1))
    name = DATASET_NAMES[field]
    return snap[name] if name in snap else None


def _frame_paths(folder):
    """The snapshots shown: all of them, or MOST_FRAMES evenly spaced (the first and last
    among them)."""
    paths = folder.snapshot_paths()
    if len(paths) <= MOST_FRAMES:
        return paths, len(paths)
    picked = np.unique(np.round(np.linspace(0, len(paths) - 1, MOST_FRAMES)).astype(int))
    return [paths[k] for k in picked], len(paths)


class _Frame:
    """What a frame shows of one snapshot (the subset's positions and colours, the
    radial profile), extracted as it is read: the snapshots are never all in memory."""

    def __init__(self, snap, field, keep, deformation, profile):
        self.time, self.step, self.n = snap.time, snap.step, len(snap["Masses"])
        x = snap["Coordinates"]
        self.x = x[keep].astype(np.float32)
        self.colour = _field(snap, field)[keep].astype(np.float32)
        self.r = self.rho = self.centres = self.means = None
        if "Density" in snap:
            rho = snap["Density"]
            if deformation is not None:
                x, rho = undeformed(x, snap["Masses"], rho, deformation)
            centre = 0.0 if profile is None else profile.centre(x, snap["Masses"])
            r = np.sqrt(np.sum((x - centre) ** 2, axis=1))
            self.r, self.rho = r[keep].astype(np.float32), rho[keep].astype(np.float32)
            self._r_all, self._rho_all = r, rho

    def bin(self, r_max):
        if self.r is not None:
            self.centres, self.means = radial_profile(self._r_all, self._rho_all, r_max)
            del self._r_all, self._rho_all


def _read_frames(folder, paths, field, max_points, deformed):
    """The frames in time order (final.hdf5 left out where it repeats the last
    snapshot), the particle count of the run and the field shown (None: the density,
    or the speed where there is none)."""
    first = load_snapshot(paths[0])
    if field is None:
        field = "density" if "Density" in first else "speed"
    if _field(first, field) is None:
        present = [f for f in FIELDS if _field(first, f) is not None]
        raise InputError(f"{folder.path}: its snapshots have no {field} (--field: one of {', '.join(present)})")
    n = len(first["Masses"])
    # the same particles in every frame: a fixed random subset, in the files' order
    keep = np.arange(n) if n <= max_points else np.sort(np.random.default_rng(0).choice(n, max_points,
                                                                                        replace=False))
    frames = []
    for k, path in enumerate(paths):
        snap = first if k == 0 else load_snapshot(path)
        if frames and snap.step == frames[-1].step:  # final.hdf5 repeating the last snapshot
            continue
        if len(snap["Masses"]) != n:
            raise InputError(f"{path}: {len(snap['Masses'])} particles, not the run's {n}")
        deformation = deformation_at(folder.scene, snap.time) if deformed else None
        frames.append(_Frame(snap, field, keep, deformation, folder.profile))
    frames.sort(key=lambda f: (f.time, f.step))
    return frames, n, field


def view(outdir, output=None, field=None, max_points=MAX_POINTS):
    """Write the run's view (default OUTDIR/view.html) and return its path."""
    folder = RunFolder(outdir)
    if field is not None and field not in FIELDS:
        raise InputError(f"--field {field}: not a field toystar writes (one of {', '.join(FIELDS)})")
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 1:
        raise InputError(f"--max-points {max_points}: must be a whole number of at least 1")
    go, make_subplots = _plotly()
    path = Path(output) if output is not None else folder.path / PRODUCT
    if path.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"{path}: a view is an HTML page; give a file name ending in .html")
    check_tool_output(path, products=(PRODUCT,))
    paths, count = _frame_paths(folder)
    if not paths:
        raise InputError(f"{folder.path}: no snapshots to view (the run wrote none yet)")
    scene = folder.scene
    deformed = deformation_at(scene, 0.0) is not None
    frames, n, field = _read_frames(folder, paths, field, max_points, deformed)
    profile = folder.profile
    R = scene.star["R"] if profile is None else profile.radius
    for frame in frames:
        frame.bin(2 * R)
    note = _notes(n, len(frames[0].x), len(paths), count)
    figure = _figure(go, make_subplots, frames, note, field, scene.title, profile, R, deformed)
    folder.register(path)  # (refused here while a run writes into the folder)
    with atomic_write(path) as tmp:
        tmp.write_text(figure.to_html(include_plotlyjs=True, full_html=True, auto_play=False,
                                      config={"displaylogo": False, "responsive": True}))
    log.debug("wrote %s: %d frames of %d particles", path, len(frames), len(frames[0].x))
    return path


def _notes(n, shown, files, count):
    notes = []
    if shown < n:
        notes.append(f"{shown} of the {n} particles shown (a fixed random subset: --max-points)")
    if files < count:
        notes.append(f"{files} of the {count} snapshot files shown, evenly spaced")
    return "; ".join(notes)


def _figure(go, make_subplots, frames, note, field, title, profile, R, deformed):
    with_profile = frames[0].r is not None
    radial_title = "ρ(r), mapped back: ρ det A at |A⁻¹x|" if deformed else "ρ(r)"
    fig = make_subplots(rows=1, cols=2 if with_profile else 1, column_widths=[0.55, 0.45] if with_profile else None,
                        specs=[[{"type": "scene"}, {"type": "xy"}]] if with_profile else [[{"type": "scene"}]],
                        subplot_titles=(f"particles, coloured by {field}", radial_title) if with_profile else None,
                        horizontal_spacing=0.1)
    extent = 1.05 * max(float(np.max(np.abs(f.x))) for f in frames)
    colours = np.concatenate([f.colour for f in frames])
    cmin, cmax = float(np.min(colours)), float(np.percentile(colours, 99.5))

    def traces(frame):
        points = go.Scatter3d(x=frame.x[:, 0], y=frame.x[:, 1], z=frame.x[:, 2], mode="markers",
                              marker={"size": 2.5, "color": frame.colour, "colorscale": "Viridis", "cmin": cmin,
                                      "cmax": cmax, "colorbar": {"title": {"text": field}, "x": 0.42 if with_profile
                                                                 else 1.0, "len": 0.75, "thickness": 15}},
                              name="particles", hovertemplate=f"{field} %{{marker.color:.4g}}<extra></extra>")
        if not with_profile:
            return [points]
        dots = go.Scatter(x=frame.r, y=frame.rho, mode="markers", marker={"size": 3, "opacity": 0.35,
                                                                            "color": "#1f77b4"},
                          name="particles", showlegend=False, hoverinfo="skip")
        mean = go.Scatter(x=frame.centres, y=frame.means, mode="lines+markers", marker={"size": 4},
                          line={"color": "#ff7f0e"}, name="binned mean")
        return [points, dots, mean]

    def heading(frame):
        return f"{title}: t = {frame.time:.3g} (step {frame.step}, N = {frame.n})"

    for trace in traces(frames[0]):
        fig.add_trace(trace, row=1, col=1 if trace.type == "scatter3d" else 2)
    if with_profile and profile is not None:
        grid = np.linspace(0.0, 2 * R, 300)
        fig.add_trace(go.Scatter(x=grid, y=profile.density(grid), mode="lines", line={"color": "black", "dash": "dash"},
                                 name="analytic equilibrium"), row=1, col=2)
    if with_profile:
        rho_top = max(float(np.max(f.rho)) for f in frames)
        if profile is not None:
            rho_top = max(rho_top, profile.central_density)
        fig.update_xaxes(title_text="r", range=[0.0, 2 * R], row=1, col=2)
        fig.update_yaxes(title_text="ρ", range=[0.0, 1.1 * rho_top], row=1, col=2)
    axis = {"range": [-extent, extent], "autorange": False}
    # the camera a little further than plotly's default, so that the cube fits a narrow page
    fig.update_scenes(xaxis=axis, yaxis=axis, zaxis=axis, aspectmode="cube",
                      camera={"eye": {"x": 1.75, "y": 1.75, "z": 1.2}})
    moved = list(range(3 if with_profile else 1))
    fig.frames = [go.Frame(name=str(k), data=traces(frame), traces=moved, layout={"title": {"text": heading(frame)}})
                  for k, frame in enumerate(frames)]
    still = {"mode": "immediate", "frame": {"duration": 0, "redraw": True}, "transition": {"duration": 0}}
    playing = {"mode": "immediate", "fromcurrent": True, "frame": {"duration": 150, "redraw": True},
               "transition": {"duration": 0}}
    fig.update_layout(
        title={"text": heading(frames[0])}, height=700, margin={"l": 10, "r": 10, "t": 90, "b": 140},
        legend={"x": 0.99, "y": 0.99, "xanchor": "right"},
        sliders=[{"active": 0, "currentvalue": {"prefix": "t = "}, "pad": {"t": 40}, "x": 0.14, "len": 0.86,
                  "steps": [{"label": f"{f.time:.3g}", "method": "animate", "args": [[str(k)], still]}
                            for k, f in enumerate(frames)]}],
        updatemenus=[{"type": "buttons", "direction": "left", "x": 0.0, "y": 0.0, "xanchor": "left", "yanchor": "top",
                      "pad": {"t": 75},
                      "buttons": [{"label": "▶", "method": "animate", "args": [None, playing]},
                                  {"label": "❚❚", "method": "animate", "args": [[None], still]}]}])
    if note:
        fig.add_annotation(text=note, showarrow=False, xref="paper", yref="paper", x=0.0, y=1.09, xanchor="left",
                           font={"color": "#b22222"})
    return fig
