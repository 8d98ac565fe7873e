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
  /Toystar     attributes step, time; datasets a resumed run needs (RestartData/*)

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

from toystar import __version__
from toystar.errors import InputError
from toystar.io.particles import atomic_write
from toystar.io.source import source_digest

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


def _box_size(state, h):
    extent = float(np.max(np.abs(state.x))) if state.n else 0.0
    box = 2.0 * (extent + (h or 0.0))
    return box if box > 0 else 1.0


def _write_header(header, state, h):
    """The standard GADGET Header attributes (see the module docstring)."""
    counts = np.array([state.n, 0, 0, 0, 0, 0], dtype=np.uint64)
    header.attrs["NumPart_ThisFile"] = counts.astype(np.int32)
    header.attrs["NumPart_Total"] = (counts & 0xFFFFFFFF).astype(np.uint32)
    header.attrs["NumPart_Total_HighWord"] = (counts >> 32).astype(np.uint32)
    header.attrs["MassTable"] = np.zeros(6)
    header.attrs["Time"] = float(state.t)
    header.attrs["Redshift"] = 0.0
    header.attrs["BoxSize"] = _box_size(state, h)
    header.attrs["NumFilesPerSnapshot"] = 1
    header.attrs["Omega0"] = 0.0
    header.attrs["OmegaLambda"] = 0.0
    header.attrs["HubbleParam"] = 1.0
    for flag in ("Sfr", "Cooling", "StellarAge", "Metals", "Feedback", "Entropy_ICs"):
        header.attrs[f"Flag_{flag}"] = 0
    header.attrs["Flag_DoublePrecision"] = 1
    header.attrs["Dimension"] = 3


def _write_parameters(params, scene, scene_text, lam):
    flat = _flatten("", {k: v for k, v in scene.raw.items()}, {})
    flat.update(_flatten("resolved", {"star": scene.star, "time": scene.time,
                                      "output": scene.output, "initial": scene.initial,
                                      "effects": scene.effects}, {}))
    for key, value in flat.items():
        params.attrs[key] = value
    params.attrs["lambda"] = lam if lam is not None else np.nan
    params.attrs["gamma"] = scene.gamma
    params.attrs["scene_toml"] = scene_text
    params.attrs["scene_source"] = scene.source
    params.attrs["code_version"] = f"toystar {__version__}"
    params.attrs["code_source_sha256"] = source_digest()


def _write_file(f, template, arrays, attributes):
    """One snapshot into the open h5py file f: the shared groups copied from the
    template, `arrays` {dataset path: array} and `attributes` {(group, name): value}."""
    for group in ("Header", "Units", "Parameters"):
        template.copy(template[group], f, group)
    for path, values in arrays.items():
        f[path] = values
    for (group, name), value in attributes.items():
        f.require_group(group).attrs[name] = value


def _raw(value):
    """The bytes of an array (or numpy scalar) as HDF5 stores them: C order, native."""
    return memoryview(np.ascontiguousarray(value)).cast("B")


class _FileImage:
    """A snapshot file's layout, into which each snapshot's values are written.

    Snapshots of one run differ only in their data and in four scalar attributes (the
    Header's Time and BoxSize, the step and time of /Toystar): the file's layout is
    the same. So the file is written with h5py once, into memory, with a marker value
    in each attribute. The byte offsets of every dataset (contiguous, as h5py writes a
    dataset without chunking) and of every marker are read off, and the bytes between
    them kept (~20 KB: headers, metadata, the Parameters); a snapshot is then written
    as those bytes with its own values in between: 0.6 ms at N = 1000, against 3.5 ms
    for h5py (0.2 ms per dataset and 0.9 ms per file).

    ``make`` checks the result: each marker occurs once, and the first snapshot's
    bytes, opened with h5py, give back its values exactly. Where that fails (an HDF5
    build whose headers carry checksums, say) it returns None and the writer uses h5py
    for every snapshot.
    """

    def __init__(self, gaps, keys, signature):
        # the file is gaps[0], the value of keys[0], gaps[1], ..., gaps[-1]
        self.gaps, self.keys, self.signature = gaps, keys, signature

    @staticmethod
    def signature_of(values):
        """What must match for a layout to serve: every value's name, dtype and shape."""
        return tuple((k, np.asarray(v).dtype.str, np.shape(v)) for k, v in values.items())

    @staticmethod
    def marker(k, dtype):
        """The k-th marker of a dtype: a value no snapshot holds."""
        if np.dtype(dtype).kind == "f":
            return np.array(-(k + 1) * 2.718281828459045e-301, dtype=dtype)
        return np.array(-0x5A17C0DE5EED0000 - k, dtype=dtype)

    @classmethod
    def make(cls, template, arrays, attributes):
        """The layout of snapshots of `arrays` {dataset path: array} and `attributes`
        {(group, name): numpy scalar}, or None."""
        markers = {key: cls.marker(k, np.asarray(value).dtype) for k, (key, value) in enumerate(attributes.items())}
        buffer = io.BytesIO()
        with h5py.File(buffer, "w") as f:
            _write_file(f, template, arrays, markers)
        image = buffer.getvalue()
        with h5py.File(io.BytesIO(image), "r") as f:
            regions = [(f[k].id.get_offset(), k) for k in arrays]
        if any(offset is None for offset, _ in regions):
            return None
        for key, marker in markers.items():
            if image.count(marker.tobytes()) != 1:
                return None
            regions.append((image.index(marker.tobytes()), key))
        regions.sort(key=lambda region: region[0])
        values = {**arrays, **attributes}
        gaps, done = [], 0
        for offset, key in regions:
            gaps.append(image[done:offset])
            done = offset + _raw(values[key]).nbytes
        gaps.append(image[done:])
        made = cls(gaps, [key for _, key in regions], cls.signature_of(values))
        return made if made._reads_back(values) else None

    def write(self, stream, values):
        """The snapshot of `values` ({dataset path: array, (group, name): scalar})."""
        for gap, key in zip(self.gaps, self.keys, strict=False):
            stream.write(gap)
            stream.write(_raw(values[key]))
        stream.write(self.gaps[-1])

    def _reads_back(self, values):
        buffer = io.BytesIO()
        self.write(buffer, values)
        try:
            with h5py.File(io.BytesIO(buffer.getvalue()), "r") as f:
                return all(np.array_equal(f[k][()] if isinstance(k, str) else f[k[0]].attrs[k[1]], v)
                           for k, v in values.items())
        except (OSError, KeyError):
            return False


class SnapshotWriter:
    """Writes the snapshots of one run. The groups every snapshot shares (Header,
    Units, Parameters: some 70 attributes) are built once in an in-memory HDF5 file;
    the first snapshot is written from it with h5py into memory, and every snapshot
    (the first too) as that file's bytes with its own values in place (_FileImage)."""

    def __init__(self, scene, scene_text, lam, h):
        """lam: lambda of the linear gravity, h: the kernel's support (None where the
        scene has none)."""
        self.scene, self.scene_text, self.lam, self.h = scene, scene_text, lam, h
        self._template = None
        self._image = None  # a _FileImage, or False where h5py writes every snapshot

    def _shared(self, state):
        if self._template is None or self._template["Header"].attrs["NumPart_ThisFile"][0] != state.n:
            self._template = h5py.File(io.BytesIO(), "w")
            _write_header(self._template.create_group("Header"), state, self.h)
            units = self._template.create_group("Units")
            for name in UNIT_NAMES:
                units.attrs[name] = 1.0
            _write_parameters(self._template.create_group("Parameters"), self.scene, self.scene_text,
                              self.lam)
        return self._template

    def write(self, path, state, fields, restart):
        """Write `state` to `path` atomically, with `fields` {PartType0 dataset name: (N,)
        array} (the effects' snapshot_fields) and `restart` {name: array} (what a resumed
        run needs)."""
        arrays = {f"PartType0/{name}": np.asarray(values) for name, values in
                  {"Coordinates": state.x, "Velocities": state.v, "Acceleration": state.a,
                   "Masses": state.m, "ParticleIDs": state.ids, **fields}.items()}
        arrays.update({f"Toystar/RestartData/{key}": np.asarray(value) for key, value in restart.items()})
        attributes = {("Header", "Time"): np.float64(state.t),
                      ("Header", "BoxSize"): np.float64(_box_size(state, self.h)),
                      ("Toystar", "step"): np.int64(state.step), ("Toystar", "time"): np.float64(state.t)}
        template = self._shared(state)
        values = {**arrays, **attributes}
        image = self._image
        if image is None or (image and image.signature != _FileImage.signature_of(values)):
            image = self._image = _FileImage.make(template, arrays, attributes) or False
        with atomic_write(path) as tmp:
            if image:
                with open(tmp, "wb") as stream:
                    image.write(stream, values)
            else:
                with h5py.File(tmp, "w") as f:
                    _write_file(f, template, arrays, attributes)


@dataclass
class Snapshot:
    """A snapshot in memory: ``data`` maps PartType0 dataset names to arrays,
    ``header`` the Header attributes, ``params`` the Parameters attributes."""

    path: str
    time: float
    step: int
    data: dict
    params: dict
    restart: dict = field(default_factory=dict)
    header: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.data[name]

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
            restart = ({k: v[()] for k, v in toy["RestartData"].items()}
                       if toy is not None and "RestartData" in toy else {})
            time = float(header["Time"])
    except FileNotFoundError:
        raise InputError(f"{path}: snapshot not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a snapshot") from None
    except (OSError, KeyError) as exc:
        raise InputError(f"{path}: not a readable toystar/GADGET snapshot ({exc})") from None
    return Snapshot(str(path), time, step, data, params, restart, header)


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
