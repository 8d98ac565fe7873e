"""The standard streams as the command line finds them: closed by the caller
(``toystar run s.toml >&-``), or a pipe whose reader has gone (``toystar scenes``
piped into ``head -1``)."""

import os
import sys


def stdout_gone():
    """Whether standard output is a pipe whose reader has gone; if so it is pointed at
    the null device (what the process prints or flushes from here reaches nobody, and
    raises nothing)."""
    try:
        sys.stdout.flush()
        gone = False
    except BrokenPipeError:
        gone = True
    except (OSError, ValueError):
        return False
    if not gone:  # nothing left in the buffer to tell: ask the pipe itself
        import select

        try:
            poll = select.poll()
            poll.register(sys.stdout.fileno(), select.POLLOUT)
            gone = any(events & select.POLLERR for _, events in poll.poll(0))
        except (OSError, ValueError, AttributeError):  # (no fileno: a caller's stream; no poll)
            return False
    if gone:
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, sys.stdout.fileno())
            os.close(null)
        except (OSError, ValueError):
            pass
    return gone


def open_closed_standard_streams():
    """A standard stream closed by the caller (``toystar run s.toml >&-``) is opened on
    the null device: the file the run opens next would otherwise get its descriptor,
    and a library's write to "stdout" would land in it; Python's sys.stdout is None
    then, and prints and flushes need a stream."""
    for fd, name, mode in ((0, "stdin", "r"), (1, "stdout", "w"), (2, "stderr", "w")):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)  # (the lowest free descriptor: `fd` itself, in this order)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
        if getattr(sys, name) is None:
            setattr(sys, name, open(os.devnull, mode))  # noqa: SIM115 - for the process's life
