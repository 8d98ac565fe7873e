"""The IAD0 scheme (toystar/schemes/iad.py, docs/developer/schemes.md): gradients exact
for a linear field on a disordered particle set, a pair force that conserves linear
momentum, the fallback on an ill-conditioned neighbourhood, an affine star followed
closer than by the standard scheme, and a resume bit for bit."""

import tomllib

import numpy as np
import pytest
from scenes import assert_resume_from_snapshot_is_bit_for_bit, scene

from toystar.physics.kernels import KERNELS, kernel_dwdr, kernel_w
from toystar.simulation.driver import run_scene
from toystar.simulation.initial import make_initial_state
from toystar.simulation.run import Run
from toystar.simulation.scene import dump_toml, load_scene, parse_scene


def system_at(s, x=None):
    """(state, system) of scene dict `s` after one evaluation of the accelerations
    (at positions x if given)."""
    parsed = parse_scene(tomllib.loads(dump_toml(s)), "<test>")
    state = make_initial_state(parsed)
    if x is not None:
        state.x = np.ascontiguousarray(x, dtype=np.float64)
        state.v = np.zeros_like(state.x)
    run = Run(parsed, "", ".")
    run.system.accelerate(state)
    return state, run.system


def pressure_only(scheme, **pressure):
    return scene(initial={"N": 300, "seed": 5},
                 effects={"pressure": {"h": 0.3, "kernel": "wendland_c4", "scheme": scheme, **pressure}})


def pairs(x, h, kernel):
    """Every pair (i, j != i) within H_i: their indices, x_j - x_i, r, W(r, H_i), dW/dr."""
    d = x[None, :, :] - x[:, None, :]
    r = np.sqrt(np.sum(d * d, axis=2))
    i, j = np.nonzero((r < h[:, None]) & ~np.eye(len(x), dtype=bool))
    w = np.array([kernel_w(r[a, b], h[a], kernel) for a, b in zip(i, j)])
    dw = np.array([kernel_dwdr(r[a, b], h[a], kernel) for a, b in zip(i, j)])
    return i, j, d[i, j], r[i, j], w, dw


def test_iad_gradient_is_exact_for_a_linear_field_on_a_disordered_set():
    """The matrix pass's C_i (in the list's cell order) makes
    sum_j V_j (f_j - f_i) C_i (x_j - x_i) W(r_ij, H_i) the gradient of any linear f to
    round-off on the random ball (its surface particles included), where the standard
    sum_j V_j (f_j - f_i) grad_i W_ij is off by per cent."""
    state, system = system_at(pressure_only("iad"))
    scheme = system.scheme
    P = scheme._sorted
    x = np.column_stack([P.x, P.y, P.z])
    h = 1.0 / P.inv_h
    # a few surface particles of the random ball have their neighbours on one side of a
    # plane and fall back (tested below); the others' gradients are exact
    kept = P.iad_weight == 1.0
    assert 0.8 * len(x) < np.sum(kept) < len(x)
    i, j, d, r, w, dw = pairs(x, h, KERNELS["wendland_c4"])
    V = P.m / P.rho
    g = np.array([0.7, -1.3, 0.4])
    f = x @ g + 2.5
    C = np.array([[P.c_xx, P.c_xy, P.c_xz], [P.c_xy, P.c_yy, P.c_yz], [P.c_xz, P.c_yz, P.c_zz]]).transpose(2, 0, 1)
    iad = np.zeros((len(x), 3))
    np.add.at(iad, i, (V[j] * (f[j] - f[i]) * w)[:, None] * np.einsum("kab,kb->ka", C[i], d))
    std = np.zeros((len(x), 3))
    np.add.at(std, i, (V[j] * (f[j] - f[i]) * dw / r)[:, None] * (-d))
    assert np.max(np.abs(iad[kept] - g)) < 1e-10 * np.linalg.norm(g)
    assert np.max(np.abs(std[kept] - g)) > 0.05 * np.linalg.norm(g)  # the error IAD removes


def test_iad_force_conserves_linear_momentum_and_measures_its_torque():
    """The pair force is antisymmetric: sum_i m_i a_i = 0 to round-off of sum m |a|. It
    is not along x_ij (C_i is a matrix), so its total torque is not 0: measured
    |sum m x x a| / sum m |x| |a| = 1.4e-3 on the random ball, against 2e-17 for the
    standard scheme."""
    torque = {}
    for name in ("iad", "gradh"):
        state, _ = system_at(pressure_only(name))
        m, a, x = state.m[:, None], state.a, state.x
        scale = np.sum(m * np.linalg.norm(a, axis=1)[:, None])
        assert np.max(np.abs(np.sum(m * a, axis=0))) < 1e-13 * scale, name
        arm = np.sum(state.m * np.linalg.norm(x, axis=1) * np.linalg.norm(a, axis=1))
        torque[name] = np.max(np.abs(np.sum(m * np.cross(x, a), axis=0))) / arm
    assert torque["gradh"] < 1e-13
    assert 1e-5 < torque["iad"] < 2e-2, torque


def test_a_flat_sheet_falls_back_to_the_standard_gradient_and_stays_finite():
    """On a plane every tau_i is singular: every particle keeps the standard gradient
    (iad_weight = 0), the accelerations are finite and the standard scheme's (fixed h:
    the same eq. 2), to round-off."""
    g = (np.arange(10) - 4.5) * 0.06
    X, Y = np.meshgrid(g, g)
    sheet = np.column_stack([X.ravel(), Y.ravel(), np.zeros(100)])
    s = {name: scene(initial={"N": 100, "seed": 5}, effects={"pressure": {"h": 0.2, "scheme": name}})
         for name in ("iad", "gradh")}
    state, system = system_at(s["iad"], sheet)
    assert system.scheme.fallback_count() == 100
    assert np.all(np.isfinite(state.a)) and np.max(np.abs(state.a)) > 0
    standard, _ = system_at(s["gradh"], sheet)
    assert np.allclose(state.a, standard.a, rtol=0, atol=1e-12 * np.max(np.abs(standard.a)))


def test_iad_refuses_the_all_pairs_reference_in_one_line(tmp_path):
    from toystar.errors import ConfigError

    s = scene(effects={"pressure": {"h": 0.2, "scheme": "iad", "neighbours": "all_pairs"}})
    refusal = r'^<scene>: \[effects.pressure\] neighbours = "all_pairs" has no form in the iad scheme'
    with pytest.raises(ConfigError, match=refusal):
        run_scene(s, outdir=tmp_path / "out")
    assert not (tmp_path / "out" / "final.hdf5").exists()


@pytest.mark.slow
def test_iad_follows_the_quadrupole_closer_than_the_standard_scheme(tmp_path):
    """The quadrupole scene at N = 1000 to t = 1, raw lattice: the largest eigenvalue
    error of I(t) against the ODE, measured 3.52 % (iad) against 4.70 % (standard);
    no particle falls back."""
    errors = {}
    for name in ("iad", "gradh"):
        raw = load_scene("quadrupole").raw
        raw = dict(raw, initial=dict(raw["initial"], N=1000), time=dict(raw["time"], t_end=1.0),
                   output=dict(raw["output"], snapshot_interval=0.0, plot=False),
                   effects=dict(raw["effects"], pressure=dict(raw["effects"]["pressure"], scheme=name)))
        summary = run_scene(raw, outdir=tmp_path / name).summary
        errors[name] = summary["affine_max_eigenvalue_error"]
        if name == "iad":
            assert summary["iad_fallback_particles"] == 0
    assert errors["iad"] < 0.8 * errors["gradh"], errors


def test_resumed_iad_run_continues_bit_for_bit(tmp_path):
    """Adaptive h, the iad scheme: a run resumed from a snapshot between two list
    rebuilds ends where the uninterrupted run ends, bit for bit."""
    s = scene(initial={"N": 400, "seed": 3}, time={"t_end": 1.0}, output={"snapshot_interval": 0.25})
    s["effects"]["pressure"].update(skin="auto", h="adaptive", scheme="iad")
    full = run_scene(s, outdir=tmp_path / "full")
    second = sorted(p.name for p in (tmp_path / "full").glob("snapshot_*.hdf5"))[1]
    assert_resume_from_snapshot_is_bit_for_bit(full, tmp_path / "full", tmp_path / "part", second)
