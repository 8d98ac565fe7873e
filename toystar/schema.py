"""Typed, validated parameters: every value a scene gives is checked against a
:class:`Param`, and an unknown key, a wrong type or an out-of-range value becomes a
one-line :class:`ConfigError` naming the file and the key."""

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from toystar.errors import ConfigError

REQUIRED = object()


@dataclass(frozen=True)
class Param:
    """One parameter: its type ('float', 'int', 'str', 'bool', 'vec3', 'mat3', or a tuple of
    those; any other word admits that string itself: 'auto' the string "auto"), default,
    an optional range check
    returning an error text or None, and a one-line help."""

    kind: str | tuple
    default: Any
    help: str
    check: Callable[[Any], str | None] | None = None


def positive(v):
    return None if v > 0 else f"must be > 0, got {v}"


def non_negative(v):
    return None if v >= 0 else f"must be >= 0, got {v}"


def courant_range(v):
    # beyond 0.5 an adaptive step passes the estimated stability limit (simulation.timestep.stability_report)
    return None if 0 < v <= 0.5 else f"must be in (0, 0.5], got {v}"


def has_control_characters(text, allowed="\t\n"):
    """Whether text holds a control character (a NUL from a TOML "\\u0000" escape, ESC,
    ...) other than those allowed: no file name, HDF5 attribute or terminal line
    should carry one."""
    return any((ord(ch) < 32 or ord(ch) == 127) and ch not in allowed for ch in text)


def did_you_mean(word, valid):
    """' (did you mean 'x'?)' for the closest valid name, or '' when none is close."""
    close = difflib.get_close_matches(word, list(valid), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


def one_of(*choices):
    def check(v):
        return None if v in choices else f"must be one of {', '.join(map(repr, choices))}, got {v!r}"
    return check


def _finite(number):
    try:
        return math.isfinite(number)
    except OverflowError:  # an integer beyond any float
        return False


def _convert(kind, value):
    """The value as `kind`, or raise TypeError with the expected type's name."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    for k in kinds:
        if k not in _TYPE_NAMES and value == k:  # a word the parameter admits ("auto", "adaptive")
            return value
        if k == "float" and isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                value = float(value)  # (a TOML integer has any number of digits: 1e400 overflows)
            except OverflowError:
                raise TypeError("a finite number") from None
            if not math.isfinite(value):
                raise TypeError("a finite number")
            return value
        if k == "int" and isinstance(value, int) and not isinstance(value, bool):
            if not -2 ** 63 <= value < 2 ** 63:  # what the snapshots' HDF5 attributes can hold
                raise TypeError("an integer of at most 19 digits")
            return value
        if k in ("str", "path") and isinstance(value, str):
            # a file name holds no control character at all: it reaches lines of text
            # (the messages, the scene copy's comment) and terminals
            if has_control_characters(value, allowed="\t\n" if k == "str" else ""):
                raise TypeError("a string without control characters (NUL, ESC, ...)" if k == "str" else
                                "a file name without control characters (a newline, a tab, NUL, ESC, ...)")
            return value
        if k == "bool" and isinstance(value, bool):
            return value
        if k == "vec3" and isinstance(value, list) and len(value) == 3 and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) and _finite(c) for c in value):
            return tuple(float(c) for c in value)
        if k == "mat3" and isinstance(value, list) and len(value) == 3 and all(
                isinstance(row, list) and len(row) == 3 and all(
                    isinstance(c, (int, float)) and not isinstance(c, bool) and _finite(c) for c in row)
                for row in value):
            return tuple(tuple(float(c) for c in row) for row in value)
    raise TypeError(" or ".join(_TYPE_NAMES.get(k, f'"{k}"') for k in kinds))


_TYPE_NAMES = {"float": "a number", "int": "an integer", "str": "a string", "path": "a string",
               "bool": "true or false", "vec3": "a list of 3 numbers",
               "mat3": "a 3x3 matrix (a list of 3 lists of 3 numbers)"}


def read_table(table, params, where, source):
    """Check `table` (a dict from TOML) against `params` ({name: Param}) and return the
    values with defaults filled in. `where` names the table ("[time]") and `source`
    the file, for the error message."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: {where} must be a table")
    unknown = [k for k in table if k not in params]
    if unknown:
        raise ConfigError(f"{source}: {where} unknown key '{unknown[0]}'"
                          f"{did_you_mean(unknown[0], params)} (valid: {', '.join(params) or 'none'})")
    values = {}
    for name, param in params.items():
        if name not in table:
            if param.default is REQUIRED:
                raise ConfigError(f"{source}: {where} missing key '{name}' ({param.help})")
            values[name] = param.default
            continue
        try:
            value = _convert(param.kind, table[name])
        except TypeError as exc:
            raise ConfigError(f"{source}: {where} {name} must be {exc}, got {table[name]!r}") from None
        problem = param.check(value) if (param.check and value != "auto") else None
        if problem:
            raise ConfigError(f"{source}: {where} {name} {problem}")
        values[name] = value
    return values
