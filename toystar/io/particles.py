"""Plain-text particle files in the course's format: one particle a line,
``x y z vx vy vz m`` (the format of mk_ini.py's random_distribution.dat), optionally
followed by ``rho p`` (toystar's final.dat, which can seed a new run). Lines that
are blank or start with '#' are skipped (as numpy's loadtxt skips them).

A file toystar or mk_ini.py generates starts with its record, a comment line that
says what made it (``# toystar particles: N=1000 seed=42 R=0.75 M=2.0
distribution=ball stretch=1.0``), so that a run can tell whether the file still
holds what its scene asks for (:func:`read_record`).
"""

import math
import os
import re
import stat
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from toystar.errors import InputError
from toystar.io.own_files import create_temp

COLUMNS = "x y z vx vy vz m"
NAMES = COLUMNS.split() + ["rho", "p"]
RECORD = "toystar particles:"  # the record line's start, after the '# '
RECORD_TYPES = {"N": int, "seed": int, "R": float, "M": float, "n": float, "stretch": float}


@contextmanager
def atomic_write(path):
    """Yield a temporary path beside `path`; rename it onto `path` only when the
    block finishes, so a killed run never leaves a truncated file."""
    path = Path(path)
    why = not_a_regular_file(path)
    if why is not None:  # the rename would replace a device (-o /dev/full, as root) or fail on a folder
        raise InputError(f"{path}: {why}; give the name of a file to write")
    try:  # toystar's own new file (io/own_files.py: never a name that exists, a link included)
        tmp = create_temp(path)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        # a full disk is reported on the file the user knows (writers name the temporary
        # one, or none: h5py, numpy's savetxt)
        code = exc.errno
        if code is None:  # h5py: the C library's errno inside a message of several lines
            found = re.search(r"errno = (\d+)", str(exc))
            code = int(found[1]) if found else None
        if code is not None and exc.filename in (None, str(tmp), tmp):
            raise OSError(code, os.strerror(code), str(path)) from None
        if code is None:
            raise OSError(None, f"cannot write {path} ({' '.join(str(exc).split())})") from None
        raise
    finally:
        if tmp.exists():
            tmp.unlink()


def not_a_regular_file(path):
    """Why `path` cannot be read as a file (a device such as /dev/urandom, a FIFO: reading
    them would never end), or None for a regular file or one that does not exist."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    if stat.S_ISDIR(mode):
        return "is a folder, not a file"
    return None if stat.S_ISREG(mode) else "is not a regular file (a device or a pipe)"


def read_particles(path):
    """Read a particle file; return (x (N, 3), v (N, 3), m (N,)).

    Raises InputError naming the file and line for anything that is not a particle."""
    path = Path(path)
    why = not_a_regular_file(path)
    if why is not None and "folder" not in why:
        raise InputError(f"{path}: {why}; give a particle file")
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


def read_record(path):
    """The record of a generated particle file ({"N": 1000, "seed": 42, "R": 0.75, ...}),
    or None where its leading comment lines hold none (a file of the course's mk_ini.py,
    toystar's final.dat, one written by hand)."""
    try:
        with open(path) as f:
            for line in f:
                line = line.strip()
                if line and not line.startswith("#"):
                    return None  # the record comes before the first particle
                words = line.lstrip("#").split()
                if " ".join(words[:2]) == RECORD:
                    return {key: RECORD_TYPES.get(key, str)(value)
                            for key, _, value in (w.partition("=") for w in words[2:])}
    except (OSError, UnicodeDecodeError, ValueError):  # read_particles reports an unreadable file
        return None
    return None


def format_record(record):
    """The record line's text (without the '# '): key=value words in `record`'s order."""
    return " ".join([RECORD] + [f"{key}={value!r}" if isinstance(value, float) else f"{key}={value}"
                                for key, value in record.items()])


def write_particles(path, x, v, m, rho=None, p=None, record=None):
    """Write particles as numpy's savetxt does (%.18e), atomically; with rho and p
    as the 8th and 9th columns when given; a generated file's `record` (a dict of
    what made it) and the column names first, as comment lines."""
    columns = [x, v, m[:, None]]
    header = COLUMNS
    if rho is not None:
        columns += [rho[:, None], p[:, None]]
        header += " rho p"
    if record is not None:
        header = f"{format_record(record)}\n{header}"
    with atomic_write(path) as tmp:
        np.savetxt(tmp, np.hstack(columns), header=header if rho is not None or record is not None else "")
