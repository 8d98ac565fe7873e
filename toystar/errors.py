"""Errors that reach the user as one line and a non-zero exit code, never a traceback."""


class ToystarError(Exception):
    """A problem with the user's input: printed as one line, exit code 2."""

    exit_code = 2


class ConfigError(ToystarError):
    """A scene file that cannot be used: names the file and the key."""


class InputError(ToystarError):
    """A particle file or snapshot that cannot be used: names the file and the line."""


class NumericalError(ToystarError):
    """The run went numerically wrong (NaN or Inf); the last good state was kept."""

    exit_code = 3
