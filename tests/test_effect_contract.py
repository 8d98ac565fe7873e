"""The contract every registered effect keeps (parametrised over the registry, so a new
effect is checked as soon as it is registered): its options are validated (a bad value
is a one-line error naming the key), a run stopped and resumed equals the
uninterrupted run bit for bit, its energies are finite, and its cost follows the scene
(a scene without it runs none of its passes)."""

import math

import pytest
from test_resume import assert_resumed_after_snapshot_equals

from toystar.compile.pair_passes import passes_made
from toystar.effects import REGISTRY
from toystar.errors import ConfigError
from toystar.simulation.driver import run_scene
from toystar.simulation.scene import load_scene

BASE = {"pressure": {"h": "0.3"}, "linear_gravity": {}}
# what each effect needs beside it (self-gravity replaces the linear gravity: two
# gravities have no equilibrium to start from)
WITH = {"self_gravity": {"pressure": {"h": "0.3"}, "self_gravity": {"G": '"auto"'}}}
STAR = {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0}


def scene_text(effects):
    tables = "".join(f"[effects.{name}]\n" + "".join(f"{k} = {v}\n" for k, v in body.items())
                     for name, body in effects.items())
    return ('title = "contract"\n[initial]\nN = 300\nseed = 3\n[time]\nt_end = 0.5\ndt = 0.01\n'
            f"[output]\nsnapshot_interval = 0.1\nplot = false\n{tables}")


def effects_with(name):
    chosen = WITH.get(name, {**BASE, name: BASE.get(name, {})})
    return {k: dict(v) for k, v in chosen.items()}


def bad_value(param):
    kinds = param.kind if isinstance(param.kind, tuple) else (param.kind,)
    return '"no-such-value"' if "float" in kinds or "int" in kinds else "1.5"


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_a_bad_option_is_a_one_line_error(name, tmp_path):
    cls = REGISTRY[name]
    for key, param in cls.params.items():
        effects = effects_with(name)
        effects[name][key] = bad_value(param)
        path = tmp_path / "s.toml"
        path.write_text(scene_text(effects))
        with pytest.raises(ConfigError) as caught:
            load_scene(str(path))
        message = str(caught.value)
        assert "\n" not in message and f"[effects.{name}]" in message and key in message, message


def runs_of_passes():
    return {p: p.runs for p in passes_made()}


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_stopped_and_resumed_equals_uninterrupted_with_finite_energies(name, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(scene_text(effects_with(name)))
    whole = tmp_path / "whole"
    result = run_scene(str(path), outdir=whole)
    energies = result.summary["energy"]
    assert energies and all(math.isfinite(v) for v in energies.values()), energies
    assert_resumed_after_snapshot_equals(whole, 2, tmp_path / "cut")


# the effects of a full scene (self-gravity apart: not beside the linear gravity)
FULL = {"pressure": {"h": "0.3"}, "linear_gravity": {}, "damping": {"nu": "0.1"}, "viscosity": {}}


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_a_scene_without_the_effect_runs_none_of_its_passes(name, tmp_path):
    """The pair passes that ran hold none of the effect's terms, and the run's time
    split has none of its passes."""
    from toystar.physics import sph

    cls = REGISTRY[name]
    effect = cls({k: p.default for k, p in cls.params.items()}, STAR)
    terms = {t for stage in effect.pair_terms().values() for t in stage}
    if name == "pressure":  # its own terms: the density and every form of the force
        terms |= {sph.DENSITY, sph.PRESSURE_FORCE, sph.PRESSURE_FORCE_EQUAL_H, sph.PRESSURE_FORCE_GRAD_H}
    effects = {k: v for k, v in FULL.items() if k != name and not (name == "pressure" and k == "viscosity")}
    path = tmp_path / "s.toml"
    path.write_text(scene_text(effects))
    before = runs_of_passes()
    result = run_scene(str(path), outdir=tmp_path / "out")
    ran = [p for p, runs in runs_of_passes().items() if runs > before.get(p, 0)]
    assert ran or name == "pressure"  # the passes are counted: the other scenes run some
    assert not any(set(p.terms) & terms for p in ran), [p.names for p in ran]
    assert not set(effect.time_split()) & set(result.summary.get("time_split", {}))



@pytest.mark.slow
def test_a_scene_that_names_the_default_scheme_runs_as_one_that_names_none(tmp_path):
    """[effects.pressure] scheme = "gradh" is the default: the same run, bit for bit."""
    import numpy as np

    from toystar.io.snapshots import load_snapshot

    finals = []
    for k, extra in enumerate(({}, {"scheme": '"gradh"'})):
        path = tmp_path / f"s{k}.toml"
        path.write_text(scene_text({**effects_with("pressure"), "pressure": {"h": "0.3", **extra}}))
        run_scene(str(path), outdir=tmp_path / f"out{k}")
        finals.append(load_snapshot(tmp_path / f"out{k}" / "final.hdf5"))
    assert all(np.array_equal(finals[0][k], finals[1][k]) for k in ("Coordinates", "Velocities", "Density"))


def test_an_unknown_scheme_is_a_one_line_error_naming_the_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(scene_text({"pressure": {"h": "0.3", "scheme": '"crk"'}, "linear_gravity": {}}))
    with pytest.raises(ConfigError) as caught:
        load_scene(str(path))
    assert str(caught.value) == f"{path}: [effects.pressure] scheme must be one of 'gradh', 'iad', got 'crk'"
