"""Measurements of two checkouts side by side: a child script run in a fresh process
against one checkout (its package first on the path, its folder the working directory),
reporting one JSON line; and the checkouts alternating over the rounds, so that a
machine whose speed drifts over minutes disturbs both alike."""

import json
import os
import subprocess
import sys
from pathlib import Path


def json_child(code, checkout, env=None, who="benchmark"):
    """The JSON the child `code` prints on its last line starting "JSON", run against
    `checkout` with `env` added to the environment; exits with the child's stderr if
    it fails."""
    checkout = Path(checkout).resolve()
    full_env = dict(os.environ, PYTHONPATH=str(checkout), **(env or {}))
    out = subprocess.run([sys.executable, "-c", code], cwd=checkout, env=full_env, capture_output=True, text=True)
    lines = [line for line in out.stdout.splitlines() if line.startswith("JSON")]
    if out.returncode != 0 or not lines:
        raise SystemExit(f"{who}: {checkout}: the measurement failed:\n{out.stderr[-2000:]}")
    return json.loads(lines[-1][4:])


def alternate(checkouts, measure, rounds):
    """{label: [measure(checkout) of each round]} for checkouts {label: path}, the
    checkouts taking turns within each round."""
    runs = {label: [] for label in checkouts}
    for _ in range(rounds):
        for label, checkout in checkouts.items():
            runs[label].append(measure(checkout))
    return runs
