"""``diagnostics.csv``: one row per recorded step (time, step, the energies, centre of
mass, momentum, largest density, outer and mass-weighted rms radius, the second-moment
tensor Ixx Iyy Izz Ixy Ixz Iyz per unit mass and the angular momentum Lx Ly Lz, both
about the centre of mass), a header line of column names.

One writer (:class:`DiagnosticsFile`) and one reader (:func:`read_rows`, with
:func:`read_columns` for the figures) serve the run, its resume, the figures and the
study.
"""

import numpy as np

from toystar.errors import InputError
from toystar.io.particles import atomic_write

NAME = "diagnostics.csv"


def _line(row, keys):
    return ",".join(repr(row[k]) if isinstance(row[k], int) else f"{row[k]:.12g}" for k in keys) + "\n"


class DiagnosticsFile:
    """The rows of a run and the file they go to. ``rows`` holds them all; ``write()``
    writes the file whole (atomically) the first time and then appends the rows added
    since (rewriting it at every snapshot would cost O(rows x snapshots))."""

    def __init__(self, path):
        self.path = path
        self.rows = []
        self._written = 0  # rows already in the file

    def append(self, row):
        self.rows.append(row)

    def take_back(self, upto_step):
        """The rows of an existing file up to a step (a resumed run continues them); the
        next write rewrites the file."""
        if self.path.exists():
            self.rows = [row for row in read_rows(self.path) if row["step"] <= upto_step]
        self._written = 0

    def write(self):
        keys = list(self.rows[0])
        if self._written == 0 or not self.path.exists():
            with atomic_write(self.path) as tmp:
                tmp.write_text(",".join(keys) + "\n" + "".join(_line(row, keys) for row in self.rows))
        else:
            with open(self.path, "a") as f:
                f.write("".join(_line(row, keys) for row in self.rows[self._written:]))
        self._written = len(self.rows)


def read_rows(path):
    """The rows of a diagnostics file as dicts ('step' an int, every other column a
    float). A line cut short by a killed run is skipped; a file that is not a
    diagnostics table is a one-line InputError naming it."""
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the diagnostics table ({exc})") from None
    keys = lines[0].split(",") if lines else []
    if "t" not in keys or "step" not in keys:
        raise InputError(f"{path}: not a toystar diagnostics table (no columns 't' and 'step')")
    rows = []
    for line in lines[1:]:
        try:
            rows.append({k: int(v) if k == "step" else float(v)
                         for k, v in zip(keys, line.split(","), strict=True)})
        except ValueError:
            continue
    return rows


# the columns every run writes (the energies besides E_total depend on its effects)
COLUMNS = ("t", "step", "E_kinetic", "E_total", "com_x", "com_y", "com_z", "p_x", "p_y", "p_z", "rho_max", "r_outer")


def read_columns(path):
    """The diagnostics file as {column: array}, with every column of COLUMNS (the figures
    draw them all)."""
    rows = read_rows(path)
    if not rows:
        raise InputError(f"{path}: the diagnostics table has no rows")
    missing = [key for key in COLUMNS if key not in rows[0]]
    if missing:
        raise InputError(f"{path}: not a toystar diagnostics table (no column {missing[0]!r})")
    return {key: np.array([row[key] for row in rows]) for key in rows[0]}
