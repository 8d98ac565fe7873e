import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # so tests can import mk_ini.py from the project root


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Run inside a fresh temporary folder (relative paths of scenes land there)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def pytest_configure(config):
    os.environ.setdefault("MPLBACKEND", "Agg")
