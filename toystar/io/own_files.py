"""How toystar creates, writes and removes files in an output folder, by two rules: it
never follows a symbolic link there when it writes, truncates or deletes, and it
removes only files it created itself.

- Every file is written to a temporary file beside it, created here with
  O_CREAT | O_EXCL (which fails on any existing name, a link included: the writer
  that opens it next truncates only toystar's own new, empty file), then renamed onto
  its name. A rename replaces the name, never what a link of that name points to.
- The temporary files are named ``.toystar-tmp<PID>.<name>`` (``-<k>`` after the PID
  when that name is taken): a killed writer's are found again from the names the run
  lists, and no other file matches.
- A removal unlinks a regular file only: a link, a folder or a device planted under
  one of toystar's names is left alone.
"""

import errno
import os
import re
import stat
from pathlib import Path

TEMP_PREFIX = ".toystar-tmp"
TEMP_NAME = re.compile(r"\.toystar-tmp\d+(?:-\d+)?\.(.+)")  # group 1: the name it becomes
NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)  # (POSIX; elsewhere O_EXCL still refuses a link)


def create_temp(path):
    """Create toystar's own empty temporary file for `path`, beside it; return its path.
    The name keeps `path`'s suffix (the movie writers pick the format from it)."""
    path = Path(path)
    pid = os.getpid()
    for k in range(1000):
        tmp = path.with_name(f"{TEMP_PREFIX}{pid}{f'-{k}' if k else ''}.{path.name}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | NOFOLLOW, 0o666)
        except FileExistsError:  # a killed writer's with this PID, or a name planted there
            continue
        os.close(fd)
        return tmp
    raise OSError(errno.EEXIST, "no free name for a temporary file", str(path))


def remove_own(path):
    """Unlink `path` when it is a regular file (not a link to one, a folder or a
    device); True when it was removed."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return False
    if not stat.S_ISREG(mode):
        return False
    os.unlink(path)
    return True


def own_temp_files(folder, listed):
    """The temporary files in `folder` that a killed toystar writer left: those named
    for a file `listed(name)` says is the run's, regular files only."""
    folder = Path(folder)
    found = []
    with os.scandir(folder) as entries:
        for entry in entries:
            match = TEMP_NAME.fullmatch(entry.name)
            if match and listed(match[1]) and entry.is_file(follow_symlinks=False):
                found.append(folder / entry.name)
    return sorted(found)


def regular_files(folder):
    """The names of the regular files in `folder` (links not followed), from one
    listing: what exists, however many names a manifest claims."""
    try:
        with os.scandir(folder) as entries:
            return {e.name for e in entries if e.is_file(follow_symlinks=False)}
    except (FileNotFoundError, NotADirectoryError):
        return set()
