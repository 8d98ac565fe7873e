"""Scenes: a TOML file that says what to simulate, read with tomllib into a typed,
validated :class:`Scene`. ``params.toml`` at the project root is the sheet's
production run; built-in scenes live in ``toystar/scenes/`` and run by name.
"""

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from toystar.effects import REGISTRY
from toystar.errors import ConfigError
from toystar.integrators import INTEGRATORS
from toystar.schema import (
    REQUIRED,
    Param,
    courant_range,
    did_you_mean,
    has_control_characters,
    non_negative,
    one_of,
    positive,
    read_table,
)

STAR = {
    "R": Param("float", 0.75, "radius R of the polytrope", positive),
    "M": Param("float", 2.0, "mass M of the polytrope", positive),
    "n": Param("float", 1.0, "polytropic index n (gamma = 1 + 1/n is derived)", positive),
    "K": Param("float", 0.1, "polytropic constant K", positive),
}
BODY = {
    "N": Param("int", REQUIRED, "number of particles", positive),
    "R": Param("float", REQUIRED, "radius of the uniform ball", positive),
    "M": Param("float", REQUIRED, "mass of the body", positive),
    "seed": Param("int", 42, "random seed of the sample", non_negative),
    "offset": Param("vec3", (0.0, 0.0, 0.0), "centre of the body"),
    "velocity": Param("vec3", (0.0, 0.0, 0.0), "bulk velocity of the body"),
    "centre": Param("bool", False, "shift the sample so its centre of mass is exactly at "
                    "offset (the random sample's is not)"),
}
INITIAL = {
    "file": Param("path", None, "particle file (x y z vx vy vz m per line); created with "
                  "the mk_ini logic from N, seed and [star] when it does not exist"),
    "N": Param("int", 1000, "particles of a created file", positive),
    "seed": Param("int", 42, "random seed of a created file (and of distribution = \"profile\")",
                  non_negative),
    "distribution": Param("str", "ball", 'where the N particles go: "ball" (uniform in the ball of radius '
                          '[star] R, the mk_ini logic), "profile" (a random sample of the scene\'s analytic '
                          'equilibrium) or "lattice" (a stretch-mapped fcc lattice on it, deterministic)',
                          one_of("ball", "profile", "lattice")),
    "stretch": Param("float", 1.0, "factor on every position after the draw (at rest: 1.15 starts the "
                     "breathing mode 15 % wide)", positive),
}
TIME = {
    "t_end": Param("float", 20.0, "simulation end time", positive),
    "dt": Param(("float", "auto"), 0.01, 'time step, or "auto" for a Courant-limited step', positive),
    "courant": Param("float", 0.3, 'Courant factor C of dt = "auto": dt = C times the shortest '
                     "time scale, 0 < C <= 0.5 (the estimated stability limit)", courant_range),
    "integrator": Param("str", "leapfrog", "integrator: " + ", ".join(INTEGRATORS),
                        one_of(*INTEGRATORS)),
}
OUTPUT = {
    "dir": Param("path", "output", "output folder"),
    "snapshot_interval": Param("float", 1.0, "simulated time between snapshots "
                               "(0: only the initial and final states)", non_negative),
    "plot": Param("bool", True, "draw the radial density plot at the end"),
    "diagnostics_every": Param(("int", "auto"), "auto", 'steps between rows of diagnostics.csv, or '
                               '"auto": about 400 rows over the run', positive),
}
TOP = {"title", "description", "star", "initial", "time", "output", "effects"}


@dataclass
class Body:
    N: int
    R: float
    M: float
    seed: int
    offset: tuple
    velocity: tuple
    centre: bool = False


@dataclass
class Scene:
    """A validated scene. ``effects`` maps each named effect to its checked parameters."""

    source: str
    title: str
    description: str
    star: dict
    initial: dict
    bodies: list
    time: dict
    output: dict
    effects: dict
    raw: dict = field(repr=False, default_factory=dict)

    @property
    def gamma(self):
        return 1.0 + 1.0 / self.star["n"]


def builtin_scenes():
    """{name: path} of the scenes shipped in toystar/scenes."""
    folder = resources.files("toystar") / "scenes"
    return {p.name[:-5]: Path(str(p)) for p in sorted(folder.iterdir(), key=lambda p: p.name)
            if p.name.endswith(".toml")}


def table_1():
    """The sheet's production run (Table 1) as the scene's TOML tables: the built-in
    ``toystar`` scene, the one place Table 1 is written (``params.toml`` is a copy of
    that file, checked by a test). The bench, the study and the tests start from it."""
    return tomllib.loads(builtin_scenes()["toystar"].read_text())


def resolve_scene(name_or_path):
    """A path to a scene file: an existing file, else a built-in scene's name."""
    path = Path(name_or_path)
    if path.exists() or path.suffix == ".toml":
        return path
    scenes = builtin_scenes()
    if name_or_path in scenes:
        return scenes[name_or_path]
    raise ConfigError(f"{name_or_path}: no such scene file or built-in scene "
                      f"(built-in: {', '.join(scenes)})")


def read_toml(path, what):
    """(tables, text) of a TOML file; a missing, unreadable or malformed file is a
    one-line ConfigError naming it (`what`: "scene", "study")."""
    from toystar.io.particles import not_a_regular_file

    why = not_a_regular_file(path)
    if why is not None:
        raise ConfigError(f"{path}: {why}; give a {what} file")
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: {what} file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the {what} file ({exc})") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None


def load_scene(name_or_path):
    path = resolve_scene(name_or_path)
    return parse_scene(read_toml(path, "scene")[0], str(path))


def parse_scene(raw, source="<scene>"):
    """Check a scene's tables; raise ConfigError naming the first problem."""
    unknown = [k for k in raw if k not in TOP]
    if unknown:
        raise ConfigError(f"{source}: unknown section or key '{unknown[0]}'"
                          f"{did_you_mean(unknown[0], TOP)} (valid: {', '.join(sorted(TOP))})")
    for key in ("title", "description"):
        if key in raw and not isinstance(raw[key], str):
            raise ConfigError(f"{source}: {key} must be a string")
        if key in raw and has_control_characters(raw[key]):
            raise ConfigError(f"{source}: {key} must not contain control characters (NUL, ESC, ...), "
                              f"got {raw[key]!r}")
    star = read_table(raw.get("star", {}), STAR, "[star]", source)
    initial_raw = dict(raw.get("initial", {}))
    if not isinstance(initial_raw, dict):
        raise ConfigError(f"{source}: [initial] must be a table")
    bodies_raw = initial_raw.pop("bodies", [])
    if not isinstance(bodies_raw, list):
        raise ConfigError(f"{source}: [[initial.bodies]] must be an array of tables")
    initial = read_table(initial_raw, INITIAL, "[initial]", source)
    bodies = [Body(**read_table(b, BODY, f"[[initial.bodies]] #{k + 1}", source))
              for k, b in enumerate(bodies_raw)]
    if bodies and initial["file"] is not None:
        raise ConfigError(f"{source}: [initial] give either file or [[initial.bodies]], not both")
    for key in ("distribution", "stretch"):  # the bodies are balls of their own R and M
        if bodies and key in initial_raw:
            raise ConfigError(f"{source}: [initial] {key} applies to the [star]'s particles, "
                              f"not to [[initial.bodies]]")
    if not bodies and initial["file"] is None:
        bodies = [Body(initial["N"], star["R"], star["M"], initial["seed"], (0.0, 0.0, 0.0),
                       (0.0, 0.0, 0.0))]
    time = read_table(raw.get("time", {}), TIME, "[time]", source)
    output = read_table(raw.get("output", {}), OUTPUT, "[output]", source)
    effects_raw = raw.get("effects", {})
    if not isinstance(effects_raw, dict):
        raise ConfigError(f"{source}: [effects] must be a table of effect tables")
    effects = {}
    for name in effects_raw:
        if name not in REGISTRY:
            raise ConfigError(f"{source}: unknown effect '{name}'{did_you_mean(name, REGISTRY)} "
                              f"(valid: {', '.join(REGISTRY)})")
    for name, cls in REGISTRY.items():  # the registry's order, whatever the file's
        if name in effects_raw:
            effects[name] = read_table(effects_raw[name], cls.params, f"[effects.{name}]", source)
    _check_fields(effects, source)
    return Scene(source=source, title=raw.get("title", Path(source).stem),
                 description=raw.get("description", ""), star=star, initial=initial,
                 bodies=bodies, time=time, output=output, effects=effects, raw=raw)


def _check_fields(effects, source):
    """Every per-particle field an effect of the scene needs is one another provides
    (Effect.needs, Effect.provides); else a one-line error naming the effect that would."""
    provided = {f for name, values in effects.items() for f in REGISTRY[name].provides(values)}
    for name, values in effects.items():
        for field, why in REGISTRY[name].needs(values).items():
            if field not in provided:
                givers = [n for n, cls in REGISTRY.items()
                          if field in cls.provides({k: p.default for k, p in cls.params.items()})]
                where = f"[effects.{givers[0]}]" if givers else "an effect that provides it"
                raise ConfigError(f"{source}: [effects.{name}] {why} needs {where} (the per-particle {field}, "
                                  "which no effect of the scene provides)")


def _toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def dump_toml(raw):
    """TOML text of a scene dict (scalars, arrays, tables, arrays of tables), so that
    scenes built in code can be stored and resumed like files."""
    lines = []

    def table(prefix, t):
        scalars = {k: v for k, v in t.items() if not isinstance(v, dict)
                   and not (isinstance(v, list) and v and all(isinstance(e, dict) for e in v))}
        if prefix and (scalars or not t):
            lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in t.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                table(name, v)
            elif isinstance(v, list) and v and all(isinstance(e, dict) for e in v):
                for e in v:
                    lines.append(f"[[{name}]]")
                    lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in e.items())
    table("", raw)
    return "\n".join(lines) + "\n"
