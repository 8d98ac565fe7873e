"""The time step: fixed or Courant-limited, its estimated stability limit, and the
watchdog's check of a state."""

import logging
import math

import numpy as np

from toystar.effects.system import System
from toystar.errors import ConfigError
from toystar.simulation.initial import MOST_STEPS

log = logging.getLogger("toystar")


def first_non_finite(state):
    """The first particle whose position, velocity or acceleration is NaN or Inf, or -1."""
    bad = np.flatnonzero(~np.isfinite(np.hstack((state.x, state.v, state.a))).all(axis=1))
    return int(bad[0]) if bad.size else -1


def time_scales(effects, state):
    scales = {}
    for effect in effects:
        scales.update(effect.time_scales(state))
    return scales


def choose_dt(scene, effects, state):
    """The scene's fixed dt, or C times the shortest time scale of the effects."""
    if scene.time["dt"] != "auto":
        return scene.time["dt"]
    scales = time_scales(effects, state)
    if not scales:  # free particles: nothing to resolve
        return scene.time["t_end"] / 100.0
    return scene.time["courant"] * min(scales.values())


def check_auto_steps(scene, effects, state):
    """Refuse, before anything is written, a dt = "auto" whose first step already means
    more steps to t_end than MOST_STEPS (as check_counts refuses a fixed dt): the run
    would stop on the watchdog's step count after writing its first files."""
    if scene.time["dt"] != "auto":
        return
    dt = choose_dt(scene, effects, state)
    t_end = scene.time["t_end"]
    if 0.0 < dt < math.inf and t_end / dt > MOST_STEPS:
        scales = time_scales(effects, state)
        term = min(scales, key=scales.get)
        raise ConfigError(f"{scene.source}: [time] t_end = {t_end:g} with dt = \"auto\" means about {t_end / dt:.3g} "
                          f"steps (the first is {dt:.3g}, courant = {scene.time['courant']:g} times the {term} time "
                          f"scale); more than {MOST_STEPS:.0e} are refused")


# Fixed-dt leapfrog runs of the sheet's star lose their energy (> 10 % by t = 10) from
# 0.63-0.70 times the smallest pressure time scale on (h = 0.1-0.3, K = 0.1-1;
# docs/stability.md): the estimate takes half of it.
PRESSURE_SCALE_SAFETY = 0.5


def stability_report(scene, effects, state):
    """(limit, term): the estimated largest stable fixed dt and what sets it. An effect's
    stability limit for the scene's integrator and drag where it knows one (gravity),
    else PRESSURE_SCALE_SAFETY times its time scales (pressure's sound crossing and acceleration scales); a drag is
    integrated exactly and sets none."""
    limits = {}
    system = System(effects)
    for effect in effects:
        if effect.drag_rate > 0.0:
            continue
        known = effect.stability_limits(scene.time["integrator"], system)
        limits.update(known if known else {f"{PRESSURE_SCALE_SAFETY:g} x {term}": PRESSURE_SCALE_SAFETY * scale
                                           for term, scale in effect.time_scales(state).items()})
    if not limits:
        return math.inf, None
    term = min(limits, key=limits.get)
    return limits[term], term


def warn_if_unstable(scene, effects, state):
    """Log a warning when a fixed dt exceeds the estimated stability limit."""
    if scene.time["dt"] == "auto":
        return
    limit, term = stability_report(scene, effects, state)
    if scene.time["dt"] > limit:
        log.warning("dt = %g exceeds the estimated stability limit %.3g set by %s; the run may "
                    "go wrong (energy not conserved, particles thrown out; the watchdog stops it "
                    "if it turns NaN/Inf): use a smaller dt or dt = \"auto\"",
                    scene.time["dt"], limit, term)
