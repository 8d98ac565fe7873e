"""Errors that reach the user as one line and a non-zero exit code, never a traceback."""

import re

# the characters that end or break a line of text or a terminal's output (C0 and C1
# controls, DEL, Unicode's line and paragraph separators), and the lone surrogates of
# a file name's undecodable bytes, which no UTF-8 text can hold
UNPRINTABLE = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\ud800-\udfff]")


def escaped(text):
    """`text` on one line of UTF-8: every control character (a newline in a file name, an
    ESC in a --set value) and undecodable byte written as its Python escape (\\n,
    \\x1b, \\udcff), the rest as it is."""
    return UNPRINTABLE.sub(lambda m: repr(m[0])[1:-1], str(text))


class ToystarError(Exception):
    """A problem with the user's input: printed as one line, exit code 2. The message
    is one line whatever a name quoted in it holds (escaped): the API's callers get the
    line the command line prints."""

    exit_code = 2

    def __init__(self, message="", *args):
        super().__init__(escaped(message), *args)


class ConfigError(ToystarError):
    """A scene file that cannot be used: names the file and the key."""


class InputError(ToystarError):
    """A particle file or snapshot that cannot be used: names the file and the line."""


class NumericalError(ToystarError):
    """The run went numerically wrong (NaN or Inf); the last good state was kept."""

    exit_code = 3
