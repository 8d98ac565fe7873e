"""Reading a snapshot back (load_snapshot), checking that a file is a usable one, and the
snapshot in memory (Snapshot). The layout is snapshot_layout's.

Numpy: ``snap = load_snapshot("output/final.hdf5")``, then ``snap["Coordinates"]`` (in
toystar's frame), ``snap["Density"]``, ``snap.time``, ``snap.params["lambda"]``,
``snap.star``, ``snap.box_size``. Files in the older centred layout (no Header Code)
read as they are.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from toystar.errors import InputError
from toystar.io.snapshot_layout import DATASET_NAMES, EXPONENTS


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
