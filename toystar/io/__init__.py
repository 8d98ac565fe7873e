"""Files in and out: HDF5 snapshots, particle files, diagnostics.csv, the source digest and
the rules for writing in an output folder."""
