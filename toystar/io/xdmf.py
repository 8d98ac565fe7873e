"""XDMF sidecars: the small XML files beside a run's HDF5 snapshots through which
ParaView and VisIt open them as they are, as SWIFT writes them (its src/xmf.c).

Each snapshot is one XDMF grid of N points (Polyvertex topology): the geometry is
/PartType0/Coordinates (in the box, as every SWIFT reader sees them), and every
other dataset of /PartType0 (the soft links with SWIFT's names left out) is point
data under its dataset's name: Velocities and Acceleration as vectors; Density,
Pressure, SmoothingLength, ParticleIDs ... as scalars. The grid's time is the
snapshot's Header/Time, written so that it reads back as the same float64. Files are
named relative to the sidecar, so a run's folder may be moved or copied whole.

A run writes two sidecars (simulation/run.py, final_outputs.py):

* ``snapshot.xmf``, the whole run as one time series (a temporal collection): each
  snapshot_NNNN.hdf5 in order, then final.hdf5 where its time differs from the last
  numbered snapshot's (it usually repeats that one: a snapshot falls on t_end). It is
  written again after each snapshot, so it also opens a run that is still going.
* ``final.xmf``, final.hdf5 alone (a series of one, so that its time shows).
"""

from dataclasses import dataclass
from functools import cached_property
from xml.sax.saxutils import quoteattr

import h5py

SERIES = "snapshot.xmf"  # SWIFT's name: the snapshots' base name with .xmf
FINAL = "final.xmf"

_HEAD = ('<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n'
         '<Xdmf xmlns:xi="http://www.w3.org/2003/XInclude" Version="2.1">\n<Domain>\n')
_TAIL = "</Domain>\n</Xdmf>\n"
# XDMF's number types of numpy's dtype kinds
_NUMBER_TYPES = {"f": "Float", "i": "Int", "u": "UInt"}


@dataclass(frozen=True)
class Entry:
    """One snapshot as its sidecar describes it: its file's name, its time, and its
    /PartType0 datasets as (name, numpy dtype string, shape), sorted by name."""

    file: str
    time: float
    arrays: tuple

    @classmethod
    def of(cls, file, time, arrays):
        return cls(file, float(time), tuple(sorted((name, str(dtype), tuple(shape)) for name, dtype, shape in arrays)))

    @cached_property
    def grid(self):
        """The entry's XDMF grid, made once: the series is written again after every
        snapshot."""
        return _grid(self)


def entry_of_file(path):
    """The Entry of a snapshot on disk (its headers only: no particle data is read)."""
    with h5py.File(path, "r") as f:
        particles = f["PartType0"]
        arrays = [(name, particles[name].dtype.str, particles[name].shape) for name in particles
                  if isinstance(particles.get(name, getlink=True), h5py.HardLink)]
        return Entry.of(path.name, f["Header"].attrs["Time"][0], arrays)


def _data_item(entry, name, dtype, shape):
    kind, size = dtype.lstrip("<>=|")[0], int(dtype.lstrip("<>=|")[1:])
    dimensions = " ".join(str(d) for d in shape)
    return (f'<DataItem Dimensions="{dimensions}" NumberType="{_NUMBER_TYPES[kind]}" Precision="{size}" '
            f'Format="HDF">{entry.file}:/PartType0/{name}</DataItem>')


def _grid(entry):
    arrays = {name: (dtype, shape) for name, dtype, shape in entry.arrays}
    n = arrays["Coordinates"][1][0]
    lines = [f"<Grid Name={quoteattr(entry.file.rsplit('.', 1)[0])} GridType=\"Uniform\">",
             f'<Time Value="{entry.time!r}"/>',
             f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>',
             '<Geometry GeometryType="XYZ">', _data_item(entry, "Coordinates", *arrays["Coordinates"]),
             "</Geometry>"]
    for name, (dtype, shape) in arrays.items():
        if name == "Coordinates" or dtype.lstrip("<>=|")[0] not in _NUMBER_TYPES or len(shape) not in (1, 2):
            continue
        kind = "Scalar" if len(shape) == 1 else "Vector"
        lines += [f'<Attribute Name={quoteattr(name)} AttributeType="{kind}" Center="Node">',
                  _data_item(entry, name, dtype, shape), "</Attribute>"]
    lines.append("</Grid>")
    return "\n".join(lines) + "\n"


def series_text(entries):
    """A sidecar: the entries (in time order) as one temporal collection; final.xmf's
    holds one (a grid alone would have no time in ParaView)."""
    return (_HEAD + '<Grid Name="TimeSeries" GridType="Collection" CollectionType="Temporal">\n'
            + "".join(e.grid for e in entries) + "</Grid>\n" + _TAIL)


def with_final(entries, final):
    """The series with final.hdf5: appended where its time differs from the last
    numbered snapshot's."""
    if final is None or (entries and entries[-1].time == final.time):
        return list(entries)
    return [*entries, final]
