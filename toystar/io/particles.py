"""Plain-text particle files in the course's format: one particle a line,
``x y z vx vy vz m`` (the format of mk_ini.py's random_distribution.dat), optionally
followed by ``rho p`` (toystar's final.dat, which can seed a new run). Lines that
are blank or start with '#' are skipped.
"""

import math
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from toystar.errors import InputError

COLUMNS = "x y z vx vy vz m"
NAMES = COLUMNS.split() + ["rho", "p"]


@contextmanager
def atomic_write(path):
    """Yield a temporary path beside `path`; rename it onto `path` only when the
    block finishes, so a killed run never leaves a truncated file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def read_particles(path):
    """Read a particle file; return (x (N, 3), v (N, 3), m (N,)).

    Raises InputError naming the file and line for anything that is not a particle."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(f"{path}: particle file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a particle file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the particle file ({exc.__class__.__name__}: "
                         f"{getattr(exc, 'strerror', None) or exc})") from None
    rows = []
    ncols = None
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        if len(parts) not in (7, 9):
            raise InputError(f"{path}:{lineno}: expected 7 columns ({COLUMNS}) or 9 (with rho p), "
                             f"found {len(parts)}")
        if ncols is not None and len(parts) != ncols:
            raise InputError(f"{path}:{lineno}: {len(parts)} columns, but earlier lines have {ncols}")
        ncols = len(parts)
        values = []
        for name, field in zip(NAMES, parts):
            try:
                value = float(field)
            except ValueError:
                raise InputError(f"{path}:{lineno}: column {name}: not a number: {field!r}") from None
            if not math.isfinite(value):
                raise InputError(f"{path}:{lineno}: column {name}: {field} (NaN or Inf) is not allowed")
            values.append(value)
        if values[6] <= 0.0:
            raise InputError(f"{path}:{lineno}: column m: mass must be > 0, got {parts[6]}")
        rows.append(values)
    if not rows:
        raise InputError(f"{path}: no particles (the file is empty or only comments)")
    data = np.array(rows)[:, :7]
    return data[:, 0:3].copy(), data[:, 3:6].copy(), data[:, 6].copy()


def write_particles(path, x, v, m, rho=None, p=None):
    """Write particles as numpy's savetxt does (%.18e), atomically; with rho and p
    as the 8th and 9th columns when given."""
    columns = [x, v, m[:, None]]
    header = COLUMNS
    if rho is not None:
        columns += [rho[:, None], p[:, None]]
        header += " rho p"
    with atomic_write(path) as tmp:
        np.savetxt(tmp, np.hstack(columns), header=header if rho is not None else "")
