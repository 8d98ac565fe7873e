"""The names of the files and folders a command is asked to write, checked before it
writes anything (one-line ConfigErrors naming the option).

Refused: a name with a control character (a newline would break the line it is
recorded or printed in), a file name that names a folder (``-o sub/``), one of the
command's own inputs, an existing file where the command replaces nothing unless
asked, a folder to write in that is not one or is not writable."""

import os
from pathlib import Path

from toystar.errors import UNPRINTABLE, ConfigError


def check_name(name, what):
    """Refuse a name (of a file or folder to write, given as `what`: "-o", "[output] dir")
    that holds a control character or an undecodable byte."""
    text = os.fspath(name)
    if isinstance(text, bytes) or UNPRINTABLE.search(text):
        raise ConfigError(f"{what} {text!r}: the name holds a control character (a newline, a tab, ESC, ...) or a "
                          f"byte that is not text; give a plain name")


def check_file_to_write(path, what="-o", inputs=(), overwrite=True, hint="--overwrite"):
    """Refuse, writing nothing, `path` as a file to write: a name check_name refuses, a
    name ending in a separator or naming a folder, one of the `inputs` (as given and as
    their links resolve), an existing file unless `overwrite` (`hint`: how to allow
    it), or a folder to write it in that is not one or cannot be written."""
    check_name(path, what)
    text = os.fspath(path)
    path = Path(text)
    if text.endswith(os.sep) or path.is_dir():
        raise ConfigError(f"{what} {text}: is a folder; give the name of a file to write (e.g. {path / 'NAME'})")
    for given in inputs:
        given = Path(given)
        if path.absolute() == given.absolute() or (path.exists() and given.exists() and path.samefile(given)):
            raise ConfigError(f"{what} {text}: is the input {given}; give another file to write")
    if not overwrite and (path.exists() or path.is_symlink()):
        raise ConfigError(f"{what} {text}: already exists; pass {hint} to replace it, or give another name")
    check_folder_of(path, what)


def check_folder_of(path, what="-o"):
    """Refuse a file to write whose nearest existing folder is not one (-o notes.txt/x)
    or cannot be written."""
    text = os.fspath(path)
    folder = next((p for p in Path(text).absolute().parents if p.exists()), None)
    if folder is not None and not folder.is_dir():
        raise ConfigError(f"{what} {text}: cannot be written ({folder} is not a folder)")
    if folder is not None and not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {text}: cannot be written (the folder {folder} is not writable)")
