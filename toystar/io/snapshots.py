"""HDF5 snapshots in SWIFT's layout: swiftsimio, yt and pynbody open them as they are.

Layout of every ``snapshot_NNNN.hdf5`` and ``final.hdf5`` (what each reader needs:
docs/snapshots.md):

  /Header      Code = "SWIFT"; NumPart_ThisFile, NumPart_Total, NumPart_Total_HighWord (all
               particles are gas, type 0); BoxSize (3,); Time, Redshift = 0, Scale-factor = 1,
               Dimension = 3, NumFilesPerSnapshot = 1 as 1-element arrays; MassTable (zeros),
               Omega0 = OmegaLambda = 0, HubbleParam = 1, the GADGET Flag_* (0: InternalEnergy
               holds u), Flag_DoublePrecision = 1
  /Units, /InternalCodeUnits   the five "Unit ... in cgs (U_x)", all [1.0]: toystar is
               dimensionless, and the readers show its numbers as cm, g, s
  /Cosmology ("Cosmological run" = [0]), /Policy, /HydroScheme (the kernel, its SWIFT
               gamma = H/h, the smoothing-length convention), /SubgridScheme
  /PartType0   Coordinates (in the box: see below), Velocities, Acceleration (N, 3);
               Masses, ParticleIDs; with pressure Density, Pressure, SoundSpeed,
               InternalEnergy, SmoothingLength (toystar's H) and SmoothingLengths (SWIFT's
               h = H/gamma); soft links with SWIFT's names (Densities, Pressures,
               SoundSpeeds, InternalEnergies, Accelerations). Every dataset carries its
               "U_M exponent", ..., "U_T exponent".
  /Parameters  every scene parameter as "section/key" (effects as "effects/name/key";
               "resolved/..." with the defaults filled in), lambda (G for self-gravity),
               gamma, InitialConditions:periodic = "0", the scene TOML text, the code
               version and its source digest
  /Toystar     attributes step, time; Coordinates in toystar's own frame, bit for bit;
               what a resumed run needs (RestartData: arrays as datasets, single numbers
               as its attributes)

Conventions a reader must know:

* Coordinates lie in [0, BoxSize)^3 with toystar's origin (the centre of the linear
  gravity) at BoxSize/2. The box is the run's: fixed at the first snapshot (4 times
  what the particles and two support radii need, rounded up to a power of two), the
  same in every snapshot of the run and of its resumed parts. A particle that later
  leaves it is written where it is (the run is not periodic).
* toystar's H (SmoothingLength) is the kernel's support radius (W = 0 beyond H).
  SmoothingLengths is SWIFT's h = H/gamma (gamma = 1.825742 for the cubic spline), which
  swiftsimio's images and pynbody's smooth read. yt's SWIFT frontend takes its
  smoothing_length field from SmoothingLength, i.e. H, as its cubic spline's support:
  yt's projections use toystar's kernel exactly. pynbody's cubic spline has support
  2 smooth: for toystar's kernel set its smooth to H/2.

Numpy: ``snap = load_snapshot("output/final.hdf5")``, then ``snap["Coordinates"]`` (in
toystar's frame), ``snap["Density"]``, ``snap.time``, ``snap.params["lambda"]``,
``snap.star``, ``snap.box_size``. Files in the older centred layout (no Header Code)
read as they are.
"""

import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from toystar.errors import InputError
from toystar.io.particles import atomic_write
from toystar.io.source import source_digest
from toystar.physics.smoothing_kernels import BY_NAME
from toystar.version import __version__

UNIT_NAMES = ("Unit mass in cgs (U_M)", "Unit length in cgs (U_L)", "Unit time in cgs (U_t)",
              "Unit current in cgs (U_I)", "Unit temperature in cgs (U_T)")
# the exponents of (M, L, t, I, T) of each PartType0 dataset, which swiftsimio reads
# as the field's units (without them it returns the field as None)
EXPONENTS = {"Coordinates": (0, 1, 0), "Velocities": (0, 1, -1), "Acceleration": (0, 1, -2),
             "Masses": (1, 0, 0), "ParticleIDs": (0, 0, 0), "Density": (1, -3, 0),
             "Pressure": (1, -1, -2), "SoundSpeed": (0, 1, -1), "InternalEnergy": (0, 2, -2),
             "SmoothingLength": (0, 1, 0), "SmoothingLengths": (0, 1, 0), "Omega": (0, 0, 0)}
# SWIFT's names for toystar's datasets (soft links: pynbody maps only these)
SWIFT_NAMES = {"Densities": "Density", "Pressures": "Pressure", "SoundSpeeds": "SoundSpeed",
               "InternalEnergies": "InternalEnergy", "Accelerations": "Acceleration"}
# the dataset of each per-particle quantity the effects compute, by the one name the
# code gives it (state.fields, Effect.snapshot_fields, Effect.provides): the snapshot's
# names are mapped here alone
DATASET_NAMES = {"density": "Density", "pressure": "Pressure", "sound_speed": "SoundSpeed",
                 "internal_energy": "InternalEnergy", "smoothing_length": "SmoothingLength", "omega": "Omega"}
# SWIFT's kernel gamma = H / h (support radius over SWIFT's smoothing length): each
# kernel's own (physics/smoothing_kernels)
KERNEL_GAMMA = {name: kernel.gamma for name, kernel in BY_NAME.items()}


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
        elif isinstance(value, int) and not -2 ** 63 <= value < 2 ** 63:  # a TOML integer beyond int64 (R = 10**30)
            out[name] = float(value)
        else:
            out[name] = value
    return out


def box_size_for(state):
    """The edge L of the run's box [0, L)^3, centred on toystar's origin: twice what the
    first state needs for every particle and two support radii around it (room for the
    star to expand, and for swiftsimio's periodic projections not to wrap), rounded up
    to a power of two. Fixed for the whole run, so the star does not jump between
    snapshots."""
    extent = float(np.max(np.abs(state.x))) if state.n else 0.0
    reach = extent + (2.0 * float(np.max(state.h)) if state.h is not None and state.n else 0.0)
    need = 4.0 * reach
    return float(2.0 ** np.ceil(np.log2(need))) if need > 0 and np.isfinite(need) else 1.0


def _write_header_constants(header):
    """The Header attributes that are the same in every snapshot (see the module docstring)."""
    header.attrs["Code"] = np.bytes_("SWIFT")  # yt and pynbody pick their SWIFT readers (a str crashes yt)
    header.attrs["MassTable"] = np.zeros(6)
    header.attrs["Redshift"] = np.array([0.0])  # SWIFT: 1-element arrays (swiftsimio indexes them)
    header.attrs["Scale-factor"] = np.array([1.0])
    header.attrs["NumFilesPerSnapshot"] = np.array([1], dtype=np.int32)
    header.attrs["Omega0"] = 0.0
    header.attrs["OmegaLambda"] = 0.0
    header.attrs["HubbleParam"] = 1.0
    for flag in ("Sfr", "Cooling", "StellarAge", "Metals", "Feedback", "Entropy_ICs"):
        header.attrs[f"Flag_{flag}"] = 0
    header.attrs["Flag_DoublePrecision"] = 1
    header.attrs["Dimension"] = np.array([3], dtype=np.int32)


def _write_swift_groups(f, scene):
    """The groups SWIFT's readers look for: units (all 1: toystar is dimensionless, so
    readers show its numbers as cm, g, s), no cosmology, and the kernel convention."""
    for name in ("Units", "InternalCodeUnits"):
        units = f.create_group(name)
        for unit in UNIT_NAMES:  # exactly these five, each a 1-element array (swiftsimio)
            units.attrs[unit] = np.array([1.0])
    f.create_group("Cosmology").attrs["Cosmological run"] = np.array([0], dtype=np.int32)
    f.create_group("Policy").attrs["cosmological integration"] = np.int32(0)
    hydro = f.create_group("HydroScheme")
    kernel = scene.effects.get("pressure", {}).get("kernel")
    if kernel is not None:
        hydro.attrs["Kernel function"] = np.bytes_(kernel)
        hydro.attrs["Kernel gamma"] = np.array([KERNEL_GAMMA[kernel]])
        hydro.attrs["Smoothing length convention"] = np.bytes_(
            "SmoothingLengths = H / (Kernel gamma), SWIFT's h; SmoothingLength = H, toystar's kernel "
            "support radius (W = 0 beyond H)")
    f.create_group("SubgridScheme")


def _write_header_of_run(header, n, box):
    """The Header attributes that are the same in every snapshot of one run: the
    particle counts and the box."""
    counts = np.array([n, 0, 0, 0, 0, 0], dtype=np.uint64)
    _attribute(header, "NumPart_ThisFile", counts.astype(np.int32))
    _attribute(header, "NumPart_Total", (counts & 0xFFFFFFFF).astype(np.uint32))
    _attribute(header, "NumPart_Total_HighWord", (counts >> 32).astype(np.uint32))
    _attribute(header, "BoxSize", np.full(3, box))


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
    params.attrs["InitialConditions:periodic"] = np.bytes_("0")
    params.attrs["scene_toml"] = scene_text
    # a file name is bytes: those that are not UTF-8 (os.fsdecode's surrogates) as \xNN
    params.attrs["scene_source"] = os.fsencode(scene.source).decode("utf-8", "backslashreplace")
    params.attrs["code_version"] = f"toystar {__version__}"
    params.attrs["code_source_sha256"] = source_digest()


def _dataset(group, name, values, exponents=None):
    """group[name] = values, through h5py's low-level calls: the same contiguous dataset
    h5py's ``group[name] = values`` makes, with a fraction of its Python overhead (a
    snapshot holds 15 of them)."""
    values = np.asarray(values)
    values = values if values.flags.c_contiguous else values.copy()  # (ascontiguousarray makes 0-d 1-d)
    space = h5py.h5s.create_simple(values.shape) if values.ndim else h5py.h5s.create(h5py.h5s.SCALAR)
    dataset = h5py.h5d.create(group.id, name.encode(), h5py.h5t.py_create(values.dtype), space, dcpl=_NO_TIMES)
    dataset.write(h5py.h5s.ALL, h5py.h5s.ALL, values)
    if exponents is not None:
        for unit, power in zip(("U_M", "U_L", "U_t", "U_I", "U_T"), (*exponents, 0, 0)):
            _attribute(dataset, f"{unit} exponent", np.array([float(power)]))


def _attribute(obj, name, value):
    """obj.attrs[name] = value through h5py's low-level calls (as _dataset)."""
    value = np.asarray(value)
    space = h5py.h5s.create_simple(value.shape) if value.ndim else h5py.h5s.create(h5py.h5s.SCALAR)
    loc = obj if isinstance(obj, h5py.h5d.DatasetID) else obj.id
    h5py.h5a.create(loc, name.encode(), h5py.h5t.py_create(value.dtype), space).write(
        value if value.flags.c_contiguous else value.copy())


# no modification times in the datasets' headers, as h5py's own writes: a resumed run's
# files are then identical to the uninterrupted run's, byte for byte
_NO_TIMES = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
_NO_TIMES.set_obj_track_times(False)


class SnapshotWriter:
    """Writes the snapshots of one run with h5py. What is the same in every snapshot of
    the run (the Header's constants, Units, Parameters: some 70 attributes) is built
    once in an in-memory HDF5 file and copied into each snapshot; everything that
    depends on the state (the Header's time, the particles, the restart data) is
    written afresh each time. Each file is assembled in memory (h5py's core driver)
    and written out in one go, then renamed into place.

    Every snapshot of a run has the same layout (the same datasets and attributes, of
    the same shapes), and so the same bytes but for the values that depend on the
    state. The first snapshot of a layout is also built once more in memory with a
    distinct random value in each of those places, which gives where in the file each
    value lies; every later snapshot of that layout is the file's image with the new
    values written in place, without HDF5 (tests/test_output_tools.py checks that the
    files are identical, byte for byte, to files HDF5 writes). That is possible because
    h5py writes HDF5's oldest format, whose headers carry no checksums; a layout where
    some place is not found exactly once is written by HDF5 every time."""

    def __init__(self, scene, scene_text, attributes):
        """attributes: what the effects say of the run ({"lambda": .., "G": .., "h": ..})."""
        self._template = h5py.File(io.BytesIO(), "w")
        _write_header_constants(self._template.create_group("Header"))
        _write_swift_groups(self._template, scene)
        _write_parameters(self._template.create_group("Parameters"), scene, scene_text, attributes)
        kernel = scene.effects.get("pressure", {}).get("kernel")
        self._gamma = KERNEL_GAMMA[kernel] if kernel is not None else None
        self.box_size = None  # set from the first state written (a resumed run brings its own)
        self._images = {}  # layout -> (image bytes, {place: byte offset}) or None

    def _contents(self, state, fields, restart):
        """({HDF5 path: array} of the datasets, {HDF5 path: array} of the attributes) that
        depend on the state, in the order they are written."""
        box = self.box_size
        # the star at the centre of the box [0, L)^3, as SWIFT's readers expect
        datasets = {f"PartType0/{name}": np.asarray(values) for name, values in {
            "Coordinates": state.x + 0.5 * box, "Velocities": state.v, "Acceleration": state.a,
            "Masses": state.m, "ParticleIDs": state.ids,
            **{DATASET_NAMES.get(k, k): v for k, v in fields.items()}}.items()}
        if "smoothing_length" in fields and self._gamma is not None:
            datasets["PartType0/SmoothingLengths"] = np.asarray(fields["smoothing_length"]) / self._gamma
        # the positions in toystar's own frame, bit for bit (x + L/2 - L/2 is not x):
        # what toystar's readers and a resumed run use
        datasets["Toystar/Coordinates"] = state.x
        attributes = {"Header/Time": np.array([state.t]), "Toystar/step": np.int64(state.step),
                      "Toystar/time": np.float64(state.t)}
        for key, value in restart.items():
            value = np.asarray(value)
            if value.size == 1:  # a single number: an attribute is cheaper than a dataset
                attributes[f"Toystar/RestartData/{key}"] = value.reshape(())
            else:
                datasets[f"Toystar/RestartData/{key}"] = value
        return datasets, attributes

    def _assemble(self, f, n, datasets, attributes):
        """The whole snapshot into the open file f."""
        for group in self._template:
            self._template.copy(self._template[group], f, group)
        _write_header_of_run(f["Header"], n, self.box_size)
        for group in ("PartType0", "Toystar", "Toystar/RestartData"):
            f.create_group(group)
        for place, values in datasets.items():
            group, name = place.rsplit("/", 1)
            _dataset(f[group], name, values, EXPONENTS.get(name) if group == "PartType0" else None)
        particles = f["PartType0"]
        for alias, name in SWIFT_NAMES.items():
            if name in particles:
                particles[alias] = h5py.SoftLink(f"/PartType0/{name}")
        for place, value in attributes.items():
            group, name = place.rsplit("/", 1)
            _attribute(f[group], name, value)

    def _image(self, n, datasets, attributes):
        """(the image of a snapshot of this layout, {place: byte offset of its values}),
        or None when some place is not found exactly once."""
        rng = np.random.default_rng(20261216)
        marks = {place: np.frombuffer(rng.bytes(value.nbytes), value.dtype).reshape(value.shape)
                 for place, value in attributes.items()}
        f = h5py.File(f"toystar-image-{id(self)}.hdf5", "w", driver="core", backing_store=False)  # never on disk
        try:
            self._assemble(f, n, datasets, marks)
            offsets = {place: f[place].id.get_offset() for place in datasets}
            f.flush()
            image = bytes(f.id.get_file_image())
        finally:
            f.close()
        for place, mark in marks.items():
            at = image.find(mark.tobytes())
            if mark.nbytes < 8 or at < 0 or image.find(mark.tobytes(), at + 1) >= 0:
                return None
            offsets[place] = at
        if any(at is None for at in offsets.values()):  # storage not allocated (an empty dataset)
            return None
        return image, offsets

    def write(self, path, state, fields, restart):
        """Write `state` to `path` atomically, with `fields` {quantity: (N,) array} (the
        effects' snapshot_fields, by the code's names: DATASET_NAMES) and `restart` {name: array} (what a resumed
        run needs)."""
        if self.box_size is None:
            self.box_size = box_size_for(state)
        datasets, attributes = self._contents(state, fields, restart)
        layout = (state.n, self.box_size, *((place, v.dtype.str, v.shape) for place, v in datasets.items()),
                  *((place, v.dtype.str, v.shape) for place, v in attributes.items()))
        if layout not in self._images:
            self._images[layout] = self._image(state.n, datasets, attributes)
        found = self._images[layout]
        with atomic_write(path) as tmp:
            if found is None:
                with h5py.File(tmp, "w", driver="core", backing_store=True) as f:
                    self._assemble(f, state.n, datasets, attributes)
            else:
                image, offsets = found
                out = bytearray(image)
                for place, values in (*datasets.items(), *attributes.items()):
                    raw = np.ascontiguousarray(values).reshape(-1).view(np.uint8)
                    out[offsets[place]:offsets[place] + raw.shape[0]] = memoryview(raw)
                tmp.write_bytes(out)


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
    # where the origin of data["Coordinates"] lies relative to toystar's origin (centred())
    centre: tuple = (0.0, 0.0, 0.0)
    # the edge of the run's box [0, L)^3 (None for a file in the old, centred layout)
    box_size: float | None = None

    def __getitem__(self, name):
        return self.data[name]

    @property
    def fields(self):
        """{quantity: (N,) array} of the effects' fields in the file, by the code's names
        (DATASET_NAMES): what Effect.restore reads."""
        return {k: self.data[v] for k, v in DATASET_NAMES.items() if v in self.data}

    def centred(self):
        """The snapshot with positions relative to the particles' centre of mass (the
        star's centre, wherever it drifted): for radial profiles of any scene."""
        x, m = self.data["Coordinates"], self.data["Masses"]
        com = (m[:, None] * x).sum(axis=0) / m.sum() if m.size else np.zeros(3)
        data = {**self.data, "Coordinates": x - com}
        return Snapshot(self.path, self.time, self.step, data, self.params, self.restart,
                        tuple(float(c) for c in np.asarray(self.centre) + com), self.box_size)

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
        star = {k: self._number(f"resolved/star/{k}") for k in keys}
        if not all(math.isfinite(v) and v > 0 for v in star.values()):
            raise InputError(f"{self.path}: Parameters resolved/star holds {star}: not a star")
        return star

    def _number(self, key, default=None):
        """A Parameters attribute as a float; a crafted one (a string, an array) is an
        InputError naming the file."""
        value = self.params.get(key, default)
        try:
            return float(np.asarray(value).reshape(()))
        except (ValueError, TypeError) as exc:
            raise InputError(f"{self.path}: Parameters attribute {key} = {str(value)[:80]!r} is not a number "
                             f"({exc})") from None

    @property
    def lam(self):
        """lambda of the linear gravity, or None when the run had none."""
        lam = self._number("lambda", np.nan)
        return None if np.isnan(lam) else lam

    @property
    def profile(self):
        """The run's analytic equilibrium (physics.polytrope), or None: the toy star's for a
        linear gravity, the Lane-Emden star's for self-gravity."""
        from toystar.effects import equilibrium_profile

        star = self.star
        if star is None:
            return None
        attributes = {"lambda": self.lam}
        if "G" in self.params:
            attributes["G"] = self._number("G")
        return equilibrium_profile(star, {k: v for k, v in attributes.items() if v is not None})


def load_snapshot(path):
    """Read a toystar snapshot (SWIFT layout, or the older centred one; or any SWIFT/GADGET
    file with PartType0) into numpy, positions in toystar's frame."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            particles = f["PartType0"]
            # the SWIFT-named soft links repeat toystar's datasets: read each array once
            data = {k: particles[k][()] for k in particles
                    if not isinstance(particles.get(k, getlink=True), h5py.SoftLink)}
            header = dict(f["Header"].attrs)
            params = dict(f["Parameters"].attrs) if "Parameters" in f else {}
            toy = f.get("Toystar")
            step = int(toy.attrs["step"]) if toy is not None else 0
            saved = toy["RestartData"] if toy is not None and "RestartData" in toy else None
            restart = {} if saved is None else {**{k: v[()] for k, v in saved.items()}, **dict(saved.attrs)}
            time = float(np.ravel(header["Time"])[0])
            swift = np.ravel(header.get("Code", b""))[0] in (b"SWIFT", "SWIFT")
            box = float(np.ravel(header["BoxSize"])[0]) if swift else None
            if toy is not None and "Coordinates" in toy:  # toystar's own frame, bit for bit
                data["Coordinates"] = toy["Coordinates"][()]
            elif swift:  # a SWIFT-layout file toystar did not write: the box centre as origin
                data["Coordinates"] = data["Coordinates"] - 0.5 * box
    except FileNotFoundError:
        raise InputError(f"{path}: snapshot not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a snapshot") from None
    except (OSError, KeyError) as exc:
        raise InputError(f"{path}: not a readable toystar/SWIFT snapshot ({str(exc)[:200]})") from None
    except (ValueError, TypeError, IndexError, AttributeError) as exc:  # attributes of the wrong type or shape
        raise InputError(f"{path}: not a toystar/SWIFT snapshot: a malformed attribute or dataset "
                         f"({str(exc)[:200]})") from None
    _check_snapshot(path, time, step, data, box)
    return Snapshot(str(path), time, step, data, params, restart, box_size=box)


def _check_snapshot(path, time, step, data, box):
    """What every reader of a snapshot relies on: a finite time, a step >= 0, N particles
    with finite (N, 3) positions and velocities and N positive masses, a finite box."""
    def bad(what):
        raise InputError(f"{path}: not a usable snapshot: {what}")
    if not np.isfinite(time):
        bad(f"Time = {time}")
    if step < 0:
        bad(f"step = {step}")
    if box is not None and not (np.isfinite(box) and box > 0):
        bad(f"BoxSize = {box}")
    for name in ("Coordinates", "Velocities", "Masses"):
        if name not in data:
            bad(f"no PartType0/{name}")
    x, v, m = data["Coordinates"], data["Velocities"], data["Masses"]
    n = m.shape[0] if m.ndim == 1 else -1
    for name, values, shape in (("Coordinates", x, (n, 3)), ("Velocities", v, (n, 3)), ("Masses", m, (n,))):
        if values.shape != shape or values.dtype.kind not in "fiu":
            bad(f"PartType0/{name} has shape {values.shape} and type {values.dtype}, not {shape} numbers "
                f"(N = {n})")
        if not np.all(np.isfinite(values)):
            bad(f"PartType0/{name} holds NaN or Inf")
    if not np.all(m > 0):
        bad("PartType0/Masses holds a mass <= 0")
    for name, values in data.items():
        if values.ndim < 1 or values.shape[0] != n:
            bad(f"PartType0/{name} has shape {values.shape}, not N = {n} rows")
        if name in EXPONENTS and name not in ("Coordinates", "Velocities", "Acceleration") and values.shape != (n,):
            bad(f"PartType0/{name} has shape {values.shape}, not ({n},)")
