"""Adaptive smoothing lengths with grad-h terms (`[effects.pressure] h = "adaptive"`):
the Newton solve over the neighbour list against the O(N^2) bisection, the defining
relation H = eta (m/rho)^(1/3), momentum to round-off, energy at the integrator's
order, and the bad values."""

import json
from pathlib import Path

import numpy as np
import pytest
from scenes import scene

from toystar.cli import main
from toystar.effects import build_effects
from toystar.effects.system import System
from toystar.io.diagnostics_file import read_columns
from toystar.physics.polytrope import sample_ball
from toystar.simulation.driver import run_scene
from toystar.state import State

STAR = {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0}


def adaptive_sums(x, m, neighbours, eta=2.2, kernel="cubic_spline", tolerance=1e-12):
    system = System(build_effects({"pressure": {"h": "adaptive", "eta": eta, "kernel": kernel,
                                                "neighbours": neighbours, "skin": 0.25}}, STAR))
    p = system.scheme
    p.tolerance = tolerance
    state = State(x=x.copy(), v=np.zeros_like(x), m=m, ids=np.arange(len(m)))
    system.prepare(state)
    system.accelerate(state)
    return state.h.copy(), p.rho.copy(), p.omega.copy(), state.a.copy()


@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c2"])
def test_solve_on_the_list_equals_the_all_pairs_bisection(kernel):
    """A ball of unequal masses (its surface H twice the centre's): the Newton solve on
    the Verlet list and the O(N^2) bisection find the same H, rho, Omega and grad-h
    accelerations, to the tolerance both are run at."""
    x, _, m = sample_ball(700, 0.75, 2.0, 3)
    m = m * np.random.default_rng(1).uniform(0.5, 1.5, len(m))
    fast = adaptive_sums(x, m, "verlet", kernel=kernel)
    ref = adaptive_sums(x, m, "all_pairs", kernel=kernel)
    for name, a, b in zip(("H", "rho", "Omega", "a"), fast, ref):
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b)), name
    H, rho = fast[0], fast[1]
    assert H.max() > 1.5 * H.min()  # the lengths did adapt
    assert np.allclose(H, 2.2 * (m / rho) ** (1 / 3), rtol=1e-11, atol=0)


def test_grad_h_forces_conserve_momentum_to_round_off():
    x, _, m = sample_ball(800, 0.75, 2.0, 5)
    m = m * np.random.default_rng(2).uniform(0.5, 1.5, len(m))
    _, _, _, a = adaptive_sums(x, m, "verlet", tolerance=1e-4)
    force = m[:, None] * a
    assert np.max(np.abs(force.sum(axis=0))) < 1e-14 * np.abs(force).sum()


def test_solution_holds_to_the_runs_tolerance_along_a_run(in_tmp):
    """In a run, every step's H satisfy H = eta (m/rho)^(1/3) to the solve's tolerance
    (1e-4 of H: the density of the last evaluation is kept at the H it was taken at)."""
    s = scene(initial={"N": 400, "seed": 3}, time={"t_end": 0.3},
              output={"snapshot_interval": 0.0}, effects={"pressure": {"h": "adaptive", "eta": 2.0}})
    result = run_scene(s)
    h, rho, m = result.state.h, result.state.fields["density"], result.state.m
    assert np.max(np.abs(h / (2.0 * (m / rho) ** (1 / 3)) - 1.0)) < 2e-4
    assert result.summary["h"] == "adaptive"


def test_energy_is_conserved_at_the_integrators_order(in_tmp):
    """Undamped, from the sampled profile: the total energy's largest drift falls as
    dt^2 (leapfrog), as with a fixed h: the grad-h force is the gradient of the
    energy the diagnostics sum, to the solve's tolerance."""
    drift = []
    for dt in (0.005, 0.0025):
        s = scene(initial={"N": 500, "seed": 42, "distribution": "profile"}, time={"t_end": 4.0, "dt": dt},
                  output={"dir": f"out-{dt}", "snapshot_interval": 0.0},
                  effects={"pressure": {"h": "adaptive"}, "linear_gravity": {}})
        run_scene(s)
        E = read_columns(Path(f"out-{dt}") / "diagnostics.csv")["E_total"]
        drift.append(np.max(np.abs(E - E[0])) / abs(E[0]))
    assert drift[1] < 5e-5  # measured 1.3e-5 (a fixed h = 0.25: 5.6e-6)
    # measured 6.0: second order, and a little more, as the solve's share falls with dt
    # too (the extrapolated first guess is nearer; a fixed h: 3.9)
    assert 3.0 < drift[0] / drift[1] < 8.0


@pytest.mark.parametrize("pressure, message", [
    ({"h": "adaptive", "eta": 0.0}, "eta must be in (0, 8]"),
    ({"h": "adaptive", "eta": 9.0}, "eta must be in (0, 8]"),
    ({"h": "adaptive", "eta": 1.2}, "eta = 1.2 must exceed 1.366"),
    ({"h": "adaptive", "eta": 1.5, "kernel": "wendland_c4"}, "eta = 1.5 must exceed 1.7"),
    ({"h": "auto"}, 'h must be a number or "adaptive"'),
    ({"h": "adaptive", "eta": "2"}, "eta must be a number"),
    ({"h": -1.0}, "h must be > 0"),
])
def test_bad_adaptive_values_are_one_line_errors(in_tmp, capsys, pressure, message):
    s = scene(time={"t_end": 0.1}, effects={"pressure": pressure})
    Path("bad.toml").write_text(_toml(s))
    assert main(["run", "-q", "bad.toml"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err
    assert not Path(s["output"]["dir"]).exists()


def test_an_isolated_particle_is_a_one_line_error_not_a_nan(in_tmp, capsys):
    """A particle 1e30 away from the others needs an H past every rebuild the solve
    allows: the run stops naming it (exit 3), never with a NaN."""
    x, v, m = sample_ball(200, 0.75, 2.0, 1)
    x[17] = [1e30, 0.0, 0.0]
    Path("ini.dat").write_text("".join(f"{a} {b} {c} 0 0 0 {w}\n" for (a, b, c), w in zip(x, m)))
    s = scene(initial={"file": "ini.dat", "N": None, "seed": None}, time={"t_end": 0.1},
              effects={"pressure": {"h": "adaptive"}})
    Path("iso.toml").write_text(_toml(s))
    assert main(["run", "-q", "iso.toml"]) == 3
    err = capsys.readouterr().err.strip()
    assert "particle id 18" in err and "\n" not in err  # ids count from 1 in a file
    assert not Path(s["output"]["dir"]).exists()


def _toml(s):
    from toystar.simulation.scene import dump_toml
    return dump_toml(json.loads(json.dumps(s)))


def test_grad_h_and_viscosity_forces_conserve_momentum_to_round_off():
    """Adaptive h with the artificial viscosity in the same pass (the fused grad-h loop):
    approaching and receding pairs alike, the pair forces stay equal and opposite."""
    from toystar.effects import build_effects

    x, _, m = sample_ball(600, 0.75, 2.0, 9)
    v = np.random.default_rng(4).normal(0.0, 0.5, x.shape)
    effects = build_effects({"pressure": {"h": "adaptive", "kernel": "cubic_spline", "neighbours": "verlet",
                                          "skin": 0.25, "eta": 2.2},
                             "viscosity": {"alpha": 1.0, "beta": 2.0}}, STAR)
    state = State(x=x, v=v, m=m, ids=np.arange(len(m)))
    system = System(effects)
    system.prepare(state)
    system.accelerate(state)
    force = m[:, None] * state.a
    assert np.max(np.abs(force.sum(axis=0))) < 1e-14 * np.abs(force).sum()
    still = State(x=x, v=np.zeros_like(x), m=m, ids=np.arange(len(m)))
    system.accelerate(still)
    assert not np.allclose(state.a, still.a)  # the viscosity did act
