"""Fault injection for the tests: the process sends itself a signal right after a run
wrote a chosen file, so the moment is chosen, not raced.

    python tests/fault_launcher.py KILL@final.dat run s.toml -q -o out

runs ``toystar run s.toml -q -o out`` (as ``python -m toystar`` does) and sends the
process SIGKILL right after the run wrote ``final.dat`` (``TERM@``, ``INT@``, ... any
signal, ``@`` any output file's name). In a test's own process, ``with
fault("INT@snapshot_0002.hdf5"): main([...])`` does the same.

It hooks ``Run._wrote(name)`` (simulation/run.py), the run's extension point called after each output
file is written (a no-op there). A fault whose file is never written sends nothing,
and the test that expected the signal fails.
"""

import os
import signal
import sys
from contextlib import contextmanager

from toystar.simulation.run import Run


def parse_fault(text):
    """"KILL@final.dat" -> (SIGKILL, "final.dat")."""
    name, sep, written = text.partition("@")
    if not sep or not written or not hasattr(signal, "SIG" + name):
        raise ValueError(f"{text!r}: not SIGNAL@FILE (e.g. KILL@final.dat)")
    return getattr(signal, "SIG" + name), written


@contextmanager
def fault(text):
    """While inside: a run sends this process the signal right after it wrote the file."""
    signum, written = parse_fault(text)
    hook = Run._wrote

    def wrote(run, name):
        hook(run, name)
        if name == written:
            os.kill(os.getpid(), signum)

    Run._wrote = wrote
    try:
        yield
    finally:
        Run._wrote = hook


def command(text, *argv):
    """The command line that runs ``toystar ARGV`` with the fault, for subprocess.run."""
    return [sys.executable, os.path.abspath(__file__), text, *argv]


if __name__ == "__main__":
    from toystar.cli import entry
    with fault(sys.argv[1]):
        sys.argv = ["toystar", *sys.argv[2:]]
        sys.exit(entry())
