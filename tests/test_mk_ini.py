"""mk_ini.py writes the course's format, and the reader takes it back."""

import numpy as np
import pytest

import mk_ini
from toystar.io.particles import read_particles


def test_mk_ini_file_round_trips(in_tmp, capsys):
    assert mk_ini.main(["-N", "250", "--seed", "5", "-o", "ic.dat"]) == 0
    assert "lambda = 2.01203286081606" in capsys.readouterr().out
    # the particles, after the comment lines of the file's record (tests/test_newcomer.py)
    lines = [line for line in (in_tmp / "ic.dat").read_text().splitlines() if not line.startswith("#")]
    assert len(lines) == 250 and len(lines[0].split()) == 7
    assert "e" in lines[0].split()[0] and len(lines[0].split()[0].split("e")[0]) == 20  # %.18e
    x, v, m = read_particles(in_tmp / "ic.dat")
    raw = np.loadtxt(in_tmp / "ic.dat")
    assert np.array_equal(x, raw[:, :3]) and np.array_equal(v, raw[:, 3:6]) and np.array_equal(m, raw[:, 6])
    assert np.all(v == 0) and m.sum() == pytest.approx(2.0) and np.linalg.norm(x, axis=1).max() <= 0.75


def test_reader_accepts_comments_blank_lines_and_other_float_formats(in_tmp):
    (in_tmp / "f.dat").write_text("# a comment\n\n1 2 3 0 0 0 0.5\n  1.5e-1 0.2 0.3 1 2 3 2E-1 \n\n")
    x, v, m = read_particles(in_tmp / "f.dat")
    assert x.shape == (2, 3) and m.tolist() == [0.5, 0.2] and v[1].tolist() == [1, 2, 3]


def test_mk_ini_saves_projections(in_tmp):
    assert mk_ini.main(["-N", "50", "-o", "a.dat", "--plot", "proj.png"]) == 0
    assert (in_tmp / "proj.png").read_bytes()[:4] == b"\x89PNG"
