"""HDF5 snapshots in the GADGET/SWIFT layout, readable by yt, swiftsimio, SPLASH
and plain h5py.

Layout:
  /Header        attributes NumPart_ThisFile, NumPart_Total, NumPart_Total_HighWord,
                 MassTable, Time, Redshift, BoxSize, NumFilesPerSnapshot, Omega0,
                 OmegaLambda, HubbleParam, Flag_* (all particles are gas, type 0)
  /PartType0     Coordinates, Velocities, Acceleration (N, 3); Masses, ParticleIDs;
                 Density, Pressure, SoundSpeed, InternalEnergy, SmoothingLength when
                 the scene has pressure
  /Parameters    attributes: every scene parameter as "section/key" (effects as
                 "effects/name/key"), lambda, the scene TOML text, the code version
  /Toystar       attributes step, time; datasets a resumed run needs (RestartData/*)

Load one with :func:`load_snapshot`:  ``snap = load_snapshot("output/final.hdf5")``,
then ``snap["Coordinates"]``, ``snap["Density"]``, ``snap.time``, ``snap.params``.
"""

from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from toystar import __version__
from toystar.errors import InputError
from toystar.particles import atomic_write

FIELD_NAMES = {"density": "Density", "pressure": "Pressure", "sound_speed": "SoundSpeed"}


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


def write_snapshot(path, state, scene, scene_text, extras):
    """Write `state` to `path` atomically. `extras` holds derived values the run knows:
    'lambda' (or None), 'h' (or None), 'internal_energy' (N,) or None, and
    'restart' {name: array}."""
    n = state.n
    with atomic_write(path) as tmp, h5py.File(tmp, "w") as f:
        header = f.create_group("Header")
        counts = np.array([n, 0, 0, 0, 0, 0], dtype=np.uint32)
        header.attrs["NumPart_ThisFile"] = counts
        header.attrs["NumPart_Total"] = counts
        header.attrs["NumPart_Total_HighWord"] = np.zeros(6, dtype=np.uint32)
        header.attrs["MassTable"] = np.zeros(6)
        header.attrs["Time"] = float(state.t)
        header.attrs["Redshift"] = 0.0
        extent = float(np.max(np.abs(state.x))) if n else 1.0
        header.attrs["BoxSize"] = 2.0 * extent if extent > 0 else 1.0
        header.attrs["NumFilesPerSnapshot"] = 1
        header.attrs["Omega0"] = 0.0
        header.attrs["OmegaLambda"] = 0.0
        header.attrs["HubbleParam"] = 1.0
        for flag in ("Sfr", "Cooling", "StellarAge", "Metals", "Feedback"):
            header.attrs[f"Flag_{flag}"] = 0
        header.attrs["Flag_DoublePrecision"] = 1
        header.attrs["Dimension"] = 3

        part = f.create_group("PartType0")
        part["Coordinates"] = state.x
        part["Velocities"] = state.v
        part["Acceleration"] = state.a
        part["Masses"] = state.m
        part["ParticleIDs"] = state.ids
        for key, name in FIELD_NAMES.items():
            if key in state.fields:
                part[name] = state.fields[key]
        if extras.get("internal_energy") is not None:
            part["InternalEnergy"] = extras["internal_energy"]
        if extras.get("h") is not None:
            part["SmoothingLength"] = np.full(n, extras["h"])

        params = f.create_group("Parameters")
        flat = _flatten("", {k: v for k, v in scene.raw.items()}, {})
        flat.update(_flatten("resolved", {"star": scene.star, "time": scene.time,
                                          "output": scene.output, "initial": scene.initial,
                                          "effects": scene.effects}, {}))
        for key, value in flat.items():
            params.attrs[key] = value
        params.attrs["lambda"] = extras["lambda"] if extras.get("lambda") is not None else np.nan
        params.attrs["gamma"] = scene.gamma
        params.attrs["scene_toml"] = scene_text
        params.attrs["scene_source"] = scene.source
        params.attrs["code_version"] = f"toystar {__version__}"

        toy = f.create_group("Toystar")
        toy.attrs["step"] = int(state.step)
        toy.attrs["time"] = float(state.t)
        restart = toy.create_group("RestartData")
        for key, value in extras.get("restart", {}).items():
            restart[key] = value


@dataclass
class Snapshot:
    """A snapshot in memory: ``data`` maps PartType0 dataset names to arrays."""

    path: str
    time: float
    step: int
    data: dict
    params: dict
    restart: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.data[name]

    def __contains__(self, name):
        return name in self.data


def load_snapshot(path):
    """Read a toystar snapshot (or any GADGET-layout file with PartType0) into numpy."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            data = {k: f["PartType0"][k][()] for k in f["PartType0"]}
            params = dict(f["Parameters"].attrs) if "Parameters" in f else {}
            toy = f.get("Toystar")
            step = int(toy.attrs["step"]) if toy is not None else 0
            restart = ({k: v[()] for k, v in toy["RestartData"].items()}
                       if toy is not None and "RestartData" in toy else {})
            time = float(f["Header"].attrs["Time"])
    except FileNotFoundError:
        raise InputError(f"{path}: snapshot not found") from None
    except (OSError, KeyError) as exc:
        raise InputError(f"{path}: not a readable toystar/GADGET snapshot ({exc})") from None
    return Snapshot(str(path), time, step, data, params, restart)
