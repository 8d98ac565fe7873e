"""The initial particles of a scene: a particle file (created with the course's
mk_ini logic if it does not exist) or generated bodies.

A created file records what made it (io.particles.read_record); a run whose scene
asks for other particles than an existing file holds stops (check_particle_file)
rather than run with values the scene does not say."""

import logging
import math
import os
from pathlib import Path

import numpy as np

from toystar.effects import build_effects, equilibrium_profile
from toystar.errors import ConfigError
from toystar.io.output_names import check_file_to_write
from toystar.io.particles import read_particles, read_record, write_particles
from toystar.physics.polytrope import ToyStarProfile, sample_ball
from toystar.physics.sampling import lattice_profile, sample_profile
from toystar.simulation.affine_start import deform_particles
from toystar.state import State

log = logging.getLogger("toystar")


# what a particle costs at most, in memory (the bench measures 0.7-0.8 KiB at N = 1e6)
BYTES_PER_PARTICLE = 1024
# the most steps and snapshots a scene may ask for: beyond these a run would not end
# in any useful time, or would fill the disk (20,000 snapshots of N = 1000: 1.4 GB)
MOST_STEPS = 10 ** 9
MOST_SNAPSHOTS = 10 ** 5


def physical_memory():
    """Bytes of memory this machine has (None where the system does not say)."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_counts(scene):
    """Refuse, before anything is allocated or written, a scene whose particles would not
    fit in memory or whose fixed time step or snapshot interval implies more steps or
    snapshots than any run can use (MOST_STEPS, MOST_SNAPSHOTS); a snapshot interval
    shorter than a fixed dt (the run would shrink dt to land on it) is refused too."""
    source = scene.source
    n = scene.initial["N"] if scene.initial["file"] is not None else sum(b.N for b in scene.bodies)
    memory = physical_memory()
    if memory is not None and n * BYTES_PER_PARTICLE > memory:
        where = "[[initial.bodies]] N (summed)" if "bodies" in scene.raw.get("initial", {}) else "[initial] N"
        raise ConfigError(f"{source}: {where} = {n} needs about {n * BYTES_PER_PARTICLE / 2 ** 30:.3g} GiB, "
                          f"more than this machine's {memory / 2 ** 30:.3g} GiB")
    t_end, dt, interval = scene.time["t_end"], scene.time["dt"], scene.output["snapshot_interval"]
    if dt != "auto" and t_end / dt > MOST_STEPS:
        raise ConfigError(f"{source}: [time] dt = {dt:g} with t_end = {t_end:g} means {t_end / dt:.3g} steps; "
                          f"more than {MOST_STEPS:.0e} are refused")
    if interval > 0 and t_end / interval > MOST_SNAPSHOTS:
        raise ConfigError(f"{source}: [output] snapshot_interval = {interval:g} with t_end = {t_end:g} means "
                          f"{t_end / interval:.3g} snapshots; more than {MOST_SNAPSHOTS:.0e} are refused")
    if interval > 0 and dt != "auto" and interval < dt:
        raise ConfigError(f"{source}: [output] snapshot_interval = {interval:g} is shorter than [time] dt = {dt:g} "
                          f"(a snapshot every step: snapshot_interval = dt)")


def scene_profile(scene):
    """The analytic equilibrium the scene's gravity holds (physics.polytrope:
    the toy star's under linear gravity, the Lane-Emden star's under self-gravity), or,
    where the scene has no single one, the toy star's shape (1 - r^2/R^2)^n of [star]."""
    gravities = {k: v for k, v in scene.effects.items() if k in ("linear_gravity", "self_gravity")}
    try:
        attributes = {}
        for effect in build_effects(gravities, scene.star):
            attributes.update(effect.attributes())
    except ConfigError as exc:  # a parameter the effect itself found out of range
        raise ConfigError(f"{scene.source}: {exc}") from None
    # the shape of the toy star's profile does not depend on lambda, only its scale
    return equilibrium_profile(scene.star, attributes) or ToyStarProfile(scene.star, 1.0)


def star_particles(scene):
    """(x, v, m) of the [star]'s N particles as [initial] distribution and stretch say:
    the mk_ini ball, a random sample of the equilibrium profile or a stretch-mapped
    lattice on it, every position times stretch, at rest."""
    initial, star = scene.initial, scene.star
    N, seed, kind = initial["N"], initial["seed"], initial["distribution"]
    if kind == "ball":
        x, v, m = sample_ball(N, star["R"], star["M"], seed)
    elif kind == "profile":
        x, v, m = sample_profile(N, scene_profile(scene), star["M"], seed)
    else:
        x, v, m = lattice_profile(N, scene_profile(scene), star["M"])
    if initial["stretch"] != 1.0:
        x *= initial["stretch"]
    return x, v, m


# the names of the analytic profiles a "profile" or "lattice" file was drawn from
PROFILE_NAMES = {"ToyStarProfile": "toy-star", "LaneEmdenProfile": "lane-emden"}


def particle_record(scene):
    """What star_particles draws from, as a particle file's record: N, seed (not for
    the deterministic lattice), [star] R and M, distribution, stretch, and for a profile
    or lattice its shape (the profile's name and n). [star] K does not move a particle
    (the profile's shape is K's and lambda's or G's alone: they set its scale, and the
    mass M/N its normalisation), so it is not recorded."""
    initial, star = scene.initial, scene.star
    record = {"N": initial["N"]}
    if initial["distribution"] != "lattice":
        record["seed"] = initial["seed"]
    record.update(R=star["R"], M=star["M"], distribution=initial["distribution"], stretch=initial["stretch"])
    if initial["distribution"] != "ball":
        record.update(profile=PROFILE_NAMES.get(type(scene_profile(scene)).__name__, "toy-star"), n=star["n"])
    return record


def write_star_particles(path, scene):
    """Draw the [star]'s particles (star_particles) and write them to `path` with their record."""
    x, v, m = star_particles(scene)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_particles(path, x, v, m, record=particle_record(scene))
    return x, v, m


# where each recorded value is in a scene
RECORD_KEYS = {"N": ("initial", "N"), "seed": ("initial", "seed"), "distribution": ("initial", "distribution"),
               "stretch": ("initial", "stretch"), "R": ("star", "R"), "M": ("star", "M"), "n": ("star", "n")}


def check_particle_file(scene, path, rows):
    """Refuse an existing particle file that holds other particles than the scene's
    [initial] and [star] say: a recorded value that differs from one the scene gives
    (a [star] default the scene leaves implicit is only warned about: the file decides),
    or, in a file without a record, a row count other than the scene's [initial] N."""
    record = read_record(path)
    given = {section: scene.raw.get(section, {}) for section in ("initial", "star")}
    if record is None:
        if "N" in given["initial"] and rows != scene.initial["N"]:
            raise _refusal(scene, path, [f"[initial] N = {scene.initial['N']}"], f"has {rows} particles (rows)")
        return
    record["N"] = rows  # the rows, where the file was cut after it was made
    said, held, implicit = [], [], []
    for key, (section, name) in RECORD_KEYS.items():
        if key not in record or record[key] == getattr(scene, section)[name]:
            continue
        now = getattr(scene, section)[name]
        if name in given[section]:
            said.append(f"[{section}] {name} = {now}")
            held.append(f"{key} = {record[key]}")
        elif section == "star":
            implicit.append(f"{key} = {record[key]} (the scene's [star] {name} = {now} is the default)")
    if "profile" in record and record.get("distribution") == scene.initial["distribution"] != "ball":
        now = particle_record(scene)["profile"]
        if now != record["profile"]:
            said.append(f"the {now} profile (the scene's gravity)")
            held.append(f"the {record['profile']} profile")
    if said:
        raise _refusal(scene, path, said, f"was made with {', '.join(held)}")
    if implicit:
        log.warning("%s was made with %s", path, ", ".join(implicit))


def _refusal(scene, path, said, held):
    return ConfigError(f"{scene.source}: {', '.join(said)}, but {path} {held}; name another [initial] file, "
                       f"remove {path}, or recreate it with --regenerate (toystar.run(..., regenerate=True))")


def make_initial_state(scene, regenerate=False):
    """The particles of [initial] (initial_state), their [initial] file written at once
    where it is to be created."""
    state, write = initial_state(scene, regenerate)
    if write is not None:
        write()
    return state


def initial_state(scene, regenerate=False):
    """(State, write) of the particles of [initial]: a particle file (drawn with
    star_particles if it does not exist, or if `regenerate`), generated bodies, or the
    [star]'s particles (star_particles). An existing file is checked against the scene
    (check_particle_file). `write` is None, or what writes the [initial] file the
    particles were drawn for: the run calls it once every check that can refuse the run
    has passed, so that a refused run leaves the file as it was (the particles are the
    same either way: the file holds them in %.18e, which reads back bit for bit)."""
    if regenerate and scene.initial["file"] is None:
        raise ConfigError(f"{scene.source}: --regenerate recreates the [initial] file, and this scene names none "
                          f"(its particles are drawn anew each run)")
    write = None
    if scene.initial["file"] is not None:
        path = Path(scene.initial["file"])
        if regenerate or not path.exists():
            check_file_to_write(path, f"{scene.source}: [initial] file")
            existed = path.exists()
            # as read_particles gives them back from the file
            x, v, m = (np.ascontiguousarray(a, dtype=np.float64) for a in star_particles(scene))

            def write(x=x, v=v, m=m):  # (before the first step: the arrays are still the drawn ones)
                Path(path).parent.mkdir(parents=True, exist_ok=True)
                write_particles(path, x, v, m, record=particle_record(scene))
                log.info("%s %s: N = %d, distribution %s in R = %g (stretch %g), M = %g, seed %d",
                         "recreated" if existed else "created", path, len(m), scene.initial["distribution"],
                         scene.star["R"], scene.initial["stretch"], scene.star["M"], scene.initial["seed"])
        else:
            x, v, m = read_particles(path)
            check_particle_file(scene, path, len(m))
        if not math.isclose(m.sum(), scene.star["M"], rel_tol=1e-6):
            log.warning("%s: total particle mass %.6g differs from [star] M = %g", path,
                        m.sum(), scene.star["M"])
    elif "bodies" not in scene.raw.get("initial", {}):
        x, v, m = star_particles(scene)
    else:
        parts = []
        for body in scene.bodies:
            xb, vb, mb = sample_ball(body.N, body.R, body.M, body.seed)
            if body.centre:
                xb -= np.sum(mb[:, None] * xb, axis=0) / np.sum(mb)
            parts.append((xb + np.array(body.offset), vb + np.array(body.velocity), mb))
        x, v, m = (np.concatenate(p) for p in zip(*parts))
    x, v = deform_particles(scene, x, v, m)  # [initial] deform, velocity_gradient, rotate
    return State(x=x, v=v, m=m, ids=np.arange(1, len(m) + 1)), write
