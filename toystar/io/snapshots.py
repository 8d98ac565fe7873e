"""HDF5 snapshots in SWIFT's layout: swiftsimio, yt and pynbody open them as they are.

The names the rest of toystar uses; each concern is its own module: the layout the two
sides share (snapshot_layout: the datasets' names and units, DATASET_NAMES), writing
(snapshot_writer) and reading back (snapshot_reader).

Numpy: ``snap = load_snapshot("output/final.hdf5")``, then ``snap["Coordinates"]`` (in
toystar's frame), ``snap["Density"]``, ``snap.time``, ``snap.params["lambda"]``,
``snap.star``, ``snap.box_size``.
"""

from toystar.io.snapshot_reader import Snapshot, load_snapshot
from toystar.io.snapshot_writer import SnapshotWriter

__all__ = ["Snapshot", "SnapshotWriter", "load_snapshot"]
