"""Writing a run's snapshots (SnapshotWriter): the layout is snapshot_layout's."""

import io
import os

import h5py
import numpy as np

from toystar.io.particles import atomic_write
from toystar.io.snapshot_layout import DATASET_NAMES, EXPONENTS, KERNEL_GAMMA, SWIFT_NAMES, UNIT_NAMES
from toystar.io.source import source_digest
from toystar.version import __version__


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
        run needs). Returns the /PartType0 datasets written, as (name, dtype string, shape): what the
        file's XDMF sidecar describes (io/xdmf.py)."""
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
        return [(place.split("/", 1)[1], v.dtype.str, v.shape) for place, v in datasets.items()
                if place.startswith("PartType0/")]

