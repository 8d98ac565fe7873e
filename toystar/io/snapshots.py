"""HDF5 snapshots in the GADGET/SWIFT layout, readable by yt and plain h5py.

Layout of every ``snapshot_NNNN.hdf5`` and ``final.hdf5``:

  /Header      the standard GADGET attributes: NumPart_ThisFile, NumPart_Total,
               NumPart_Total_HighWord (all particles are gas, type 0), MassTable (zeros:
               masses are per particle), Time, Redshift = 0, BoxSize, NumFilesPerSnapshot = 1,
               Omega0 = OmegaLambda = 0, HubbleParam = 1 (no cosmology), Flag_Sfr,
               Flag_Cooling, Flag_StellarAge, Flag_Metals, Flag_Feedback, Flag_Entropy_ICs
               (all 0: InternalEnergy holds u, not an entropy), Flag_DoublePrecision = 1,
               Dimension = 3
  /Units       SWIFT-style "Unit length in cgs (U_L)" ... all 1: toystar is dimensionless
  /PartType0   Coordinates, Velocities, Acceleration (N, 3); Masses, ParticleIDs;
               Density, Pressure, SoundSpeed, InternalEnergy, SmoothingLength when the
               scene has pressure (float64)
  /Parameters  attributes: every scene parameter as "section/key" (effects as
               "effects/name/key"; "resolved/..." with the defaults filled in), lambda,
               gamma, the scene TOML text, the code version and its source digest
  /Toystar     attributes step, time; what a resumed run needs (RestartData: arrays as
               datasets, single numbers as its attributes)

Conventions a reader must know:

* Coordinates are centred on the origin, the centre of the linear gravity, not on
  [0, BoxSize] as in a periodic GADGET box. BoxSize is the edge of the cube
  [-BoxSize/2, BoxSize/2]^3 centred on the origin that holds every particle and its
  kernel (2 (max |x_i| + h)); it changes from snapshot to snapshot.
* SmoothingLength is the kernel's support radius h (W = 0 beyond r = h): the
  convention of yt's SPH kernels, so yt's projections use the kernel toystar used.

Numpy: ``snap = load_snapshot("output/final.hdf5")``, then ``snap["Coordinates"]``,
``snap["Density"]``, ``snap.time``, ``snap.params["lambda"]``, ``snap.star``.

yt (gadget_hdf5 frontend): pass the centred box, and units in which yt's numbers are
toystar's (yt shows them as cm, g, s)::

    L = h5py.File(path)["Header"].attrs["BoxSize"]
    ds = yt.load(path, bounding_box=[[-L / 2, L / 2]] * 3,
                 unit_base={"length": (1.0, "cm"), "mass": (1.0, "g"),
                            "velocity": (1.0, "cm/s")})

or ``ds = toystar.io.snapshots.load_with_yt(path)``, which does exactly that. Then e.g.
``yt.ProjectionPlot(ds, "z", ("gas", "density")).save()``.
"""

import io
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from toystar.errors import InputError
from toystar.io.particles import atomic_write
from toystar.io.source import source_digest
from toystar.version import __version__

UNIT_NAMES = ("Unit length in cgs (U_L)", "Unit mass in cgs (U_M)", "Unit time in cgs (U_t)",
              "Unit current in cgs (U_I)", "Unit temperature in cgs (U_T)")


def _flatten(prefix, table, out):
    for key, value in table.items():
        name = f"{prefix}/{key}" if prefix else key
        if isinstance(value, dict):
            _flatten(name, value, out)
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for k, item in enumerate(value):
                _flatten(f"{name}/{k}", item, out)
        elif value is None:
            out[name] = "none"
        elif isinstance(value, (tuple, list)):
            out[name] = np.asarray(value, dtype=np.float64)
        else:
            out[name] = value
    return out


def _box_size(state):
    extent = float(np.max(np.abs(state.x))) if state.n else 0.0
    box = 2.0 * (extent + (float(np.max(state.h)) if state.h is not None and state.n else 0.0))
    return box if box > 0 else 1.0


def _write_header_constants(header):
    """The Header attributes that are the same in every snapshot (see the module docstring)."""
    header.attrs["MassTable"] = np.zeros(6)
    header.attrs["Redshift"] = 0.0
    header.attrs["NumFilesPerSnapshot"] = 1
    header.attrs["Omega0"] = 0.0
    header.attrs["OmegaLambda"] = 0.0
    header.attrs["HubbleParam"] = 1.0
    for flag in ("Sfr", "Cooling", "StellarAge", "Metals", "Feedback", "Entropy_ICs"):
        header.attrs[f"Flag_{flag}"] = 0
    header.attrs["Flag_DoublePrecision"] = 1
    header.attrs["Dimension"] = 3


def _write_header_of_state(header, state):
    """The Header attributes that describe this state: particle counts, time, box."""
    counts = np.array([state.n, 0, 0, 0, 0, 0], dtype=np.uint64)
    _attribute(header, "NumPart_ThisFile", counts.astype(np.int32))
    _attribute(header, "NumPart_Total", (counts & 0xFFFFFFFF).astype(np.uint32))
    _attribute(header, "NumPart_Total_HighWord", (counts >> 32).astype(np.uint32))
    _attribute(header, "Time", np.float64(state.t))
    _attribute(header, "BoxSize", np.float64(_box_size(state)))


def _write_parameters(params, scene, scene_text, attributes):
    flat = _flatten("", {k: v for k, v in scene.raw.items()}, {})
    flat.update(_flatten("resolved", {"star": scene.star, "time": scene.time,
                                      "output": scene.output, "initial": scene.initial,
                                      "effects": scene.effects}, {}))
    for key, value in flat.items():
        params.attrs[key] = value
    lam = attributes.get("lambda")
    params.attrs["lambda"] = lam if lam is not None else np.nan
    if "G" in attributes:  # a self-gravitating run
        params.attrs["G"] = attributes["G"]
    params.attrs["gamma"] = scene.gamma
    params.attrs["scene_toml"] = scene_text
    params.attrs["scene_source"] = scene.source
    params.attrs["code_version"] = f"toystar {__version__}"
    params.attrs["code_source_sha256"] = source_digest()


def _dataset(group, name, values):
    """group[name] = values, through h5py's low-level calls: the same contiguous dataset
    h5py's ``group[name] = values`` makes, with a fraction of its Python overhead (a
    snapshot holds 15 of them)."""
    values = np.asarray(values)
    values = values if values.flags.c_contiguous else values.copy()  # (ascontiguousarray makes 0-d 1-d)
    space = h5py.h5s.create_simple(values.shape) if values.ndim else h5py.h5s.create(h5py.h5s.SCALAR)
    h5py.h5d.create(group.id, name.encode(), h5py.h5t.py_create(values.dtype), space, dcpl=_NO_TIMES).write(
        h5py.h5s.ALL, h5py.h5s.ALL, values)


def _attribute(obj, name, value):
    """obj.attrs[name] = value through h5py's low-level calls (as _dataset)."""
    value = np.asarray(value)
    space = h5py.h5s.create_simple(value.shape) if value.ndim else h5py.h5s.create(h5py.h5s.SCALAR)
    h5py.h5a.create(obj.id, name.encode(), h5py.h5t.py_create(value.dtype), space).write(
        value if value.flags.c_contiguous else value.copy())


# no modification times in the datasets' headers, as h5py's own writes: a resumed run's
# files are then identical to the uninterrupted run's, byte for byte
_NO_TIMES = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
_NO_TIMES.set_obj_track_times(False)


class SnapshotWriter:
    """Writes the snapshots of one run with h5py. What is the same in every snapshot of
    the run (the Header's constants, Units, Parameters: some 70 attributes) is built
    once in an in-memory HDF5 file and copied into each snapshot; everything that
    depends on the state (the Header's counts, time and box, the particles, the restart
    data) is written afresh each time. Each file is assembled in memory (h5py's core
    driver) and written out in one go when it closes, then renamed into place."""

    def __init__(self, scene, scene_text, attributes):
        """attributes: what the effects say of the run ({"lambda": .., "G": .., "h": ..})."""
        self._template = h5py.File(io.BytesIO(), "w")
        _write_header_constants(self._template.create_group("Header"))
        units = self._template.create_group("Units")
        for name in UNIT_NAMES:
            units.attrs[name] = 1.0
        _write_parameters(self._template.create_group("Parameters"), scene, scene_text, attributes)

    def write(self, path, state, fields, restart):
        """Write `state` to `path` atomically, with `fields` {PartType0 dataset name: (N,)
        array} (the effects' snapshot_fields) and `restart` {name: array} (what a resumed
        run needs)."""
        with atomic_write(path) as tmp, h5py.File(tmp, "w", driver="core", backing_store=True) as f:
            for group in ("Header", "Units", "Parameters"):
                self._template.copy(self._template[group], f, group)
            _write_header_of_state(f["Header"], state)
            particles = f.create_group("PartType0")
            for name, values in {"Coordinates": state.x, "Velocities": state.v, "Acceleration": state.a,
                                 "Masses": state.m, "ParticleIDs": state.ids, **fields}.items():
                _dataset(particles, name, values)
            toy = f.create_group("Toystar")
            _attribute(toy, "step", np.int64(state.step))
            _attribute(toy, "time", np.float64(state.t))
            data = toy.create_group("RestartData")
            for key, value in restart.items():
                value = np.asarray(value)
                if value.size == 1:  # a single number: an attribute is cheaper than a dataset
                    _attribute(data, key, value.reshape(()))
                else:
                    _dataset(data, key, value)


@dataclass
class Snapshot:
    """A snapshot in memory: ``data`` maps PartType0 dataset names to arrays,
    ``params`` the Parameters attributes, ``restart`` what a resumed run needs."""

    path: str
    time: float
    step: int
    data: dict
    params: dict
    restart: dict = field(default_factory=dict)
    # where the origin of data["Coordinates"] lies in the file's coordinates (centred())
    centre: tuple = (0.0, 0.0, 0.0)

    def __getitem__(self, name):
        return self.data[name]

    def centred(self):
        """The snapshot with positions relative to the particles' centre of mass (the
        star's centre, wherever it drifted): for radial profiles of any scene."""
        x, m = self.data["Coordinates"], self.data["Masses"]
        com = (m[:, None] * x).sum(axis=0) / m.sum() if m.size else np.zeros(3)
        data = {**self.data, "Coordinates": x - com}
        return Snapshot(self.path, self.time, self.step, data, self.params, self.restart,
                        tuple(float(c) for c in np.asarray(self.centre) + com))

    @property
    def r(self):
        """Each particle's distance from the origin of the coordinates (N,)."""
        return np.sqrt(np.sum(self.data["Coordinates"] ** 2, axis=1))

    def __contains__(self, name):
        return name in self.data

    @property
    def star(self):
        """The [star] table of the run (R, M, n, K), or None for a file toystar did not write."""
        keys = ("R", "M", "n", "K")
        if not all(f"resolved/star/{k}" in self.params for k in keys):
            return None
        return {k: float(self.params[f"resolved/star/{k}"]) for k in keys}

    @property
    def lam(self):
        """lambda of the linear gravity, or None when the run had none."""
        lam = float(self.params.get("lambda", np.nan))
        return None if np.isnan(lam) else lam

    @property
    def profile(self):
        """The run's analytic equilibrium (physics.polytrope), or None: the toy star's for a
        linear gravity, the Lane-Emden star's for self-gravity."""
        from toystar.physics.polytrope import equilibrium_profile

        star = self.star
        if star is None:
            return None
        attributes = {"lambda": self.lam}
        if "G" in self.params:
            attributes["G"] = float(self.params["G"])
        return equilibrium_profile(star, {k: v for k, v in attributes.items() if v is not None})


def load_snapshot(path):
    """Read a toystar snapshot (or any GADGET-layout file with PartType0) into numpy."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            data = {k: f["PartType0"][k][()] for k in f["PartType0"]}
            header = dict(f["Header"].attrs)
            params = dict(f["Parameters"].attrs) if "Parameters" in f else {}
            toy = f.get("Toystar")
            step = int(toy.attrs["step"]) if toy is not None else 0
            saved = toy["RestartData"] if toy is not None and "RestartData" in toy else None
            restart = {} if saved is None else {**{k: v[()] for k, v in saved.items()}, **dict(saved.attrs)}
            time = float(header["Time"])
    except FileNotFoundError:
        raise InputError(f"{path}: snapshot not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a snapshot") from None
    except (OSError, KeyError) as exc:
        raise InputError(f"{path}: not a readable toystar/GADGET snapshot ({exc})") from None
    return Snapshot(str(path), time, step, data, params, restart)


def load_with_yt(path, **kwargs):
    """Open a toystar snapshot with yt (``pip install yt``): the gadget_hdf5 frontend,
    the centred bounding box and units in which yt's numbers are toystar's (see the
    module docstring). Extra keyword arguments go to ``yt.load``."""
    import yt

    with h5py.File(path, "r") as f:
        half = 0.5 * float(f["Header"].attrs["BoxSize"])
    kwargs.setdefault("bounding_box", [[-half, half]] * 3)
    kwargs.setdefault("unit_base", {"length": (1.0, "cm"), "mass": (1.0, "g"),
                                    "velocity": (1.0, "cm/s")})
    return yt.load(str(path), **kwargs)
